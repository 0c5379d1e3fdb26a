//! Per-grasp cost of a protocol, geometry only and with its simulation (the difference
//! is the simulation's cost). Per-object work (trees, decomposition) is done before
//! timing, as in a real run where every grasp of an object shares it.
//! - `grasptta` on the parity fixture, the cases the peer implementation is timed on
//!   (scripts/compare_peer.sh);
//! - `strict` on the demo's grasps (built in: the open hand against the five primitives
//!   in four ways), with the articulated hand's squeeze and six holds.
//!
//! `cargo bench -p harness --bench protocols [-- grasptta|strict]`.

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use harness::evaluate::{EvalOptions, Evaluator};
use harness::grasp::{GraspReader, GraspRecord};
use harness::hand::HandContext;
use harness::objects::ObjectSet;
use harness::protocol::by_name;

/// Times `protocol` over all `grasps`, geometry only and in full.
fn bench_protocol(
    c: &mut Criterion,
    protocol: &str,
    objects: &ObjectSet,
    grasps: &Path,
    what: &str,
) {
    let records: Vec<GraspRecord> = GraspReader::open(grasps)
        .unwrap()
        .map(|l| l.unwrap().record.unwrap())
        .collect();
    let ctx = HandContext::new(grasps.parent().unwrap().into(), None);
    let cache = tempfile::tempdir().unwrap();
    let warn = |_: String| {};
    for (label, simulate) in [("geometry", false), ("full", true)] {
        let opts = EvalOptions {
            simulate,
            ..EvalOptions::default()
        };
        let ev = Evaluator::new(
            objects,
            by_name(protocol).unwrap(),
            opts,
            sim::DecompositionCache::at(cache.path()),
            &warn,
        );
        // Warm-up: prepares every object once.
        for g in &records {
            ev.evaluate(g, &ctx).unwrap();
        }
        let name = format!("{protocol}/{label}/all {} {what} grasps", records.len());
        c.bench_function(&name, |b| {
            b.iter(|| {
                for g in &records {
                    std::hint::black_box(ev.evaluate(g, &ctx).unwrap());
                }
            })
        });
    }
}

fn grasptta(c: &mut Criterion) {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/parity");
    let objects = ObjectSet::open(fixture.join("objects.toml").to_str().unwrap()).unwrap();
    bench_protocol(
        c,
        "grasptta",
        &objects,
        &fixture.join("grasps.jsonl"),
        "fixture",
    );
}

fn strict(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let objects = ObjectSet::primitives();
    let path = harness::demo::write_demo_grasps(&objects, dir.path()).unwrap();
    bench_protocol(c, "strict", &objects, &path, "demo");
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = grasptta, strict
}
criterion_main!(benches);
