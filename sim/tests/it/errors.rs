//! Bad input is an error that says what is wrong, never a panic.

use crate::common;
use common::*;
use sim::{
    decompose, drop_test, Decomposition, DecompositionParams, DropParams, ObjectBody, SimError,
    StaticHand,
};

#[test]
fn meshes_without_faces_or_vertices_are_errors() {
    let (v, _) = cuboid([0.0; 3], [0.01; 3]);
    let params = DecompositionParams::default();
    for (v, f) in [(&v[..], &[][..]), (&[][..], &[[0u32, 1, 2]][..])] {
        let e = decompose(v, f, &params).unwrap_err();
        assert!(
            matches!(e, SimError::EmptyMesh { what: "object", .. }),
            "{e}"
        );
        let e = StaticHand::new(v, f).err().unwrap();
        assert!(matches!(e, SimError::EmptyMesh { what: "hand", .. }), "{e}");
    }
    let e = decompose(&v, &[], &params).unwrap_err().to_string();
    assert!(
        e.contains("object mesh is empty (8 vertices, 0 faces)"),
        "{e}"
    );
}

#[test]
fn bad_indices_and_coordinates_are_errors() {
    let (mut v, mut f) = cuboid([0.0; 3], [0.01; 3]);
    f[3] = [0, 1, 8];
    let e = StaticHand::new(&v, &f).err().unwrap().to_string();
    assert!(
        e.contains("face 3 [0, 1, 8] indexes past the 8 vertices"),
        "{e}"
    );
    f[3] = [0, 1, 2];
    v[5][1] = f64::NAN;
    let e = decompose(&v, &f, &DecompositionParams::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("vertex 5 has a non-finite coordinate"), "{e}");
}

#[test]
fn a_flat_mesh_has_no_hull() {
    let v = [
        [0.0, 0.0, 0.0],
        [0.05, 0.0, 0.0],
        [0.05, 0.05, 0.0],
        [0.0, 0.05, 0.0],
    ];
    let f = [[0, 1, 2], [0, 2, 3]];
    let e = decompose(&v, &f, &DecompositionParams::default()).unwrap_err();
    assert!(matches!(e, SimError::NoHull { resolution: 64 }), "{e}");
    let e = ObjectBody::new(&Decomposition { hulls: vec![] }, [0.0; 3], None)
        .err()
        .unwrap();
    assert!(matches!(e, SimError::InvalidInput(_)), "{e}");
}

#[test]
fn bad_placements_and_parameters_are_errors() {
    let (v, f) = cuboid([0.0; 3], [0.01; 3]);
    let hand = StaticHand::new(&v, &f).unwrap();
    let object = object(&cuboid([0.0, 0.0, 0.1], [0.01; 3]));
    let legacy = DropParams::legacy([0.0, 9.8, 0.0]);
    let scaled = [[2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let mirrored = [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for r in [scaled, mirrored] {
        let e = drop_test(&hand, &object, r, [0.0; 3], &legacy).unwrap_err();
        assert!(matches!(e, SimError::InvalidInput(_)), "{e}");
    }
    let e = drop_test(&hand, &object, IDENTITY, [f64::NAN, 0.0, 0.0], &legacy).unwrap_err();
    assert!(matches!(e, SimError::InvalidInput(_)), "{e}");
    for bad in [
        DropParams {
            dt: 0.0,
            ..legacy.clone()
        },
        DropParams {
            solver_iterations: 0,
            ..legacy.clone()
        },
        DropParams {
            gravity: [0.0, f64::INFINITY, 0.0],
            ..legacy.clone()
        },
        DropParams {
            mass: sim::Mass::Fixed { kg: -1.0 },
            ..legacy.clone()
        },
        DropParams {
            friction_hand: f64::NAN,
            ..legacy.clone()
        },
    ] {
        let e = drop_test(&hand, &object, IDENTITY, [0.0; 3], &bad).unwrap_err();
        assert!(matches!(e, SimError::InvalidInput(_)), "{bad:?}: {e}");
    }
    let e = ObjectBody::new(
        &Decomposition {
            hulls: vec![vec![[0.0; 3]; 4]],
        },
        [0.0; 3],
        Some(-1.0),
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("volume hint"), "{e}");
}
