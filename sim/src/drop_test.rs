//! The drop test: the object, placed in the scene, falls under gravity onto the static
//! hand; how far it moves says whether the grasp holds it.

use rapier3d::math::{Matrix, Pose, Rotation, Vector};
use rapier3d::prelude::{
    CoefficientCombineRule, ColliderBuilder, IntegrationParameters, PhysicsWorld, RigidBodyHandle,
    SpringCoefficients,
};

use serde::{Deserialize, Serialize};

use crate::{HandSides, ObjectBody, SimError, StaticHand};

/// The object's rotational inertia.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Inertia {
    /// The hulls' own inertia at uniform density.
    Hulls,
    /// That of the hulls' bounding box about the centre of mass: what bullet's compound
    /// shape reports, so what pybullet's legacy scene spins with.
    BoundingBox,
}

/// How the object's mass and centre of mass are chosen. Either way the inertia is that of
/// the hulls at uniform density (overlaps counted twice) about the centre of mass, scaled
/// to the mass; pybullet instead takes the inertia of the hulls' bounding box.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mass {
    /// A fixed mass with the centre of mass at the mean of the object's vertices, as
    /// pybullet's base frame in the legacy code (which uses 1 kg).
    Fixed {
        /// The mass.
        kg: f64,
    },
    /// Density times volume, centre of mass at the hulls' volume centroid (`strict`: 500).
    Density {
        /// The density.
        kg_per_m3: f64,
    },
}

/// Everything that defines one drop, besides the bodies and the placement (serializable,
/// so that results can record it).
///
/// Friction and restitution combine by product, as in bullet (friction 3 on both sides
/// acts as 9; restitution 0.5 against the hand's 0 acts as 0).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DropParams {
    /// Time step (s).
    pub dt: f64,
    /// Number of time steps.
    pub steps: u32,
    /// Integration substeps per step (rapier's `num_solver_iterations`). 1 integrates once
    /// per step, as bullet does, so a free fall moves exactly g dt^2 n(n+1)/2.
    pub substeps: u32,
    /// Velocity (PGS) iterations per substep: bullet's `numSolverIterations`, given to
    /// rapier as `num_internal_pgs_iterations`.
    pub solver_iterations: u32,
    /// Gravity (m/s^2) in the scene frame.
    pub gravity: [f64; 3],
    /// The object's mass model.
    pub mass: Mass,
    /// The object's rotational inertia.
    pub inertia: Inertia,
    /// How the hand's triangles push (the caller builds the [`StaticHand`] with them).
    pub hand_sides: HandSides,
    /// Friction coefficient of the hand.
    pub friction_hand: f64,
    /// Friction coefficient of the object.
    pub friction_object: f64,
    /// Restitution of the hand.
    pub restitution_hand: f64,
    /// Restitution of the object.
    pub restitution_object: f64,
    /// Penetration (m) the solver leaves uncorrected (rapier's allowed linear error; its
    /// default, 5 mm, suits metre-sized bodies, not millimetre contacts).
    pub allowed_penetration_m: f64,
    /// Stiffness of the object-hand contacts as a spring: natural frequency (Hz) and
    /// damping ratio (rapier's defaults for contacts with a fixed body: 60 Hz, 10).
    pub contact_hz: f64,
    /// See `contact_hz`.
    pub contact_damping: f64,
    /// A hand-object pair reuses its contact points while it drifts less than this (m):
    /// larger is faster, smaller follows a slipping or rolling object more closely.
    pub contact_recycle_m: f64,
}

impl DropParams {
    /// GraspTTA/ObMan `run_simulation`: 35 steps of 1/240 s, 150 solver iterations, 1 kg
    /// with the centre of mass at the vertex mean, friction 3 / 3, restitution 0 (hand) /
    /// 0.5 (object). Calibrated against pybullet on real meshes (docs/protocols.md, Drop
    /// tests): bullet's two-sided concave hand, its bounding-box inertia of a compound,
    /// and a contact spring of 19 Hz with damping ratio 1 (what ERP 0.2 at 240 Hz would
    /// be; pybullet's multibody contacts use ERP 0.08, which agreed less often).
    pub fn legacy(gravity: [f64; 3]) -> Self {
        Self {
            dt: 1.0 / 240.0,
            steps: 35,
            substeps: 1,
            solver_iterations: 150,
            gravity,
            mass: Mass::Fixed { kg: 1.0 },
            inertia: Inertia::BoundingBox,
            hand_sides: HandSides::TwoSided,
            friction_hand: 3.0,
            friction_object: 3.0,
            restitution_hand: 0.0,
            restitution_object: 0.5,
            allowed_penetration_m: 5e-4,
            contact_hz: 19.1,
            contact_damping: 1.0,
            // 35 steps decide held vs dropped at 2 cm; on the parity fixture 0.5 mm
            // cost 35% more time and agreed with pybullet no better.
            contact_recycle_m: 2e-3,
        }
    }

