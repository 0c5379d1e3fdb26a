//! The `strict` simulation: an articulated hand squeezes the object, then holds it
//! against a force of its own weight along each of several directions.
//!
//! Schedule (DexGraspNet / BODex practice): gravity off; the joints' motor targets are
//! ramped from the grasp pose to the squeeze targets, then held while the scene settles;
//! that state is saved; for each direction it is restored and the force m g is applied to
//! the object. Each direction reports the object's motion relative to its pose at the
//! start (before the squeeze).

use rapier3d::math::{Pose, Vector};
use rapier3d::prelude::{
    CoefficientCombineRule, ColliderBuilder, GenericJointBuilder, Group, IntegrationParameters,
    InteractionGroups, InteractionTestMode, JointAxesMask, JointAxis, MotorModel,
    MultibodyJointHandle, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle, SpringCoefficients,
};
use serde::{Deserialize, Serialize};

use crate::articulated::{to_vec, ArticulatedHand, JointSpec};
use crate::drop_test::{body_pose, euler_fall, motion, Inertia, Mass};
use crate::{DropResult, ObjectBody, SimError};

/// Everything that defines a squeeze test besides the bodies (serializable, so that
/// results can record it). Reasons for each value are in docs/protocols.md.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SqueezeParams {
    /// Time step (s).
    pub dt: f64,
    /// Substeps per step (rapier's `num_solver_iterations`).
    pub substeps: u32,
    /// Velocity iterations per substep.
    pub solver_iterations: u32,
    /// Time over which the motor targets go linearly from the grasp to the squeeze (s).
    pub ramp_s: f64,
    /// Time the squeeze targets are held before the state is saved (s).
    pub settle_s: f64,
    /// Time the force is applied in each direction (s).
    pub hold_s: f64,
    /// The force along each direction is the object's mass times this (m/s^2).
    pub gravity: f64,
    /// The object's mass model.
    pub mass: Mass,
    /// Density of the finger links (kg/m^3).
    pub link_density: f64,
    /// Friction between skin and object (the pair's coefficient).
    pub friction: f64,
    /// Joint stiffness (N m / rad) and damping (N m s / rad) of the position control.
    pub joint_stiffness: f64,
    /// See `joint_stiffness`.
    pub joint_damping: f64,
    /// Penetration (m) the contact solver leaves uncorrected.
    pub allowed_penetration_m: f64,
    /// The fastest the contact solver pushes overlapping bodies apart (m/s): rapier's
    /// default, 3 m/s, flings an object whose grasp starts a few millimetres deep.
    pub max_corrective_velocity_m_s: f64,
    /// Stiffness of contacts as a spring: natural frequency (Hz) and damping ratio.
    pub contact_hz: f64,
    /// See `contact_hz`.
    pub contact_damping: f64,
    /// A hold ends early once the object has moved slower than this (m/s, and this many
    /// rad/s) for `rest_s`: it is at rest against the force, and stays where it is.
    pub rest_speed_m_s: f64,
    /// See `rest_speed_m_s`.
    pub rest_spin_rad_s: f64,
    /// See `rest_speed_m_s` (s).
    pub rest_s: f64,
    /// A simulated state with the object faster than this (m/s) has diverged: a force
    /// of m g for `hold_s` cannot reach it.
    pub max_speed_m_s: f64,
    /// A simulated state with the object farther than this from its start (m) has been
    /// thrown: the simulation diverged.
    pub max_travel_m: f64,
}

impl SqueezeParams {
    /// graspbench's `strict` squeeze (docs/protocols.md, Simulation).
    pub fn strict() -> Self {
        Self {
            dt: 1.0 / 240.0,
            substeps: 2,
            solver_iterations: 4,
            ramp_s: 0.1,
            settle_s: 0.1,
            hold_s: 0.5,
            gravity: 9.8,
            mass: Mass::Density { kg_per_m3: 500.0 },
            link_density: 1100.0,
            friction: 1.0,
            joint_stiffness: 8.0,
            joint_damping: 0.05,
            allowed_penetration_m: 5e-4,
            max_corrective_velocity_m_s: 0.02,
            contact_hz: 60.0,
            contact_damping: 5.0,
            rest_speed_m_s: 1e-3,
            rest_spin_rad_s: 1e-2,
            rest_s: 0.05,
            max_speed_m_s: 10.0,
            max_travel_m: 1.0,
        }
    }

