//! The object body's mass model, from geometry whose volume and centroid are known.

use crate::common;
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

/// Hulls keep at most `max_hull_vertices`, all of them vertices of the uncapped hull,
/// so a capped hull lies inside the exact one.
#[test]
fn hull_vertices_are_capped_from_the_exact_hulls() {
    let (v, f) = common::icosphere([0.0; 3], 0.04, 4);
    let uncapped = decompose(
        &v,
        &f,
        &DecompositionParams {
            max_hull_vertices: 100_000,
            ..DecompositionParams::default()
        },
    )
    .unwrap();
    let capped = decompose(
        &v,
        &f,
        &DecompositionParams {
            max_hull_vertices: 16,
            ..DecompositionParams::default()
        },
    )
    .unwrap();
    assert!(
        uncapped.hulls.iter().any(|h| h.len() > 16),
        "the test needs a hull to cap"
    );
    assert_eq!(capped.hulls.len(), uncapped.hulls.len());
    for (c, u) in capped.hulls.iter().zip(&uncapped.hulls) {
        assert!(c.len() <= 16);
        assert!(c.iter().all(|p| u.contains(p)));
    }
}