    /// graspbench's `strict` drop: 1 s (240 steps of 1/240 s), density 500 kg/m^3, the
    /// legacy friction and restitution, 50 solver iterations. On 90 random finger-tip
    /// grasps (`tests/it/solver_iterations.rs`) 50 iterations give the held / dropped outcome
    /// of 150 in 86 cases, as 300 do (the rest are borderline grasps that any solver change
    /// flips), 10 in 81, and 50 take 60% of the time of 150.
    pub fn strict(gravity: [f64; 3]) -> Self {
        Self {
            steps: 240,
            solver_iterations: 50,
            mass: Mass::Density { kg_per_m3: 500.0 },
            inertia: Inertia::Hulls,
            hand_sides: HandSides::Outward,
            // rapier's defaults.
            allowed_penetration_m: 5e-3,
            contact_hz: 60.0,
            contact_damping: 10.0,
            // A second of contact: stale contacts let a resting ball roll millimetres.
            contact_recycle_m: 5e-4,
            ..Self::legacy(gravity)
        }
    }

    pub(crate) fn validate(&self) -> Result<(), SimError> {
        let bad = |what: String| Err(SimError::InvalidInput(what));
        // rapier runs in f32: a value finite in f64 may not be in f32.
        let finite = |x: f64| (x as f32).is_finite();
        // Rapier silently stops moving bodies at absurd steps: a step over 1 s is a mistake.
        if !(finite(self.dt) && self.dt > 0.0 && self.dt <= 1.0) {
            return bad(format!("time step {} s is not in (0, 1] s", self.dt));
        }
        if self.substeps == 0 || self.solver_iterations == 0 {
            return bad("substeps and solver iterations must be at least 1".into());
        }
        if !self.gravity.iter().all(|&g| finite(g)) {
            return bad(format!("gravity {:?} is not finite", self.gravity));
        }
        let mass = match self.mass {
            Mass::Fixed { kg } => kg,
            Mass::Density { kg_per_m3 } => kg_per_m3,
        };
        if !(finite(mass) && mass > 0.0) {
            return bad(format!("mass model {:?} is not positive", self.mass));
        }
        if !(finite(self.contact_hz)
            && self.contact_hz > 0.0
            && finite(self.contact_damping)
            && self.contact_damping > 0.0)
        {
            return bad(format!(
                "contact stiffness {} Hz, damping {} must be positive",
                self.contact_hz, self.contact_damping
            ));
        }
        let coefficients = [
            self.allowed_penetration_m,
            self.friction_hand,
            self.friction_object,
            self.restitution_hand,
            self.restitution_object,
            self.contact_recycle_m,
        ];
        if !coefficients.iter().all(|&c| finite(c) && c >= 0.0) {
            return bad(format!(
                "friction / restitution {coefficients:?} must be finite and non-negative"
            ));
        }
        Ok(())
    }
}

/// How the object moved.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DropResult {
    /// Distance (m) the reference point moved: the centre of mass, i.e. the vertex mean
    /// under [`Mass::Fixed`] (the body origin of the legacy code) and the hulls' centroid
    /// under [`Mass::Density`].
    pub translation_m: f64,
    /// Angle (rad, in [0, pi]) of the rotation between the initial and the final pose.
    pub rotation_rad: f64,
    /// Final minus initial position of the reference point (m, scene frame).
    pub final_offset: [f64; 3],
}

/// Drops the object, placed by `object_rotation` (row-major 3x3, a proper rotation) and
/// `object_translation` (object mesh frame -> scene frame: x' = R x + t), onto the static
/// hand under gravity for the given steps. Deterministic: a fresh single-threaded world per
/// call, so the same inputs give the same bits.
pub fn drop_test(
    hand: &StaticHand,
    object: &ObjectBody,
    object_rotation: [[f64; 3]; 3],
    object_translation: [f64; 3],
    params: &DropParams,
) -> Result<DropResult, SimError> {
    let pose = match drop_start(hand, object, object_rotation, object_translation, params)? {
        DropStart::Untouched(fall) => return Ok(fall),
        DropStart::Simulate { pose, .. } => pose,
    };
    let (mut world, body) = scene(hand, object, pose, params);
    let local_com = world.bodies[body].local_center_of_mass();
    run(&mut world, params.steps)?;
    let result = motion(pose, *world.bodies[body].position(), local_com);
    if !(result.translation_m.is_finite() && result.rotation_rad.is_finite()) {
        return Err(SimError::NonFinite {
            step: params.steps,
            steps: params.steps,
        });
    }
    Ok(result)
}