    pub(crate) fn validate(&self) -> Result<(), SimError> {
        let positive = [
            self.dt,
            self.gravity,
            self.link_density,
            self.max_speed_m_s,
            self.max_travel_m,
        ];
        let non_negative = [
            self.ramp_s,
            self.settle_s,
            self.hold_s,
            self.friction,
            self.joint_stiffness,
            self.joint_damping,
            self.allowed_penetration_m,
            self.max_corrective_velocity_m_s,
            self.rest_speed_m_s,
            self.rest_spin_rad_s,
            self.rest_s,
            self.contact_hz,
            self.contact_damping,
        ];
        let finite = |x: &f64| (*x as f32).is_finite();
        let ok = positive.iter().all(|x| finite(x) && *x > 0.0)
            && non_negative.iter().all(|x| finite(x) && *x >= 0.0)
            && self.dt <= 1.0
            && self.substeps > 0
            && self.solver_iterations > 0
            && match self.mass {
                Mass::Fixed { kg } => finite(&kg) && kg > 0.0,
                Mass::Density { kg_per_m3 } => finite(&kg_per_m3) && kg_per_m3 > 0.0,
            };
        if ok {
            Ok(())
        } else {
            Err(SimError::InvalidInput(format!(
                "squeeze parameters {self:?} are not positive and finite"
            )))
        }
    }

    /// How far an object that nothing holds moves in one hold: the integrator's
    /// g h^2 N (N + 1) / 2 over the hold's N substeps of h (0.5 s at 1/240 s, two
    /// substeps: 123.0 cm).
    pub fn free_flight_m(&self) -> f64 {
        self.gravity * euler_fall(self.dt, self.steps(self.hold_s), self.substeps)
    }

    pub(crate) fn steps(&self, seconds: f64) -> u32 {
        (seconds / self.dt).round() as u32
    }
}

/// What the squeeze did and how the object moved in each direction.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SqueezeResult {
    /// The object's motion from its start to the saved, squeezed state.
    pub settle: DropResult,
    /// Per direction, in the order given: the object's motion from its start to the end
    /// of the hold.
    pub directions: Vec<DropResult>,
    /// Per direction, the object's motion from the squeezed state to the end of the hold.
    pub from_settled: Vec<DropResult>,
    /// Per direction, the time (s) from which the object was in free flight, away from
    /// every link, and its motion was finished in closed form; `None` when simulated to
    /// the end or to rest.
    pub free_from_s: Vec<Option<f64>>,
}

/// Contacts between hand links are off: the links' hulls overlap at the grasp pose
/// (neighbouring fingers' hulls, the palm's with the proximal phalanges), and contacts
/// between them would push the fingers apart at the first step.
const HAND: Group = Group::GROUP_1;
const OBJECT: Group = Group::GROUP_2;

/// Margin (m) around the links' boxes inside which the object counts as near the hand.
const NEAR_HAND_M: f32 = 1e-2;

