//! Scoring one grasp under a protocol. Everything per object comes prepared and
//! shared; everything here is per grasp and independent of every other grasp, which
//! is what makes the pipeline parallel and its output independent of thread count.

use std::sync::{Arc, OnceLock};

use crate::error::{Error, Result};
use crate::geometry::parity::{Precision, TrimeshContains};
use crate::geometry::{Inside, ParityMesh, SurfaceMesh, WindingMesh};
use crate::grasp::GraspRecord;
use crate::hand::{hand_model, sanity, HandContext, HandMesh};
use crate::mesh::{norm, Aabb, Mesh, Vec3};
use crate::metrics::volume::{
    box_grid_volume, deepest_in_hand, filled_volume, shell_volume, Solid,
};
use crate::metrics::{contact, depth, VertexFacts};
use crate::objects::ObjectSet;
use crate::pose::Pose;
use crate::prepared::PreparedObject;
use crate::protocol::{DepthRule, HandFaces, InsideTest, Protocol, SimRule, VolumeRule};
use crate::results::{DirectionResult, Figures, SimOutcome};

/// The physics engine of the drop tests, as results name it.
/// Standard gravity of the published code (m/s^2).
pub const GRAVITY: f64 = 9.8;
/// What the legacy code scores for a simulation that fails (cm).
pub const LEGACY_SIM_FAILURE_CM: f64 = 10.0;
/// `strict`: a grasp holds when the object moves less than this in every direction (cm).
pub const STRICT_HOLD_CM: f64 = 2.0;
/// `strict`: ... and turns less than this (degrees).
pub const STRICT_HOLD_DEG: f64 = 15.0;
/// `strict`: a grasp deeper than this in the object, or whose object reaches this deep
/// into the hand, is not simulated and counts as dropped (m), so that penetration
/// cannot buy a hold.
pub const STRICT_GATE_M: f64 = 0.01;
/// Lattice pitch (m) of the object's depth in the hand that the gate also reads: that of
/// `strict`'s filled-voxel volume.
const OBJECT_DEPTH_PITCH_M: f64 = 0.001;

/// A gravity direction along one axis of the grasp frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Axis {
    /// The axis: 0 x, 1 y, 2 z.
    pub index: usize,
    /// Points along the axis's negative direction.
    pub negative: bool,
}

impl Axis {
    /// The six directions, in the order of `strict`'s holds: +x, -x, +y, -y, +z, -z.
    pub const ALL: [Axis; 6] = [
        Axis {
            index: 0,
            negative: false,
        },
        Axis {
            index: 0,
            negative: true,
        },
        Axis {
            index: 1,
            negative: false,
        },
        Axis {
            index: 1,
            negative: true,
        },
        Axis {
            index: 2,
            negative: false,
        },
        Axis {
            index: 2,
            negative: true,
        },
    ];

    /// Reads `x`, `+x`, `-x`, ... (as `--gravity-axis` takes them).
    pub fn parse(s: &str) -> Result<Axis> {
        let (negative, name) = match s.strip_prefix('-') {
            Some(n) => (true, n),
            None => (false, s.strip_prefix('+').unwrap_or(s)),
        };
        let index = match name {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => {
                return Err(Error::input(format!(
                    "gravity axis `{s}` is not one of x, -x, y, -y, z, -z"
                )))
            }
        };
        Ok(Axis { index, negative })
    }

    /// The vector of length `magnitude` along this direction.
    pub fn vector(self, magnitude: f64) -> [f64; 3] {
        let mut g = [0.0; 3];
        g[self.index] = if self.negative { -magnitude } else { magnitude };
        g
    }

    /// `+x`, `-y`, ...: the name results carry ([`DirectionResult::gravity`]).
    pub fn name(self) -> String {
        format!(
            "{}{}",
            if self.negative { "-" } else { "+" },
            ["x", "y", "z"][self.index]
        )
    }
}

