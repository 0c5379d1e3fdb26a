//! One interface over the physics backends. A scene is described once, engine-neutral:
//! the object's hulls and mass model ([`ObjectBody`]), the hand's triangles
//! ([`StaticHand`]) or links, joints and targets ([`ArticulatedHand`]), and the
//! parameters ([`DropParams`], [`SqueezeParams`]); each backend builds its own world
//! from that description and runs the same schedule.
//!
//! - [`Rapier`]: rapier3d, always built;
//! - `Mujoco` (cargo feature `mujoco`): MuJoCo 3.17.0 through `mujoco-rs`.

use crate::{
    ArticulatedHand, DropParams, DropResult, ObjectBody, SimError, SqueezeParams, SqueezeResult,
    StaticHand,
};

/// A physics backend that runs both of the crate's tests.
pub trait Engine: Send + Sync + std::fmt::Debug {
    /// The engine's name as records carry it (`rapier3d`, `mujoco`).
    fn name(&self) -> &'static str;

    /// The library's version (`0.36.1`, `3.17.0`).
    fn version(&self) -> String;

    /// The static-hand drop test (see [`crate::drop_test`]).
    fn drop_test(
        &self,
        hand: &StaticHand,
        object: &ObjectBody,
        object_rotation: [[f64; 3]; 3],
        object_translation: [f64; 3],
        params: &DropParams,
    ) -> Result<DropResult, SimError>;

    /// The articulated hand's squeeze and holds (see [`crate::squeeze_test`]).
    fn squeeze_test(
        &self,
        hand: &ArticulatedHand,
        object: &ObjectBody,
        object_rotation: [[f64; 3]; 3],
        object_translation: [f64; 3],
        params: &SqueezeParams,
        directions: &[[f64; 3]],
    ) -> Result<SqueezeResult, SimError>;

    /// What the engine sets beyond the protocol's parameters, for the run's summary
    /// (`null`: nothing; rapier takes the parameters as they are).
    fn parameters(&self) -> serde_json::Value {
        serde_json::Value::Null
    }

    /// Name and version, as one label (`rapier3d 0.36.1`).
    fn label(&self) -> String {
        format!("{} {}", self.name(), self.version())
    }
}

/// The version of rapier3d this crate is built with (Cargo.lock; a test keeps the two
/// equal).
pub const RAPIER_VERSION: &str = "0.36.1";

/// rapier3d: single-threaded worlds, deterministic.
#[derive(Debug)]
pub struct Rapier;

impl Engine for Rapier {
    fn name(&self) -> &'static str {
        "rapier3d"
    }

    fn version(&self) -> String {
        RAPIER_VERSION.into()
    }

    fn drop_test(
        &self,
        hand: &StaticHand,
        object: &ObjectBody,
        object_rotation: [[f64; 3]; 3],
        object_translation: [f64; 3],
        params: &DropParams,
    ) -> Result<DropResult, SimError> {
        crate::drop_test(hand, object, object_rotation, object_translation, params)
    }

    fn squeeze_test(
        &self,
        hand: &ArticulatedHand,
        object: &ObjectBody,
        object_rotation: [[f64; 3]; 3],
        object_translation: [f64; 3],
        params: &SqueezeParams,
        directions: &[[f64; 3]],
    ) -> Result<SqueezeResult, SimError> {
        crate::squeeze_test(
            hand,
            object,
            object_rotation,
            object_translation,
            params,
            directions,
        )
    }
}

/// The engines' command-line names, in the order `--engine` lists them.
pub const ENGINE_NAMES: [&str; 2] = ["rapier", "mujoco"];

/// Every engine this build has: rapier, and MuJoCo with the `mujoco` feature. Tests
/// run their engine-neutral expectations on each.
pub fn built_engines() -> Vec<&'static dyn Engine> {
    #[allow(unused_mut)]
    let mut engines: Vec<&'static dyn Engine> = vec![&Rapier];
    #[cfg(feature = "mujoco")]
    engines.push(&crate::mujoco::Mujoco);
    engines
}

/// The engine a command-line name picks (`rapier`, `mujoco`). `mujoco` on a build
/// without the `mujoco` feature is an error that says how to build it.
pub fn engine_named(name: &str) -> Result<&'static dyn Engine, SimError> {
    match name {
        "rapier" | "rapier3d" => Ok(&Rapier),
        "mujoco" => mujoco(),
        other => Err(SimError::InvalidInput(format!(
            "unknown physics engine `{other}`; choose one of: {}",
            ENGINE_NAMES.join(", ")
        ))),
    }
}

#[cfg(feature = "mujoco")]
fn mujoco() -> Result<&'static dyn Engine, SimError> {
    Ok(&crate::mujoco::Mujoco)
}

#[cfg(not(feature = "mujoco"))]
fn mujoco() -> Result<&'static dyn Engine, SimError> {
    Err(SimError::InvalidInput(
        "this graspbench was built without MuJoCo; build it with: \
         eval \"$(bash scripts/mujoco.sh)\" && cargo build --release --features mujoco \
         (the script fetches MuJoCo 3.17.0 from its PyPI wheel)"
            .into(),
    ))
}