/// Squeezes and holds the object, placed by `object_rotation` (row-major, proper) and
/// `object_translation` (object mesh frame -> scene frame), against a force of its weight
/// along each of `directions` (unit vectors, scene frame). Deterministic: fresh
/// single-threaded worlds, the squeezed state restored for each direction.
pub fn squeeze_test(
    hand: &ArticulatedHand,
    object: &ObjectBody,
    object_rotation: [[f64; 3]; 3],
    object_translation: [f64; 3],
    params: &SqueezeParams,
    directions: &[[f64; 3]],
) -> Result<SqueezeResult, SimError> {
    let start = squeeze_start(
        object,
        object_rotation,
        object_translation,
        params,
        directions,
    )?;
    let mut scene = Scene::new(hand, object, start, params);
    let local_com = scene.world.bodies[scene.object].local_center_of_mass();
    let ramp = params.steps(params.ramp_s).max(1);
    for step in 1..=ramp {
        scene.set_targets(hand, f64::from(step) / f64::from(ramp));
        scene.step(params, start, local_com, step)?;
    }
    for step in 1..=params.steps(params.settle_s) {
        scene.step(params, start, local_com, ramp + step)?;
    }
    let settled_pose = *scene.world.bodies[scene.object].position();
    let settle = motion(start, settled_pose, local_com);
    let saved = Snapshot::of(&scene.world);
    let mass = scene.world.bodies[scene.object].mass();
    let hold = params.steps(params.hold_s);
    let mut results = Vec::with_capacity(directions.len());
    let mut free_from = Vec::with_capacity(directions.len());
    let mut from_settled = Vec::with_capacity(directions.len());
    for d in directions {
        saved.restore_into(&mut scene.world);
        let force = to_vec(d) * (mass * params.gravity as f32);
        scene.world.bodies[scene.object].add_force(force, true);
        let mut exit = None;
        let rest_steps = params.steps(params.rest_s).max(1);
        let mut still = 0;
        for step in 1..=hold {
            scene.step(params, start, local_com, step)?;
            if step == hold {
                break;
            }
            if scene.in_free_flight(params, force / mass, hold - step) {
                exit = Some(step);
                break;
            }
            let body = &scene.world.bodies[scene.object];
            let resting = f64::from(body.linvel().length()) < params.rest_speed_m_s
                && f64::from(body.angvel().length()) < params.rest_spin_rad_s;
            still = if resting { still + 1 } else { 0 };
            if still >= rest_steps {
                break;
            }
        }
        let end = match exit {
            Some(step) => scene.fly(params, force / mass, hold - step),
            None => *scene.world.bodies[scene.object].position(),
        };
        results.push(motion(start, end, local_com));
        from_settled.push(motion(settled_pose, end, local_com));
        free_from.push(exit.map(|s| f64::from(s) * params.dt));
    }
    Ok(SqueezeResult {
        settle,
        directions: results,
        from_settled,
        free_from_s: free_from,
    })
}

/// What both engines' squeeze tests check first: the parameters, the force directions
/// (unit vectors) and the object's placement, as the object body's starting pose.
pub(crate) fn squeeze_start(
    object: &ObjectBody,
    object_rotation: [[f64; 3]; 3],
    object_translation: [f64; 3],
    params: &SqueezeParams,
    directions: &[[f64; 3]],
) -> Result<Pose, SimError> {
    params.validate()?;
    for d in directions {
        let n = d.iter().map(|c| c * c).sum::<f64>().sqrt();
        if !((n - 1.0).abs() < 1e-6) {
            return Err(SimError::InvalidInput(format!(
                "force direction {d:?} is not a unit vector"
            )));
        }
    }
    body_pose(object, object_rotation, object_translation)
}

/// A world with the hand and the object, and the handles the schedule drives.
struct Scene {
    world: PhysicsWorld,
    object: RigidBodyHandle,
    links: Vec<RigidBodyHandle>,
    joints: Vec<Option<MultibodyJointHandle>>,
    /// Bounding radius of the object's shape about its centre of mass (m).
    radius: f32,
}