/// Run-wide settings of the scoring, beyond the protocol.
#[derive(Clone, Debug)]
pub struct EvalOptions {
    /// Legacy drop tests: gravity along this axis of the grasp frame (the camera frame
    /// of HO3D/ObMan points y down, hence +y).
    pub gravity_axis: Axis,
    /// Run the protocol's drop test (false under `--no-sim`).
    pub simulate: bool,
    /// Replaces every record's `hand.model`.
    pub hand_model: Option<String>,
    /// The folder with the user's MANO files (MANO_RIGHT/MANO_LEFT .pkl (or .npz)).
    pub mano_dir: Option<std::path::PathBuf>,
    /// VHACD settings; the protocol sets `max_hull_vertices` (see [`EvalOptions::decomposition_for`]).
    pub decomposition: sim::DecompositionParams,
    /// The physics engine of the drop tests (`--engine`; rapier by default).
    pub engine: &'static dyn sim::Engine,
}

impl EvalOptions {
    /// The decomposition a protocol's drop test uses. One for every protocol with the
    /// same vertex cap, so protocols share the cached hulls: pybullet's own call (V-HACD 2
    /// at 10 voxels, voxel-corner hulls) agreed with pybullet's outcomes less often than
    /// exact hulls at resolution 64 (docs/protocols.md, Drop tests).
    pub fn decomposition_for(&self, protocol: &Protocol) -> sim::DecompositionParams {
        sim::DecompositionParams {
            max_hull_vertices: protocol.max_hull_vertices,
            ..self.decomposition.clone()
        }
    }
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            gravity_axis: Axis {
                index: 1,
                negative: false,
            },
            simulate: true,
            hand_model: None,
            mano_dir: None,
            decomposition: sim::DecompositionParams::default(),
            engine: &sim::Rapier,
        }
    }
}

/// Scores grasps of one object set under one protocol.
pub struct Evaluator<'a> {
    /// The object set the grasps name their objects from.
    pub objects: &'a ObjectSet,
    /// The protocol every grasp is scored under.
    pub protocol: &'static Protocol,
    /// The run's settings.
    pub options: EvalOptions,
    cache: sim::DecompositionCache,
    prepared: Vec<OnceLock<Result<Arc<PreparedObject>, String>>>,
    warn: &'a (dyn Fn(String) + Sync),
}

impl<'a> Evaluator<'a> {
    /// `warn` receives one message per object that needs one (e.g. not watertight).
    pub fn new(
        objects: &'a ObjectSet,
        protocol: &'static Protocol,
        options: EvalOptions,
        cache: sim::DecompositionCache,
        warn: &'a (dyn Fn(String) + Sync),
    ) -> Self {
        let prepared = objects.objects.iter().map(|_| OnceLock::new()).collect();
        Evaluator {
            objects,
            protocol,
            options,
            cache,
            prepared,
            warn,
        }
    }

    fn object(&self, id: &str) -> Result<Arc<PreparedObject>> {
        let i = self.objects.position(id).ok_or_else(|| {
            Error::input(format!(
                "unknown object `{id}`: it is not in the object set `{}` ({}): fix the record's `object`, or pass the set that has it with --objects",
                self.objects.name, self.objects.source
            ))
        })?;
        self.prepared[i]
            .get_or_init(|| {
                let p = PreparedObject::new(&self.objects.objects[i]).map_err(|e| e.to_string())?;
                if !p.watertight {
                    (self.warn)(format!(
                        "object `{id}` is not watertight; its inside test ({}) may misjudge points near its holes",
                        match self.protocol.inside {
                            InsideTest::Parity | InsideTest::PlainParity => "ray parity, as the published code",
                            InsideTest::WindingNumber => "winding number, robust to holes",
                            InsideTest::PseudoNormal => "pseudo-normal sign, as the published code",
                        }
                    ));
                }
                Ok(Arc::new(p))
            })
            .clone()
            .map_err(Error::input)
    }

    /// Scores one grasp; the error is the grasp's `status`.
    pub fn evaluate(&self, rec: &GraspRecord, ctx: &HandContext) -> Result<Figures> {
        let pose = rec.pose()?;
        let model_name = self
            .options
            .hand_model
            .as_deref()
            .unwrap_or(&rec.hand.model);
        let hand = hand_model(model_name).and_then(|m| m.build(&rec.hand, ctx))?;
        let object = self.object(&rec.object)?;
        check_hand(&hand)?;
        // Units are checked for records only: `evaluate_hand` also scores made-up meshes.
        sanity::check_size(&hand)?;
        sanity::check_reach(&hand, &rec.object, &object.mesh.aabb(), &pose)?;
        score(self, &object, &pose, &hand)
    }