/// How a body moved from pose `start` to `end`, measured at `local_com` (body frame).
pub(crate) fn motion(start: Pose, end: Pose, local_com: Vector) -> DropResult {
    let offset = (end * local_com).as_dvec3() - (start * local_com).as_dvec3();
    let turn = end.rotation * start.rotation.inverse();
    let half_angle = turn
        .xyz()
        .as_dvec3()
        .length()
        .atan2(f64::from(turn.w).abs());
    DropResult {
        translation_m: offset.length(),
        rotation_rad: 2.0 * half_angle,
        final_offset: offset.to_array(),
    }
}

/// How far a free body falls in the test's steps: the integrator (semi-implicit Euler,
/// `substeps` per step) moves it g h^2 N (N + 1) / 2 with h = dt / substeps and N =
/// steps x substeps (35 steps of 1/240 s: 10.72 cm).
pub fn free_fall_m(params: &DropParams) -> f64 {
    let g = params.gravity.iter().map(|c| c * c).sum::<f64>().sqrt();
    g * euler_fall(params.dt, params.steps, params.substeps)
}

/// The distance per unit acceleration that semi-implicit Euler moves a body from rest
/// in `steps` steps of `dt`, each split into `substeps`: h^2 N (N + 1) / 2 with
/// h = dt / substeps and N = steps x substeps.
pub(crate) fn euler_fall(dt: f64, steps: u32, substeps: u32) -> f64 {
    let n = f64::from(steps) * f64::from(substeps);
    let h = dt / f64::from(substeps);
    h * h * n * (n + 1.0) / 2.0
}

/// Contacts are predicted this far ahead (rapier's prediction distance, 2 mm, with room).
const TOUCH_MARGIN_M: f32 = 5e-3;

/// The box (scene frame, with a margin for contacts ahead) that the object sweeps
/// while it falls freely for the whole test from `pose`, and that free fall's result:
/// it falls exactly [`free_fall_m`] along gravity and does not turn.
fn swept_box(
    object: &ObjectBody,
    pose: Pose,
    params: &DropParams,
) -> ((Vector, Vector), DropResult) {
    let corners = object.local_corners().map(|c| pose * c);
    let (mut mins, mut maxs) = (
        Vector::splat(f32::INFINITY),
        Vector::splat(f32::NEG_INFINITY),
    );
    for c in corners {
        mins = mins.min(c);
        maxs = maxs.max(c);
    }
    let fall = free_fall_m(params);
    let g = params.gravity;
    let gn = g.iter().map(|c| c * c).sum::<f64>().sqrt();
    let dir = if gn > 0.0 {
        g.map(|c| c / gn)
    } else {
        [0.0; 3]
    };
    let shift = Vector::new(
        (dir[0] * fall) as f32,
        (dir[1] * fall) as f32,
        (dir[2] * fall) as f32,
    );
    let margin = Vector::splat(TOUCH_MARGIN_M);
    let swept = (
        mins.min(mins + shift) - margin,
        maxs.max(maxs + shift) + margin,
    );
    let free = DropResult {
        translation_m: fall,
        rotation_rad: 0.0,
        final_offset: dir.map(|c| c * fall),
    };
    (swept, free)
}

/// How a drop begins, on any engine.
pub(crate) enum DropStart {
    /// No hand triangle comes near the box the object sweeps while it falls freely for
    /// the whole test ([`swept_box`]): the analytic free fall, without stepping a world.
    /// Most grasps that miss the object end here, in microseconds.
    Untouched(DropResult),
    /// The object's body frame in the scene, and the box it would sweep falling freely
    /// (triangles outside it change nothing; MuJoCo builds only the others).
    Simulate {
        pose: Pose,
        #[cfg_attr(not(feature = "mujoco"), allow(dead_code))]
        swept: (Vector, Vector),
    },
}

/// Checks the parameters and the placement, and decides whether the drop needs a world.
pub(crate) fn drop_start(
    hand: &StaticHand,
    object: &ObjectBody,
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
    params: &DropParams,
) -> Result<DropStart, SimError> {
    params.validate()?;
    let pose = body_pose(object, rotation, translation)?;
    let (swept, free) = swept_box(object, pose, params);
    Ok(if hand.may_touch(swept.0, swept.1) {
        DropStart::Simulate { pose, swept }
    } else {
        DropStart::Untouched(free)
    })
}

/// Steps the world, failing at the first step where rapier had to quarantine a body
/// whose state became NaN or infinite.
fn run(world: &mut PhysicsWorld, steps: u32) -> Result<(), SimError> {
    for step in 1..=steps {
        world.step();
        if !world.quarantine().is_empty() {
            return Err(SimError::NonFinite { step, steps });
        }
    }
    Ok(())
}