impl Scene {
    fn new(
        hand: &ArticulatedHand,
        object: &ObjectBody,
        pose: Pose,
        params: &SqueezeParams,
    ) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::ZERO;
        world.integration_parameters = IntegrationParameters {
            dt: params.dt as f32,
            num_solver_iterations: params.substeps as usize,
            num_internal_pgs_iterations: params.solver_iterations as usize,
            normalized_prediction_distance: 2e-3,
            normalized_contact_recycle_distance: 5e-4,
            normalized_allowed_linear_error: params.allowed_penetration_m as f32,
            normalized_max_corrective_velocity: params.max_corrective_velocity_m_s as f32,
            contact_softness: SpringCoefficients::new(
                params.contact_hz as f32,
                params.contact_damping as f32,
            ),
            static_contact_softness: SpringCoefficients::new(
                params.contact_hz as f32,
                params.contact_damping as f32,
            ),
            max_ccd_substeps: 0,
            ..IntegrationParameters::default()
        };
        let groups =
            |me: Group, other: Group| InteractionGroups::new(me, other, InteractionTestMode::And);
        let min = CoefficientCombineRule::Min;
        let mut links = Vec::with_capacity(hand.links.len());
        let mut joints = Vec::with_capacity(hand.links.len());
        for link in &hand.links {
            let builder = match link.parent {
                None => RigidBodyBuilder::fixed(),
                Some(_) => RigidBodyBuilder::dynamic(),
            };
            let body = world.insert_body(
                builder
                    .pose(link.frame)
                    .can_sleep(false)
                    .linear_damping(0.0)
                    .angular_damping(0.0),
            );
            world.insert_collider(
                ColliderBuilder::new(link.shape.clone())
                    .density(params.link_density as f32)
                    .friction(params.friction as f32)
                    .friction_combine_rule(min)
                    .restitution(0.0)
                    .collision_groups(groups(HAND, OBJECT)),
                Some(body),
            );
            let joint = match (link.parent, &link.joint) {
                (Some(p), Some(spec)) => {
                    let parent_frame = hand.links[p].frame;
                    let locked = if spec.hinge {
                        JointAxesMask::LOCKED_REVOLUTE_AXES
                    } else {
                        JointAxesMask::LOCKED_SPHERICAL_AXES
                    };
                    let mut b = GenericJointBuilder::new(locked)
                        .local_frame1(parent_frame.inverse() * link.frame)
                        .local_frame2(Pose::IDENTITY)
                        .contacts_enabled(false);
                    for (k, axis) in free_axes(spec) {
                        b = b
                            .limits(axis, [spec.limits[k][0] as f32, spec.limits[k][1] as f32])
                            .motor_model(axis, MotorModel::ForceBased)
                            .motor_position(
                                axis,
                                0.0,
                                params.joint_stiffness as f32,
                                params.joint_damping as f32,
                            )
                            .motor_max_force(axis, spec.max_torque[k] as f32);
                    }
                    world.insert_multibody_joint(links[p], body, b.build())
                }
                _ => None,
            };
            links.push(body);
            joints.push(joint);
        }
        let props = object.mass_properties(&params.mass, Inertia::Hulls);
        let body = world.insert_body(crate::bodies::free_body(pose, props));
        world.insert_collider(
            ColliderBuilder::new(object.shape().clone())
                .density(0.0)
                .friction(params.friction as f32)
                .friction_combine_rule(min)
                .restitution(0.0)
                .collision_groups(groups(OBJECT, HAND)),
            Some(body),
        );
        let radius = bounding_radius(object, world.bodies[body].local_center_of_mass());
        Self {
            world,
            object: body,
            links,
            joints,
            radius,
        }
    }

    /// Sets every motor's target to `fraction` of the way from the grasp to the squeeze.
    fn set_targets(&mut self, hand: &ArticulatedHand, fraction: f64) {
        for (link, handle) in hand.links.iter().zip(&self.joints) {
            let (Some(spec), Some(handle)) = (&link.joint, handle) else {
                continue;
            };
            let Some((multibody, id)) = self.world.multibody_joints.get_mut(*handle) else {
                continue;
            };
            let joint = &mut multibody.link_mut(id).expect("the joint's link").joint.data;
            for (k, axis) in free_axes(spec) {
                let motor = joint.motor(axis).copied().unwrap_or_default();
                joint.set_motor_position(
                    axis,
                    (spec.squeeze[k] * fraction) as f32,
                    motor.stiffness,
                    motor.damping,
                );
            }
        }
    }

    /// One step, failing when the state is not finite or the object is thrown.
    fn step(
        &mut self,
        params: &SqueezeParams,
        start: Pose,
        local_com: Vector,
        step: u32,
    ) -> Result<(), SimError> {
        self.world.step();
        let body = &self.world.bodies[self.object];
        let travel = (body.position() * local_com - start * local_com).length();
        let speed = body.linvel().length();
        if !self.world.quarantine().is_empty() || !(travel.is_finite() && speed.is_finite()) {
            return Err(SimError::NonFinite { step, steps: step });
        }
        if f64::from(travel) > params.max_travel_m || f64::from(speed) > params.max_speed_m_s {
            return Err(SimError::Diverged {
                travel_m: f64::from(travel),
                speed_m_s: f64::from(speed),
            });
        }
        Ok(())
    }

    /// Whether the object, flying freely under `accel` for the remaining steps, stays
    /// clear of every link's box (with a margin): then nothing can touch it again.
    fn in_free_flight(&self, params: &SqueezeParams, accel: Vector, steps_left: u32) -> bool {
        let body = &self.world.bodies[self.object];
        let (lo, hi) = flight_box(
            body.center_of_mass(),
            body.linvel(),
            accel,
            params,
            steps_left,
            self.radius,
        );
        self.links.iter().all(|&h| {
            self.world.bodies[h].colliders().iter().all(|&ch| {
                let b = self.world.colliders[ch].compute_aabb();
                b.mins.cmpgt(hi).any() || b.maxs.cmplt(lo).any()
            })
        })
    }

    /// The object's pose after flying freely for `steps` more steps.
    fn fly(&self, params: &SqueezeParams, accel: Vector, steps: u32) -> Pose {
        let body = &self.world.bodies[self.object];
        flown(
            *body.position(),
            body.local_center_of_mass(),
            [body.linvel(), body.angvel()],
            accel,
            params,
            steps,
        )
    }
}