    /// Scores a hand that is already a mesh, with the object placed by `pose`.
    pub fn evaluate_hand(&self, object: &str, pose: &Pose, hand: &HandMesh) -> Result<Figures> {
        let object = self.object(object)?;
        check_hand(hand)?;
        score(self, &object, pose, hand)
    }
}

fn check_hand(hand: &HandMesh) -> Result<()> {
    hand.open().validate("hand mesh")?;
    // A mesh hand has one face set for both; check the closed one only when it differs.
    if hand.closed_faces != hand.open_faces {
        hand.closed().validate("hand mesh (closed)")?;
    }
    Ok(())
}

fn score(ev: &Evaluator, object: &PreparedObject, pose: &Pose, hand: &HandMesh) -> Result<Figures> {
    let p = ev.protocol;
    let local: Vec<Vec3> = hand
        .vertices
        .iter()
        .map(|v| pose.apply_inverse(*v))
        .collect();

    let inside = inside_flags(p.inside, object, pose, hand, &local)?;
    let distance = local
        .iter()
        .zip(&inside)
        .map(|(v, &ins)| {
            if ins {
                Some(match p.depth {
                    DepthRule::Surface => object.surface.distance(*v),
                    DepthRule::NearestVertex => nearest_vertex_distance(&object.mesh, *v),
                })
            } else {
                object.surface.distance_within(*v, p.contact_m)
            }
        })
        .collect();
    let facts = VertexFacts { inside, distance };
    let d = depth::penetration(&facts);
    let in_contact = contact::contact_map(&facts, p.contact_m);
    let open = hand.open();
    let area = contact::area_fraction(&open, &in_contact);
    let tight = p
        .contact_tight_m
        .map(|t| contact::contact_map(&facts, t).iter().any(|c| *c));

    let (volume_m3, _) = volume(p.volume, object, pose, hand, d.n_inside)?;

    let sim = if ev.options.simulate && p.sim != SimRule::None {
        let depth = Penetration {
            hand_in_object_m: d.max_m,
            // Only `strict` gates, and a grasp already over the gate needs no second depth.
            object_in_hand_m: if p.sim == SimRule::Strict && d.max_m <= STRICT_GATE_M {
                overlap(object, pose, &hand.closed(), |h, o, region| {
                    deepest_in_hand(h, o, region, OBJECT_DEPTH_PITCH_M)
                })?
                .unwrap_or(0.0)
            } else {
                0.0
            },
        };
        Some(simulate(ev, object, pose, hand, depth)?)
    } else {
        None
    };
    let displacement_cm = sim.as_ref().and_then(|s| s.displacement_cm);
    Ok(Figures {
        max_depth_cm: d.max_m * 100.0,
        mean_depth_cm: d.mean_m * 100.0,
        n_inside: d.n_inside,
        volume_cm3: volume_m3 * 1e6,
        contact: in_contact.iter().any(|c| *c),
        n_contact: in_contact.iter().filter(|c| **c).count(),
        contact_2mm: tight,
        contact_area_frac: area,
        displacement_cm,
        sim,
        contact_vertices: p.keep_contact_map.then(|| {
            in_contact
                .iter()
                .enumerate()
                .filter(|(_, c)| **c)
                .map(|(i, _)| i as u32)
                .collect()
        }),
        keypoints_cm: hand
            .keypoints
            .as_deref()
            .and_then(crate::metrics::diversity::canonical_keypoints_cm),
    })
}

/// OakInk's depth: the distance to the nearest object vertex (brute force over the
/// vertices, as its `cdist`; only inside hand vertices ask).
fn nearest_vertex_distance(mesh: &Mesh, p: Vec3) -> f64 {
    mesh.vertices
        .iter()
        .map(|q| {
            let d = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
            d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        })
        .fold(f64::INFINITY, f64::min)
        .sqrt()
}

