//! MuJoCo 3.17.0 (through `mujoco-rs`) as a second engine: the same scene description
//! and schedules as the rapier backend, built as MJCF (see [`mjcf`]) and stepped by
//! MuJoCo. What cannot be engine-neutral (MuJoCo's soft contacts, its friction rule,
//! the motors' armature) is set here and written down in docs/protocols.md.

mod mjcf;

use std::sync::Once;

use mujoco_rs::prelude::{MjData, MjModel};
use rapier3d::math::{Pose, Rotation, Vector};

use crate::drop_test::{drop_start, motion, DropStart, Inertia};
use crate::engine::Engine;
use crate::squeeze::{bounding_radius, flight_box, flown, squeeze_start};
use crate::{
    ArticulatedHand, DropParams, DropResult, HandSides, ObjectBody, SimError, SqueezeParams,
    SqueezeResult, StaticHand,
};
use mjcf::{solref, Contact, Mjcf, Options};

/// Rotor inertia (kg m^2) added to every finger joint. A finger link weighs a few
/// grams (inertia ~1e-7 kg m^2): with the motors' 8 N m/rad, its natural frequency is
/// thousands of rad/s, which an explicit position gain at 1/480 s cannot follow. 1e-4
/// brings it near 280 rad/s (a 22 ms period, ten steps), still fast beside the 0.1 s ramp.
pub const MUJOCO_ARMATURE: f64 = 1e-4;

/// Warnings that mean MuJoCo found the state unusable (bad positions, velocities or
/// accelerations) and reset it: the run is a failure, never a result.
const BAD_STATE_WARNINGS: [usize; 3] = [3, 4, 5];

/// MuJoCo 3.17.0.
#[derive(Debug)]
pub struct Mujoco;

/// MuJoCo's messages go to the `log` crate (silent unless a logger is installed),
/// not to MUJOCO_LOG.TXT in the working directory; set once, before any model.
fn quiet() {
    static HOOK: Once = Once::new();
    // SAFETY: `Once` holds every other thread that would reach MuJoCo until it is done.
    HOOK.call_once(|| unsafe { mujoco_rs::prelude::install_logging_hook() });
}

fn load(xml: &str) -> Result<MjModel, SimError> {
    quiet();
    MjModel::from_xml_string(xml)
        .map_err(|e| SimError::InvalidInput(format!("MuJoCo refused the scene: {e}")))
}

/// The object's body frame in the world (its free joint's position and quaternion).
fn object_pose(data: &MjData<&MjModel>) -> Pose {
    let q = data.qpos();
    Pose::from_parts(
        Vector::new(q[0] as f32, q[1] as f32, q[2] as f32),
        Rotation::from_xyzw(q[4] as f32, q[5] as f32, q[6] as f32, q[3] as f32).normalize(),
    )
}

/// Steps `n` times, failing when MuJoCo flagged and reset a bad state or the object's
/// state is not finite.
fn advance(data: &mut MjData<&MjModel>, n: u32, step: u32) -> Result<(), SimError> {
    for _ in 0..n {
        data.step();
    }
    let warned = BAD_STATE_WARNINGS
        .iter()
        .any(|&w| data.ffi().warning[w].number > 0);
    if warned
        || !data.qpos()[..7]
            .iter()
            .chain(&data.qvel()[..6])
            .all(|c| c.is_finite())
    {
        return Err(SimError::NonFinite { step, steps: step });
    }
    Ok(())
}

