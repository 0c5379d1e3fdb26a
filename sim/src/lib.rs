//! Drop tests for graspbench: the object, a dynamic body made of convex hulls, falls
//! under gravity onto the hand, a static triangle mesh; a grasp that holds the object
//! keeps it in place. This crate knows meshes and bodies, not grasps.
//!
//! - [`decompose`] / [`DecompositionCache`]: VHACD convex decomposition, cached on disk
//!   by content hash;
//! - [`ObjectBody`] (per object) and [`StaticHand`] (per grasp): shapes built once and
//!   shared;
//! - [`drop_test`] with [`DropParams::legacy`] (GraspTTA/ObMan's pybullet scene) or
//!   [`DropParams::strict`]: rapier3d, single-threaded and deterministic;
//! - [`ArticulatedHand`] and [`squeeze_test`]: `strict`'s articulated hand, which squeezes
//!   the object and holds it against its weight in several directions;
//! - [`Engine`]: the backends that run both tests, [`Rapier`] and (feature `mujoco`) MuJoCo.

#![warn(missing_docs)]

mod articulated;
mod bodies;
mod cache;
mod decomposition;
mod drop_test;
mod engine;
mod error;
mod mesh;
#[cfg(feature = "mujoco")]
mod mujoco;
mod squeeze;

pub use articulated::{ArticulatedHand, JointSpec, LinkSpec, FALLBACK_CAPSULE_RADIUS_M};
pub use bodies::{HandSides, ObjectBody, StaticHand};
pub use cache::{CacheOutcome, DecompositionCache};
pub use decomposition::{decompose, Decomposition, DecompositionParams, HullSource};
pub use drop_test::{drop_test, free_fall_m, DropParams, DropResult, Inertia, Mass};
pub use engine::{built_engines, engine_named, Engine, Rapier, ENGINE_NAMES, RAPIER_VERSION};
pub use error::SimError;
#[cfg(feature = "mujoco")]
pub use mujoco::{Mujoco, MUJOCO_ARMATURE};
pub use squeeze::{squeeze_test, SqueezeParams, SqueezeResult};