/// Which hand vertices the protocol's inside test puts inside the object. The parity
/// test runs where the original does, on the object posed into the hand's frame
/// (GraspTTA's in f32); the others run on the hand's vertices in the object's frame
/// (`local`).
fn inside_flags(
    test: InsideTest,
    object: &PreparedObject,
    pose: &Pose,
    hand: &HandMesh,
    local: &[Vec3],
) -> Result<Vec<bool>> {
    let posed_parity;
    Ok(match test {
        InsideTest::Parity | InsideTest::PlainParity => {
            let precision = match test {
                InsideTest::Parity => Precision::Torch32,
                _ => Precision::Plain64,
            };
            let pm = if pose.is_identity() && precision == Precision::Torch32 {
                object.parity()
            } else {
                posed_parity =
                    ParityMesh::new(&object.mesh.map_vertices(|v| pose.apply(*v)), precision);
                &posed_parity
            };
            hand.vertices.iter().map(|v| pm.contains(*v)).collect()
        }
        InsideTest::WindingNumber => local
            .iter()
            .map(|v| object.winding().contains(*v))
            .collect(),
        InsideTest::PseudoNormal => {
            let oriented = object.oriented()?;
            local.iter().map(|v| oriented.contains(*v)).collect()
        }
    })
}

/// The protocol's intersection volume (m^3) and the count it came from (voxels or grid
/// cells); `n_inside` is the number of hand vertices inside the object.
fn volume(
    rule: VolumeRule,
    object: &PreparedObject,
    pose: &Pose,
    hand: &HandMesh,
    n_inside: usize,
) -> Result<(f64, usize)> {
    Ok(match rule {
        VolumeRule::SurfaceShell {
            pitch_m,
            hand: faces,
        } => {
            let hm = pick(hand, faces);
            // The published code asks trimesh: `hand_mesh.contains(voxel centres)`.
            let inside = TrimeshContains::new(&hm);
            let pts = object.shell_points(pitch_m)?;
            shell_volume(
                pts.iter().map(|q| pose.apply(*q)),
                &hm.aabb(),
                |c| inside.contains(c),
                pitch_m,
            )
        }
        VolumeRule::Filled {
            pitch_m,
            hand: faces,
        } => overlap(object, pose, &pick(hand, faces), |a, b, region| {
            filled_volume(a, b, region, pitch_m)
        })?
        .unwrap_or((0.0, 0)),
        // HALO returns no volume when no hand vertex is inside the object.
        VolumeRule::BoxGrid { .. } if n_inside == 0 => (0.0, 0),
        VolumeRule::ObjectVoxels { n, hand: faces } => {
            let hm = pick(hand, faces);
            let (centres, voxel) = object.filled_voxels(n)?;
            // OakInk's check_mesh_contains: ray parity against the watertight hand
            // (libmesh's test, which has no determinant offset).
            let pm = ParityMesh::new(&hm, Precision::Plain64);
            let reach = hm.aabb();
            let count = centres
                .iter()
                .map(|c| pose.apply(*c))
                .filter(|c| reach.contains(c) && pm.contains(*c))
                .count();
            (count as f64 * voxel, count)
        }
        VolumeRule::BoxGrid {
            pitch_m,
            hand: faces,
        } => overlap(object, pose, &pick(hand, faces), |a, b, region| {
            box_grid_volume(a, b, region, pitch_m)
        })?
        .unwrap_or((0.0, 0)),
    })
}

/// What `measure` finds in the hand mesh `hm` and the object as solids, over the
/// overlap of their boxes (hand frame); `None` when the boxes do not overlap.
fn overlap<T>(
    object: &PreparedObject,
    pose: &Pose,
    hm: &Mesh,
    measure: impl FnOnce(&Solid, &Solid, &Aabb) -> T,
) -> Result<Option<T>> {
    let hs = SurfaceMesh::new(hm, "hand mesh")?;
    let hw = WindingMesh::new(hm);
    let identity = |q: Vec3| q;
    let to_object = |q: Vec3| pose.apply_inverse(q);
    let hand_solid = Solid {
        surface: &hs,
        winding: &hw,
        watertight: hm.is_watertight(),
        to_local: &identity,
    };
    let object_solid = Solid {
        surface: &object.surface,
        winding: object.winding(),
        watertight: object.watertight,
        to_local: &to_object,
    };
    let object_box = Aabb::of_points(
        &object
            .mesh
            .vertices
            .iter()
            .map(|q| pose.apply(*q))
            .collect::<Vec<_>>(),
    );
    Ok(hm
        .aabb()
        .intersection(&object_box)
        .map(|region| measure(&hand_solid, &object_solid, &region)))
}