impl Engine for Mujoco {
    fn name(&self) -> &'static str {
        "mujoco"
    }

    fn version(&self) -> String {
        mujoco_rs::mujoco_version().to_string()
    }

    fn parameters(&self) -> serde_json::Value {
        serde_json::json!({
            "solver": "Newton",
            "iterations": "static drops: solver_iterations; squeeze: 25 x solver_iterations",
            "integrator": {"static drops": "Euler", "squeeze": "implicitfast"},
            "cone": "elliptic",
            "multiccd": true,
            "solref": "(1 / (2 pi contact_hz), 1), at least two time steps",
            "friction": "the pair's combined coefficient on both geoms",
            "armature_kg_m2": MUJOCO_ARMATURE,
            "two_sided_prism_m": mjcf::PRISM_M,
            "outward_prism_m": mjcf::OUTWARD_PRISM_M,
            "prism_overlap_m": mjcf::PRISM_OVERLAP_M,
        })
    }

    fn drop_test(
        &self,
        hand: &StaticHand,
        object: &ObjectBody,
        object_rotation: [[f64; 3]; 3],
        object_translation: [f64; 3],
        params: &DropParams,
    ) -> Result<DropResult, SimError> {
        let start = drop_start(hand, object, object_rotation, object_translation, params)?;
        let (pose, (lo, hi)) = match start {
            DropStart::Untouched(fall) => return Ok(fall),
            DropStart::Simulate { pose, swept } => (pose, swept),
        };
        // Only triangles the falling object can reach: the others change nothing.
        let (vertices, faces, sides) = hand.triangles();
        let near: Vec<[u32; 3]> = faces
            .iter()
            .filter(|f| {
                let p = f.map(|i| vertices[i as usize]);
                (0..3).all(|k| {
                    let (a, b) = (f64::from(lo[k]), f64::from(hi[k]));
                    p.iter().any(|v| v[k] >= a) && p.iter().any(|v| v[k] <= b)
                })
            })
            .copied()
            .collect();
        let mut m = Mjcf::default();
        m.static_hand(
            &vertices,
            &near,
            sides == HandSides::TwoSided,
            hand.trimesh(),
        )?;
        let props = object.mass_properties(&params.mass, params.inertia);
        m.object(pose, &object.hull_points(), &props)?;
        let xml = m.finish(
            &Options {
                timestep: params.dt / f64::from(params.substeps),
                gravity: params.gravity,
                integrator: "Euler",
                iterations: params.solver_iterations,
            },
            &Contact {
                // bullet multiplies the two coefficients; MuJoCo takes the larger.
                friction: params.friction_hand * params.friction_object,
                solref: solref(params.contact_hz),
            },
            // Link density: the static hand has no links.
            1000.0,
        )?;
        let model = load(&xml)?;
        let mut data = model.make_data();
        for step in 1..=params.steps {
            advance(&mut data, params.substeps, step)?;
        }
        Ok(motion(pose, object_pose(&data), props.local_com))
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
        let start = squeeze_start(
            object,
            object_rotation,
            object_translation,
            params,
            directions,
        )?;
        let mut m = Mjcf::default();
        let props = object.mass_properties(&params.mass, Inertia::Hulls);
        m.object(start, &object.hull_points(), &props)?;
        m.articulated(
            hand,
            [params.joint_stiffness, params.joint_damping],
            MUJOCO_ARMATURE,
        )?;
        let xml = m.finish(
            &Options {
                timestep: params.dt / f64::from(params.substeps),
                gravity: [0.0; 3],
                integrator: "implicitfast",
                iterations: params.solver_iterations.max(1) * 25,
            },
            &Contact {
                friction: params.friction,
                solref: solref(params.contact_hz),
            },
            params.link_density,
        )?;
        let model = load(&xml)?;
        let mut data = model.make_data();
        let local_com = props.local_com;
        let com = |data: &MjData<&MjModel>| object_pose(data) * local_com;
        let origin = start * local_com;
        let check = |data: &MjData<&MjModel>| {
            let travel = f64::from((com(data) - origin).length());
            let speed = f64::from(object_velocity(data, local_com)[0].length());
            if travel > params.max_travel_m || speed > params.max_speed_m_s {
                Err(SimError::Diverged {
                    travel_m: travel,
                    speed_m_s: speed,
                })
            } else {
                Ok(())
            }
        };
        let set_targets = |data: &mut MjData<&MjModel>, fraction: f64| {
            let targets: Vec<f64> = m
                .actuated
                .iter()
                .map(|&(i, k)| {
                    hand.links[i]
                        .joint
                        .as_ref()
                        .expect("actuated links have joints")
                        .squeeze[k]
                        * fraction
                })
                .collect();
            data.ctrl_mut().copy_from_slice(&targets);
        };
        let ramp = params.steps(params.ramp_s).max(1);
        for step in 1..=ramp {
            set_targets(&mut data, f64::from(step) / f64::from(ramp));
            advance(&mut data, params.substeps, step)?;
            check(&data)?;
        }
        for step in 1..=params.steps(params.settle_s) {
            advance(&mut data, params.substeps, ramp + step)?;
            check(&data)?;
        }
        let settled_pose = object_pose(&data);
        let settle = motion(start, settled_pose, local_com);
        let saved = data.clone();
        let hold = params.steps(params.hold_s);
        let rest_steps = params.steps(params.rest_s).max(1);
        let mass = f64::from(props.mass());
        let mut results = Vec::with_capacity(directions.len());
        let mut from_settled = Vec::with_capacity(directions.len());
        let mut free_from = Vec::with_capacity(directions.len());
        let radius = bounding_radius(object, local_com);
        for d in directions {
            let mut data = saved.clone();
            // SAFETY: body 1 (the object) exists, xfrc_applied holds 6 per body.
            unsafe {
                let xfrc = data.ffi_mut().xfrc_applied;
                for (k, c) in d.iter().enumerate() {
                    *xfrc.add(6 + k) = c * mass * params.gravity;
                }
            }
            let accel = Vector::new(d[0] as f32, d[1] as f32, d[2] as f32) * params.gravity as f32;
            let mut still = 0;
            let mut exit = None;
            for step in 1..=hold {
                advance(&mut data, params.substeps, step)?;
                if step == hold {
                    break;
                }
                let velocity = object_velocity(&data, local_com);
                let (lo, hi) =
                    flight_box(com(&data), velocity[0], accel, params, hold - step, radius);
                if clear_of_hand(&model, &data, lo, hi) {
                    exit = Some(step);
                    break;
                }
                check(&data)?;
                let resting = f64::from(velocity[0].length()) < params.rest_speed_m_s
                    && f64::from(velocity[1].length()) < params.rest_spin_rad_s;
                still = if resting { still + 1 } else { 0 };
                if still >= rest_steps {
                    break;
                }
            }
            let end = match exit {
                Some(step) => flown(
                    object_pose(&data),
                    local_com,
                    object_velocity(&data, local_com),
                    accel,
                    params,
                    hold - step,
                ),
                None => object_pose(&data),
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
}

/// The object's centre-of-mass velocity and angular velocity (world frame). A free
/// joint's velocity is that of the body origin (world frame), its angular velocity in
/// the body frame.
fn object_velocity(data: &MjData<&MjModel>, local_com: Vector) -> [Vector; 2] {
    let v = data.qvel();
    let pose = object_pose(data);
    let w = pose.rotation * Vector::new(v[3] as f32, v[4] as f32, v[5] as f32);
    let lin =
        Vector::new(v[0] as f32, v[1] as f32, v[2] as f32) + w.cross(pose.rotation * local_com);
    [lin, w]
}

/// Whether every hand geom's bounding sphere lies outside the box.
fn clear_of_hand(model: &MjModel, data: &MjData<&MjModel>, lo: Vector, hi: Vector) -> bool {
    let (m, d) = (model.ffi(), data.ffi());
    let n = m.ngeom as usize;
    // SAFETY: MuJoCo sizes these arrays by ngeom (xpos: 3 per geom).
    let (body, rbound, xpos) = unsafe {
        (
            std::slice::from_raw_parts(m.geom_bodyid, n),
            std::slice::from_raw_parts(m.geom_rbound, n),
            std::slice::from_raw_parts(d.geom_xpos, 3 * n),
        )
    };
    (0..n).filter(|&g| body[g] != 1).all(|g| {
        let r = rbound[g];
        (0..3).any(|k| {
            let c = xpos[3 * g + k];
            c - r > f64::from(hi[k]) || c + r < f64::from(lo[k])
        })
    })
}
