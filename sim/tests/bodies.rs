//! The object body's mass model, from geometry whose volume and centroid are known.

mod common;

use common::*;
use sim::{decompose, DecompositionParams, ObjectBody};

#[test]
fn hulls_of_a_box_fill_exactly_the_box() {
    let (v, f) = cuboid([0.3, -0.1, 0.6], [0.02, 0.03, 0.04]);
    let decomp = decompose(&v, &f, &DecompositionParams::default()).unwrap();
    let body = ObjectBody::new(&decomp, vertex_mean(&v), None).unwrap();
    assert_eq!(body.hull_count(), decomp.hulls.len());
    let volume = 0.04 * 0.06 * 0.08;
    assert!(
        (body.hull_volume() - volume).abs() < 1e-4 * volume,
        "{}",
        body.hull_volume()
    );
    let c = body.hull_centroid();
    for (got, want) in c.iter().zip([0.3, -0.1, 0.6]) {
        assert!((got - want).abs() < 1e-6, "{c:?}");
    }
    assert_eq!(body.vertex_mean(), vertex_mean(&v));
}
