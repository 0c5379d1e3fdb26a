//! Helpers shared by the harness's integration tests.
#![allow(dead_code)]

pub mod mano_fixture;

use harness::evaluate::{EvalOptions, Evaluator};
use harness::hand::HandMesh;
use harness::mesh::Mesh;
use harness::objects::ObjectSet;
use harness::pose::Pose;
use harness::protocol::by_name;
use harness::results::Figures;

pub fn hand(mesh: Mesh) -> HandMesh {
    HandMesh::from_mesh(mesh)
}

pub fn translated(m: Mesh, t: [f64; 3]) -> Mesh {
    m.map_vertices(|p| [p[0] + t[0], p[1] + t[1], p[2] + t[2]])
}

/// Scores `hand` against `object` (identity pose) under `protocol`.
pub fn score(protocol: &str, object: Mesh, hand_mesh: Mesh, simulate: bool) -> Figures {
    score_posed(protocol, object, &Pose::IDENTITY, hand_mesh, simulate)
}

pub fn score_posed(
    protocol: &str,
    object: Mesh,
    pose: &Pose,
    hand_mesh: Mesh,
    simulate: bool,
) -> Figures {
    let set = ObjectSet::from_meshes("test", vec![("obj".into(), object)]).unwrap();
    let opts = EvalOptions {
        simulate,
        ..EvalOptions::default()
    };
    let warn = |_: String| {};
    let ev = Evaluator::new(
        &set,
        by_name(protocol).unwrap(),
        opts,
        sim::DecompositionCache::disabled(),
        &warn,
    );
    ev.evaluate_hand("obj", pose, &hand(hand_mesh)).unwrap()
}