/// The body frame (the object's vertex mean) in the scene: x' = R (x_mean + x_local) + t.
pub(crate) fn body_pose(
    object: &ObjectBody,
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
) -> Result<Pose, SimError> {
    let r = rotation;
    let finite = r
        .iter()
        .flatten()
        .chain(&translation)
        .all(|c| c.is_finite());
    let col = |j: usize| Vector::new(r[0][j] as f32, r[1][j] as f32, r[2][j] as f32);
    let m = Matrix::from_cols(col(0), col(1), col(2));
    let orthonormal = (m.transpose() * m - Matrix::IDENTITY)
        .to_cols_array()
        .iter()
        .all(|e| e.abs() < 1e-4);
    if !(finite && orthonormal && m.determinant() > 0.0) {
        return Err(SimError::InvalidInput(format!(
            "object placement {rotation:?} + {translation:?} is not a finite proper rotation and translation"
        )));
    }
    let mean = object.vertex_mean();
    let origin: [f64; 3] =
        [0, 1, 2].map(|i| (0..3).map(|j| r[i][j] * mean[j]).sum::<f64>() + translation[i]);
    Ok(Pose::from_parts(
        Vector::new(origin[0] as f32, origin[1] as f32, origin[2] as f32),
        Rotation::from_mat3(&m).normalize(),
    ))
}

/// A fresh world holding the hand (a collider with no body: static) and the object (a
/// dynamic body whose colliders weigh nothing, so its mass is exactly the model's).
/// Nothing may alter the motion besides gravity and contacts: no sleeping, no damping,
/// no CCD (bullet's defaults have none either).
fn scene(
    hand: &StaticHand,
    object: &ObjectBody,
    pose: Pose,
    params: &DropParams,
) -> (PhysicsWorld, RigidBodyHandle) {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::new(
        params.gravity[0] as f32,
        params.gravity[1] as f32,
        params.gravity[2] as f32,
    );
    world.integration_parameters = IntegrationParameters {
        dt: params.dt as f32,
        num_solver_iterations: params.substeps as usize,
        num_internal_pgs_iterations: params.solver_iterations as usize,
        // Rapier's defaults suit metre-sized bodies: contacts predicted 2 cm ahead turned
        // every finger near the object into constraints (10x slower); hand-object gaps
        // that matter are millimetres.
        normalized_prediction_distance: 2e-3,
        // Rapier's default reuses contacts for 5 cm of drift.
        normalized_contact_recycle_distance: params.contact_recycle_m as f32,
        normalized_allowed_linear_error: params.allowed_penetration_m as f32,
        static_contact_softness: SpringCoefficients::new(
            params.contact_hz as f32,
            params.contact_damping as f32,
        ),
        max_ccd_substeps: 0,
        ..IntegrationParameters::default()
    };
    let product = CoefficientCombineRule::Multiply;
    world.insert_collider(
        ColliderBuilder::new(hand.shape().clone())
            .friction(params.friction_hand as f32)
            .friction_combine_rule(product)
            .restitution(params.restitution_hand as f32)
            .restitution_combine_rule(product),
        None,
    );
    let props = object.mass_properties(&params.mass, params.inertia);
    let body = world.insert_body(crate::bodies::free_body(pose, props));
    world.insert_collider(
        ColliderBuilder::new(object.shape().clone())
            .density(0.0)
            .friction(params.friction_object as f32)
            .friction_combine_rule(product)
            .restitution(params.restitution_object as f32)
            .restitution_combine_rule(product),
        Some(body),
    );
    (world, body)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_state_is_an_error_at_its_step() {
        let (v, f) = (
            [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            [[0, 1, 2]],
        );
        let hand = StaticHand::new(&v, &f).unwrap();
        let hull = vec![
            [0.0, 0.0, 1.0],
            [0.1, 0.0, 1.0],
            [0.0, 0.1, 1.0],
            [0.0, 0.0, 1.1],
        ];
        let object =
            ObjectBody::new(&crate::Decomposition { hulls: vec![hull] }, [0.0; 3], None).unwrap();
        let params = DropParams::legacy([0.0, 0.0, -9.8]);
        let (mut world, body) = scene(&hand, &object, Pose::IDENTITY, &params);
        assert!(run(&mut world, 2).is_ok());
        world.bodies[body].set_linvel(Vector::new(f32::NAN, 0.0, 0.0), true);
        let e = run(&mut world, 3).unwrap_err();
        assert!(
            matches!(e, SimError::NonFinite { step: 1, steps: 3 }),
            "{e}"
        );
    }
}