/// The box that the object's centre of mass, at `c` with velocity `v`, sweeps flying
/// freely under `accel` for `steps` steps, grown by the object's bounding `radius` and
/// a margin (m): a link outside it cannot touch the object again. The path is a
/// parabola: its box is that of its ends and its extreme points.
pub(crate) fn flight_box(
    c: Vector,
    v: Vector,
    accel: Vector,
    params: &SqueezeParams,
    steps: u32,
    radius: f32,
) -> (Vector, Vector) {
    let end = free_flight(c, v, accel, params, steps);
    let t_total = steps as f32 * params.dt as f32;
    let mut lo = c.min(end);
    let mut hi = c.max(end);
    for axis in 0..3 {
        let (v, a) = (v[axis], accel[axis]);
        if a != 0.0 {
            let t = -v / a;
            if t > 0.0 && t < t_total {
                let x = c[axis] + v * t + 0.5 * a * t * t;
                lo[axis] = lo[axis].min(x);
                hi[axis] = hi[axis].max(x);
            }
        }
    }
    let grow = Vector::splat(radius + NEAR_HAND_M);
    (lo - grow, hi + grow)
}

/// The pose of a body at `pose` (centre of mass `local_com`, body frame) with linear and
/// angular velocity `velocity` (world frame) after flying freely for `steps` more
/// steps: the integrator's own recurrence for the translation, a constant angular
/// velocity for the rotation.
pub(crate) fn flown(
    pose: Pose,
    local_com: Vector,
    velocity: [Vector; 2],
    accel: Vector,
    params: &SqueezeParams,
    steps: u32,
) -> Pose {
    let dt = params.dt as f32;
    let com = free_flight(pose * local_com, velocity[0], accel, params, steps);
    let turn = rapier3d::math::Rotation::from_scaled_axis(velocity[1] * (dt * steps as f32));
    let rotation = (turn * pose.rotation).normalize();
    Pose::from_parts(com - rotation * local_com, rotation)
}

/// The object's bounding radius about its centre of mass `com` (body frame).
pub(crate) fn bounding_radius(object: &ObjectBody, com: Vector) -> f32 {
    object
        .local_corners()
        .iter()
        .map(|c| (*c - com).length())
        .fold(0.0, f32::max)
}

/// The joint's turning axes with their index in [`JointSpec`]'s per-axis fields.
fn free_axes(spec: &JointSpec) -> impl Iterator<Item = (usize, JointAxis)> {
    let axes = [JointAxis::AngX, JointAxis::AngY, JointAxis::AngZ];
    axes.into_iter()
        .enumerate()
        .take(if spec.hinge { 1 } else { 3 })
}

/// Semi-implicit Euler under a constant acceleration, as the integrator steps it: after
/// n steps of dt, each split into substeps, the position moves v n dt + a
/// [`euler_fall`].
fn free_flight(x: Vector, v: Vector, a: Vector, params: &SqueezeParams, n: u32) -> Vector {
    let fall = euler_fall(params.dt, n, params.substeps) as f32;
    x + v * (n as f32 * params.dt as f32) + a * fall
}

/// The state a direction starts from: everything a world holds besides its workspaces.
struct Snapshot {
    world: PhysicsWorld,
}

impl Snapshot {
    fn of(w: &PhysicsWorld) -> Self {
        Self {
            world: PhysicsWorld {
                gravity: w.gravity,
                integration_parameters: w.integration_parameters,
                islands: w.islands.clone(),
                broad_phase: w.broad_phase.clone(),
                narrow_phase: w.narrow_phase.clone(),
                bodies: w.bodies.clone(),
                colliders: w.colliders.clone(),
                impulse_joints: w.impulse_joints.clone(),
                multibody_joints: w.multibody_joints.clone(),
                soft_bodies: w.soft_bodies.clone(),
                ..PhysicsWorld::new()
            },
        }
    }

    /// Replaces the world's state by the saved one, with fresh workspaces, so that each
    /// direction runs as if it were the only one.
    fn restore_into(&self, w: &mut PhysicsWorld) {
        *w = Snapshot::of(&self.world).world;
    }
}
