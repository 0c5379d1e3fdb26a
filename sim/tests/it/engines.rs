//! The engine registry: names, versions, and what a build without MuJoCo says.

use sim::engine_named;

#[test]
fn rapier_version_is_the_locked_one() {
    let lock =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../Cargo.lock")).unwrap();
    let key = "name = \"rapier3d\"\nversion = \"";
    let at = lock.find(key).unwrap() + key.len();
    let locked = &lock[at..at + lock[at..].find('"').unwrap()];
    assert_eq!(sim::RAPIER_VERSION, locked);
    assert_eq!(
        engine_named("rapier").unwrap().label(),
        format!("rapier3d {locked}")
    );
}

#[test]
fn an_unknown_engine_is_named_with_the_choices() {
    let e = engine_named("bullet").err().unwrap().to_string();
    assert!(
        e.contains("`bullet`") && e.contains("rapier, mujoco"),
        "{e}"
    );
}

#[cfg(not(feature = "mujoco"))]
#[test]
fn mujoco_without_the_feature_says_how_to_build_it() {
    let e = engine_named("mujoco").err().unwrap().to_string();
    assert!(
        e.contains("scripts/mujoco.sh") && e.contains("--features mujoco"),
        "{e}"
    );
}

#[cfg(feature = "mujoco")]
#[test]
fn mujoco_is_the_pinned_version() {
    let e = engine_named("mujoco").unwrap();
    assert_eq!(e.label(), "mujoco 3.17.0");
}

#[cfg(feature = "mujoco")]
#[test]
fn a_scene_mujoco_cannot_take_is_an_error_not_an_exit() {
    use crate::common::*;
    use sim::{DropParams, StaticHand};
    // A hand triangle reaching a million kilometres: refused before MuJoCo sees it (it
    // would end the process on some such models), and the next grasp runs.
    let cube = object(&cuboid([0.0; 3], [0.02; 3]));
    let v = [
        [-0.05, -0.05, -0.021],
        [0.05, -0.05, -0.021],
        [0.0, 1e9, -0.021],
    ];
    let hand = StaticHand::new(&v, &[[0, 1, 2]]).unwrap();
    let mujoco = engine_named("mujoco").unwrap();
    let params = DropParams::legacy([0.0, 0.0, -9.8]);
    let e = mujoco
        .drop_test(&hand, &cube, IDENTITY, [0.0; 3], &params)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("absurd"), "{e}");
    let (v, f) = cuboid([0.0, 0.0, -0.03], [0.1, 0.1, 0.01]);
    let floor = StaticHand::new(&v, &f).unwrap();
    let r = mujoco
        .drop_test(&floor, &cube, IDENTITY, [0.0; 3], &params)
        .unwrap();
    assert!(r.translation_m < 1e-3, "{r:?}");
}