fn pick(hand: &HandMesh, faces: HandFaces) -> Mesh {
    match faces {
        HandFaces::Open => hand.open(),
        HandFaces::Closed => hand.closed(),
        HandFaces::Sealed => hand.sealed(),
    }
}

/// The drop test a simulation rule runs, under `gravity` (the legacy parameters for
/// `SimRule::None`, which never simulates).
fn drop_params(rule: SimRule, gravity: [f64; 3]) -> sim::DropParams {
    match rule {
        SimRule::Strict => sim::DropParams::strict(gravity),
        SimRule::Legacy | SimRule::LegacyFromOrigin | SimRule::None => {
            sim::DropParams::legacy(gravity)
        }
    }
}

/// The protocol's drop test. A legacy simulation that fails scores 10 cm and is
/// flagged, as the published code does; a failing strict one has no displacement and
/// counts as dropped.
fn simulate(
    ev: &Evaluator,
    object: &PreparedObject,
    pose: &Pose,
    hand: &HandMesh,
    depth: Penetration,
) -> Result<SimOutcome> {
    let p = ev.protocol;
    // Decomposed once per object in its own frame (GraspTTA runs V-HACD on the posed
    // mesh; exact hulls at resolution 64 barely depend on the pose, and a cached
    // decomposition is what makes a warm run fast).
    let body = object.body(&ev.cache, &ev.options.decomposition_for(p))?;
    match p.sim {
        SimRule::None => Err(Error::input(format!(
            "protocol `{}` has no drop test",
            p.name
        ))),
        SimRule::Legacy | SimRule::LegacyFromOrigin => {
            Ok(legacy_drop(ev, object, &body, pose, hand))
        }
        SimRule::Strict => {
            // A gated grasp is not simulated: it needs no pregrasp, so no distance queries.
            let gated = depth.gated();
            let gap = |points: &[Vec3], cap: f64| {
                if gated {
                    cap
                } else {
                    gap_to(object, pose, points, cap)
                }
            };
            let near = |p: Vec3, band: f64| near_to(object, pose, p, band);
            let params = crate::articulation::ArticulationParams::strict();
            match crate::articulation::articulate(hand, &gap, &near, &params) {
                Some(art) => Ok(actuated(ev.options.engine, &body, pose, &art, depth)),
                None => {
                    (ev.warn)(STATIC_STRICT_WARNING.into());
                    Ok(static_strict(ev, &body, pose, hand, depth))
                }
            }
        }
    }
}

/// What a run says when `strict` met a mesh hand.
pub const STATIC_STRICT_WARNING: &str = "strict: mesh hands (no skeleton) cannot squeeze; their grasps ran the static drop (sim_mode = static in the JSONL)";

/// A simulation that could not run or blew up: flagged, with the legacy code's 10 cm
/// where a legacy protocol scores one; never held.
fn sim_failure(
    engine: &dyn sim::Engine,
    rule: SimRule,
    e: String,
    directions: Vec<DirectionResult>,
) -> SimOutcome {
    let legacy = rule != SimRule::Strict;
    SimOutcome {
        mode: mode_name(rule).into(),
        engine: engine.label(),
        failed: true,
        error: Some(e),
        displacement_cm: legacy.then_some(LEGACY_SIM_FAILURE_CM),
        success: (!legacy).then_some(false),
        sim_mode: None,
        sim_status: None,
        directions,
    }
}

fn direction(axis: Axis, r: &sim::DropResult) -> DirectionResult {
    DirectionResult {
        gravity: axis.name(),
        translation_cm: r.translation_m * 100.0,
        rotation_deg: r.rotation_rad.to_degrees(),
    }
}

