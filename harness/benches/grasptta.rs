//! Per-grasp cost of the `grasptta` protocol on the parity fixture (the cases that the
//! peer implementation is timed on, see scripts/compare_peer.sh): geometry only, and
//! the whole protocol with the drop test. Per-object work (trees, decomposition) is
//! done before timing, as in a real run where it is shared by every grasp.

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use harness::evaluate::{EvalOptions, Evaluator};
use harness::grasp::GraspReader;
use harness::hand::HandContext;
use harness::objects::ObjectSet;
use harness::protocol::by_name;

fn bench(c: &mut Criterion) {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/parity");
    let objects = ObjectSet::open(fixture.join("objects.toml").to_str().unwrap()).unwrap();
    let grasps: Vec<_> = GraspReader::open(&fixture.join("grasps.jsonl"))
        .unwrap()
        .map(|l| l.unwrap().record.unwrap())
        .collect();
    let ctx = HandContext::new(fixture.clone(), None);
    let cache_dir = tempfile::tempdir().unwrap();
    let warn = |_: String| {};
    for (label, simulate) in [("geometry", false), ("full", true)] {
        let opts = EvalOptions {
            simulate,
            ..EvalOptions::default()
        };
        let ev = Evaluator::new(
            &objects,
            by_name("grasptta").unwrap(),
            opts,
            sim::DecompositionCache::at(cache_dir.path()),
            &warn,
        );
        // Warm-up: prepares every object once.
        for g in &grasps {
            ev.evaluate(g, &ctx).unwrap();
        }
        c.bench_function(
            &format!("grasptta/{label}/all {} fixture grasps", grasps.len()),
            |b| {
                b.iter(|| {
                    for g in &grasps {
                        std::hint::black_box(ev.evaluate(g, &ctx).unwrap());
                    }
                })
            },
        );
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
