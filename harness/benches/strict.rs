//! Per-grasp cost of `strict` on the demo's grasps (built in: the open hand against
//! the five primitives in four ways), geometry only and with the articulated hand's
//! squeeze and six holds: the difference is the simulation's cost. Per-object work
//! (trees, decomposition) is done before timing, as in a real run.

use criterion::{criterion_group, criterion_main, Criterion};
use harness::evaluate::{EvalOptions, Evaluator};
use harness::grasp::GraspReader;
use harness::hand::HandContext;
use harness::objects::ObjectSet;
use harness::protocol::by_name;

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let objects = ObjectSet::primitives();
    let path = harness::demo::write_demo_grasps(&objects, dir.path()).unwrap();
    let grasps: Vec<_> = GraspReader::open(&path)
        .unwrap()
        .map(|l| l.unwrap().record.unwrap())
        .collect();
    let ctx = HandContext::new(dir.path().into(), None);
    let warn = |_: String| {};
    for (label, simulate) in [("geometry", false), ("full", true)] {
        let opts = EvalOptions {
            simulate,
            ..EvalOptions::default()
        };
        let ev = Evaluator::new(
            &objects,
            by_name("strict").unwrap(),
            opts,
            sim::DecompositionCache::at(dir.path().join("cache")),
            &warn,
        );
        // Warm-up: prepares every object once.
        for g in &grasps {
            ev.evaluate(g, &ctx).unwrap();
        }
        c.bench_function(
            &format!("strict/{label}/all {} demo grasps", grasps.len()),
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