/// The legacy drop: the static hand, gravity along the option's axis, 35 steps.
fn legacy_drop(
    ev: &Evaluator,
    object: &PreparedObject,
    body: &sim::ObjectBody,
    pose: &Pose,
    hand: &HandMesh,
) -> SimOutcome {
    let p = ev.protocol;
    let axis = ev.options.gravity_axis;
    let params = drop_params(p.sim, axis.vector(GRAVITY));
    let hm = pick(hand, p.sim_hand);
    let engine = ev.options.engine;
    let result = sim::StaticHand::with_sides(&hm.vertices, &hm.faces, params.hand_sides)
        .and_then(|h| engine.drop_test(&h, body, pose.rotation, pose.translation, &params));
    match result {
        Ok(r) => {
            let d = direction(axis, &r);
            let displacement = if p.sim == SimRule::LegacyFromOrigin {
                // OakInk: norm of the final centre (vertex mean), not of its change.
                let c = pose.apply(object.vertex_mean);
                let o = r.final_offset;
                norm([c[0] + o[0], c[1] + o[1], c[2] + o[2]]) * 100.0
            } else {
                d.translation_cm
            };
            SimOutcome {
                mode: mode_name(p.sim).into(),
                engine: engine.label(),
                failed: false,
                error: None,
                displacement_cm: Some(displacement),
                success: Some(d.translation_cm < STRICT_HOLD_CM),
                sim_mode: None,
                sim_status: None,
                directions: vec![d],
            }
        }
        Err(e) => sim_failure(engine, p.sim, e.to_string(), vec![]),
    }
}

/// How far grasp-frame points are from the object, up to `margin`: the nearest one's
/// surface distance, 0 when their centroid is inside.
pub fn gap_to(object: &PreparedObject, pose: &Pose, points: &[Vec3], margin: f64) -> f64 {
    if points.is_empty() {
        return margin;
    }
    let local: Vec<Vec3> = points.iter().map(|v| pose.apply_inverse(*v)).collect();
    let nearest = local
        .iter()
        .filter_map(|v| object.surface.distance_within(*v, margin))
        .fold(margin, f64::min);
    if object.winding().contains(crate::placement::mean(&local)) {
        0.0
    } else {
        nearest
    }
}

/// A grasp-frame point's distance from the object and the object's outward normal
/// (grasp frame) at its closest point, when within `band` (m).
pub fn near_to(object: &PreparedObject, pose: &Pose, p: Vec3, band: f64) -> Option<(f64, Vec3)> {
    let (d, n) = object.surface.normal_within(pose.apply_inverse(p), band)?;
    Some((d, pose.rotate(n)))
}

/// `strict` with a parametric hand: the penetration gate, then the articulated hand's
/// squeeze and six holds against m g.
fn actuated(
    engine: &dyn sim::Engine,
    body: &sim::ObjectBody,
    pose: &Pose,
    art: &crate::articulation::Articulation,
    depth: Penetration,
) -> SimOutcome {
    let mut notes = Vec::new();
    if !art.clamped.is_empty() {
        notes.push(format!(
            "outside the human range, not driven farther: {}",
            art.clamped.join(", ")
        ));
    }
    let outcome = |success, displacement_cm, directions, notes: Vec<String>| SimOutcome {
        mode: mode_name(SimRule::Strict).into(),
        engine: engine.label(),
        failed: false,
        error: None,
        displacement_cm,
        success: Some(success),
        sim_mode: Some("actuated".into()),
        sim_status: (!notes.is_empty()).then(|| notes.join("; ")),
        directions,
    };
    let params = sim::SqueezeParams::strict();
    if let Some(note) = depth.gate_note() {
        notes.insert(0, note);
        // Dropped as if nothing held it, so that a mean displacement does not reward
        // the penetration that the gate exists to punish.
        return outcome(false, Some(params.free_flight_m() * 100.0), vec![], notes);
    }
    let with_mode = |mut o: SimOutcome| {
        o.sim_mode = Some("actuated".into());
        o
    };
    let hand = match sim::ArticulatedHand::new(&art.links) {
        Ok(h) => h,
        Err(e) => return with_mode(sim_failure(engine, SimRule::Strict, e.to_string(), vec![])),
    };
    let capsules = hand.fallback_links();
    if !capsules.is_empty() {
        notes.push(format!(
            "capsules for hulls with no volume: {}",
            capsules.join(", ")
        ));
    }
    let forces = Axis::ALL.map(|a| a.vector(1.0));
    match engine.squeeze_test(
        &hand,
        body,
        pose.rotation,
        pose.translation,
        &params,
        &forces,
    ) {
        Ok(r) => {
            let dirs: Vec<DirectionResult> = Axis::ALL
                .iter()
                .zip(&r.directions)
                .map(|(a, d)| direction(*a, d))
                .collect();
            let held = dirs
                .iter()
                .all(|d| d.translation_cm < STRICT_HOLD_CM && d.rotation_deg < STRICT_HOLD_DEG);
            let worst = dirs.iter().map(|d| d.translation_cm).fold(0.0, f64::max);
            outcome(held, Some(worst), dirs, notes)
        }
        Err(e) => with_mode(sim_failure(engine, SimRule::Strict, e.to_string(), vec![])),
    }
}

/// How deep hand and object are in each other at the grasp pose (m): what `strict`'s
/// penetration gate reads.
#[derive(Clone, Copy, Debug)]
struct Penetration {
    /// The max depth: the deepest hand vertex inside the object.
    hand_in_object_m: f64,
    /// The deepest point of the object inside the hand ([`deepest_in_hand`]): a thin
    /// wall through a finger or the palm, which no hand vertex is deep in.
    object_in_hand_m: f64,
}

impl Penetration {
    /// Whether the gate stops the grasp: either depth over [`STRICT_GATE_M`].
    fn gated(&self) -> bool {
        self.hand_in_object_m.max(self.object_in_hand_m) > STRICT_GATE_M
    }

    /// What `sim_status` says of a grasp that the gate stops (`None`: not stopped).
    fn gate_note(&self) -> Option<String> {
        if !self.gated() {
            return None;
        }
        let limit = STRICT_GATE_M * 100.0;
        let (hand, object) = (self.hand_in_object_m * 100.0, self.object_in_hand_m * 100.0);
        let what = if self.hand_in_object_m > STRICT_GATE_M {
            format!("max depth {hand:.2} cm exceeds {limit:.0} cm")
        } else {
            format!("the object reaches {object:.2} cm into the hand (max depth {hand:.2} cm), over {limit:.0} cm")
        };
        Some(format!("gated: {what}, not simulated, counted as dropped"))
    }
}

/// `strict` with a mesh hand, which cannot squeeze: the penetration gate (a static hand
/// grips only by interpenetration, so without it depth would buy a pass), then the static
/// hand, the object dropped for 1 s in each of six directions.
fn static_strict(
    ev: &Evaluator,
    body: &sim::ObjectBody,
    pose: &Pose,
    hand: &HandMesh,
    depth: Penetration,
) -> SimOutcome {
    let p = ev.protocol;
    let engine = ev.options.engine;
    let outcome = |displacement_cm: f64, status: String, directions| SimOutcome {
        mode: mode_name(p.sim).into(),
        engine: engine.label(),
        failed: false,
        error: None,
        displacement_cm: Some(displacement_cm),
        success: Some(displacement_cm < STRICT_HOLD_CM),
        sim_mode: Some("static".into()),
        sim_status: Some(status),
        directions,
    };
    if let Some(note) = depth.gate_note() {
        // Displaced as far as a free fall of the whole drop, as a grasp nothing holds.
        let fall = sim::free_fall_m(&drop_params(p.sim, [0.0, 0.0, GRAVITY]));
        return outcome(fall * 100.0, note, vec![]);
    }
    let hm = pick(hand, p.sim_hand);
    let sides = drop_params(p.sim, [0.0; 3]).hand_sides;
    let fail = |e: String, dirs| SimOutcome {
        sim_mode: Some("static".into()),
        ..sim_failure(engine, p.sim, e, dirs)
    };
    let static_hand = match sim::StaticHand::with_sides(&hm.vertices, &hm.faces, sides) {
        Ok(h) => h,
        Err(e) => return fail(e.to_string(), vec![]),
    };
    let mut dirs = vec![];
    for axis in Axis::ALL {
        let params = drop_params(p.sim, axis.vector(GRAVITY));
        match engine.drop_test(&static_hand, body, pose.rotation, pose.translation, &params) {
            Ok(r) => dirs.push(direction(axis, &r)),
            Err(e) => return fail(format!("gravity {}: {e}", axis.name()), dirs),
        }
    }
    let worst = dirs.iter().map(|d| d.translation_cm).fold(0.0, f64::max);
    outcome(
        worst,
        "a mesh hand has no joints: the static drop".into(),
        dirs,
    )
}

fn mode_name(s: SimRule) -> &'static str {
    match s {
        SimRule::Legacy => "legacy",
        SimRule::Strict => "strict",
        SimRule::None => "none",
        SimRule::LegacyFromOrigin => "legacy-from-origin",
    }
}
