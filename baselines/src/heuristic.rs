//! `heuristic`: a grasp planner for the open hand with no training data.
//!
//! For an object and a seed:
//! 1. **Approach**: a surface point and its outward normal, either a random surface
//!    sample or the extreme sample along a random principal axis (± direction); points
//!    whose normal is blocked by the object within [`CLEARANCE`] (concavities, a mug's
//!    inside) are redrawn.
//! 2. **Palm**: the flat hand turned so that its palm normal is minus the surface
//!    normal, rolled about it (half the time with the fingers across the object's
//!    longest principal axis, so they wrap around it), palm centre over the point, then
//!    moved along the normal to the closest distance at which no vertex is more than
//!    [`CONTACT_DEPTH`] inside (bisection on the distance).
//! 3. **Fingers**: each finger closes base to tip: stage k turns joints k..3 together
//!    towards their limits ([`crate::hand_frame::MAX_FLEX_DEG`]) until a vertex of the moving part is
//!    [`CONTACT_DEPTH`] in (steps then bisection on the angle), then joint k is kept.
//!    The thumb is closed at each of [`THUMB_TWISTS_DEG`] (its base turned about its own
//!    bone, which swings its flexion across the palm) and the twist whose contacts best
//!    oppose the fingers' is kept: flexion alone curls the open hand's thumb out of the
//!    palm's plane, beside the fingers rather than against them.
//! 4. **Choice**: steps 1-3 are done for [`CANDIDATES`] approaches; the one whose
//!    contacts best oppose each other ([`Planner::imbalance`]: the least net wrench that
//!    pushes along the contacts' normals can leave on the object) is kept, ties to the
//!    lower objective. A hand whose fingers only curl toward the wrist cannot squeeze
//!    without pushing the object away; one with a thumb or palm opposite can.
//!    A candidate the object reaches more than [`PIERCE_LIMIT`] into
//!    ([`Planner::object_in_hand`]) comes after every other: the vertex tests of steps
//!    2-3 do not see a thin wall pass between a finger's vertices, which `strict` gates.
//! 5. **Refinement**: [`REFINE_STEPS`] Adam steps on rotation, translation and the 15
//!    flexion angles of G-HOP's refinement objective (cm^2): for each of the 6 contact
//!    zones, the squared distance of its closest vertex when that is outside and within
//!    5 cm (0 when a zone vertex is inside), plus [`PENETRATION_WEIGHT`] x the squared
//!    depth of every inside vertex. Gradients are analytic: the closest surface point
//!    gives each vertex's distance gradient, the kinematic tree its motion per
//!    parameter. The best iterate is kept, unless it lets the object in past
//!    [`PIERCE_LIMIT`] where the unrefined grasp did not.
//!
//! Everything is seeded and single-threaded per grasp, so a grasp depends on its seed
//! only.

use harness::error::{Error, Result};
use harness::generate::{GenerateOptions, GraspGenerator, Prepared, Target};
use harness::geometry::PseudoNormalMesh;
use harness::grasp::GraspRecord;
use harness::grip::Contact;
use harness::hand::kinematics::N_JOINTS;
use harness::mat3::{self, Mat3};
use harness::mesh::{add, cross, dot, norm, scale, sub, Mesh, Vec3};
use harness::placement::{bisect_n, mean, SignedDistance};
use harness::Pose;

use harness::rng::SplitMix64;

use crate::hand_frame::{
    frame, record, HandConfig, HandFrame, PosedHand, SurfaceSamples, THUMB_BASE,
};

/// How far inside (m) the palm and each finger go before they stop.
pub const CONTACT_DEPTH: f64 = 0.0015;
/// The approach normal must be free of the object for this far (m).
pub const CLEARANCE: f64 = 0.08;
pub const REFINE_STEPS: usize = 40;
/// Adam step sizes: translation (m), rotation (rad), flexion (rad).
pub const LR: [f64; 3] = [5e-4, 5e-3, 1e-2];
pub const PENETRATION_WEIGHT: f64 = 1.0;
/// Contact zones attract their closest vertex from at most this far (m).
pub const ZONE_REACH: f64 = 0.05;
/// Approaches tried per grasp; the best opposed one is refined. On the HO3D objects'
/// 80 grasps (`-n 8 --seed 0`), `strict` held 15 with 4 candidates chosen by how they
/// surround the object, 26 with 12 chosen by opposition, 23 with 24 (docs/protocols.md).
pub const CANDIDATES: usize = 12;
/// Twists of the thumb's base toward the fingers (degrees, [`HandConfig::thumb_twist`])
/// the planner closes the thumb at, keeping the best opposed; within `strict`'s thumb
/// range (±45).
pub const THUMB_TWISTS_DEG: [f64; 4] = [0.0, 15.0, 30.0, 40.0];
/// A candidate whose object reaches farther than this into the hand (m,
/// [`Planner::object_in_hand`]) is chosen only when every candidate does: half of
/// `strict`'s gate.
pub const PIERCE_LIMIT: f64 = 0.005;
/// A vertex this close to the surface (m) is a contact for [`Planner::imbalance`].
pub const CONTACT_BAND: f64 = 0.003;
/// [`Planner::imbalance`] balances at most this many contacts (every k-th vertex).
const IMBALANCE_CONTACTS: usize = 48;
/// The lever (m) at which [`Planner::imbalance`] weighs a torque as a force.
const IMBALANCE_LEVER: f64 = 0.05;
/// Vertices outside the zones are looked at only this close to the surface, or inside.
const NEAR: f64 = 0.01;
/// Sign-grid cells along the object's longest side.
const SIGN_GRID_CELLS: usize = 40;

/// A planned grasp and how it was found.
#[derive(Clone, Debug)]
pub struct Plan {
    pub config: HandConfig,
    pub approach_point: Vec3,
    pub approach_normal: Vec3,
    /// [`Planner::imbalance`] of the chosen candidate before refinement.
    pub imbalance: f64,
    /// The objective after closing the fingers and after refinement (cm^2).
    pub objective_before: f64,
    pub objective_after: f64,
}

/// G-HOP's refinement objective, by part (cm^2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Objective {
    pub missed_contact: f64,
    pub penetration: f64,
    /// The deepest vertex (m, 0 when none is inside).
    pub max_depth: f64,
}

impl Objective {
    pub fn total(&self) -> f64 {
        self.missed_contact + PENETRATION_WEIGHT * self.penetration
    }
}

/// The planner readied for one object.
pub struct Planner {
    pub field: SignedDistance,
    samples: SurfaceSamples,
    centroid: Vec3,
    /// Principal axes, largest spread first.
    axes: [Vec3; 3],
}

impl Planner {
    pub fn new(mesh: &Mesh, what: &str) -> Result<Planner> {
        mesh.validate(what)?;
        if mesh.faces.is_empty() {
            return Err(Error::mesh(what, "has no faces"));
        }
        let field = SignedDistance::new(mesh, what)?.with_sign_grid(mesh, SIGN_GRID_CELLS);
        let samples = SurfaceSamples::new(mesh, 2048, 0x5eed);
        let pts: Vec<Vec3> = samples.points.iter().map(|s| s.0).collect();
        let centroid = mean(&pts);
        let mut cov = [[0.0; 3]; 3];
        for p in &pts {
            let d = sub(*p, centroid);
            for a in 0..3 {
                for b in 0..3 {
                    cov[a][b] += d[a] * d[b] / pts.len() as f64;
                }
            }
        }
        Ok(Planner {
            field,
            samples,
            centroid,
            axes: principal_axes(cov),
        })
    }

    /// The grasp of a seed: [`CANDIDATES`] approaches placed and closed, the one whose
    /// contacts best oppose each other ([`Planner::imbalance`]) refined.
    pub fn plan(&self, hand: &HandFrame, seed: u64) -> Plan {
        let mut rng = SplitMix64::seeded(seed);
        let mut best: Option<((bool, f64), f64, Vec3, Vec3, HandConfig)> = None;
        for _ in 0..CANDIDATES {
            let (point, normal) = self.approach(&mut rng);
            let roll_dir = self.roll(&mut rng, normal);
            let mut config = self.place_palm(hand, point, normal, roll_dir);
            let imbalance = self.close_fingers(hand, &mut config);
            // A candidate the object passes through comes after every other.
            let clear = self.object_in_hand(hand, &config) <= PIERCE_LIMIT;
            let score = (clear, -imbalance);
            let objective = self.objective(hand, &config).total();
            let better = best
                .as_ref()
                .is_none_or(|b| (score, -objective) > (b.0, -b.1));
            if better {
                best = Some((score, objective, point, normal, config));
            }
        }
        let (score, objective_before, point, normal, config) = best.expect("candidates");
        let refined = self.refine(hand, &config, REFINE_STEPS);
        // Refinement sees hand vertices only: it may close a finger onto a thin wall.
        let config = if score.0 && self.object_in_hand(hand, &refined) > PIERCE_LIMIT {
            config
        } else {
            refined
        };
        let objective_after = self.objective(hand, &config).total();
        Plan {
            config,
            approach_point: point,
            approach_normal: normal,
            imbalance: -score.1,
            objective_before,
            objective_after,
        }
    }

    /// How far the contacts (vertices within [`CONTACT_BAND`] of the surface) are from
    /// opposing each other: the net force and torque (about their centroid, per
    /// [`IMBALANCE_LEVER`]) that the best non-negative pushes along their inward normals,
    /// summing to 1, leave on the object ([`harness::grip::balanced_forces`], no
    /// friction). 0 when some pushes cancel exactly (a pinch, fingers against the palm),
    /// near 1 when every contact pushes the same way; 1 without contacts.
    pub fn imbalance(&self, hand: &HandFrame, cfg: &HandConfig) -> f64 {
        let n = hand.hand.rig.v_template.len();
        balance(self.contacts(hand, &hand.posed(cfg), 0..n))
    }

    /// The hand's contacts among vertices `which` (in order), each with its vertex.
    fn contacts(
        &self,
        hand: &HandFrame,
        posed: &PosedHand,
        which: impl Iterator<Item = usize>,
    ) -> Vec<(usize, Contact)> {
        which
            .filter_map(|i| {
                let v = hand.vertex(posed, i);
                let (sd, c) = self.field.closest_within(v, CONTACT_BAND)?;
                let d = sd.abs();
                // The outward normal at c is (v - c)/d outside and (c - v)/d inside.
                (d >= 1e-5).then(|| {
                    let normal = scale(sub(v, c), sd.signum() / d);
                    (
                        i,
                        Contact {
                            link: 1,
                            point: v,
                            normal,
                        },
                    )
                })
            })
            .collect()
    }

    /// How far (m) the object reaches into the closed hand at `cfg`: the deepest of the
    /// object's surface samples inside the hand, by its distance from the hand's surface
    /// (0 when none is). Closing and refinement see hand vertices inside the object; a
    /// wall thinner than a finger passes between them unseen, and `strict` gates a grasp
    /// whose object reaches more than 1 cm into the hand.
    pub fn object_in_hand(&self, hand: &HandFrame, cfg: &HandConfig) -> f64 {
        let posed = hand.posed(cfg);
        let n = hand.hand.rig.v_template.len();
        let mesh = Mesh {
            vertices: (0..n).map(|i| hand.vertex(&posed, i)).collect(),
            faces: hand.hand.closed_faces.to_vec(),
        };
        let b = mesh.aabb();
        let near: Vec<Vec3> = self
            .samples
            .points
            .iter()
            .map(|s| s.0)
            .filter(|p| b.contains(p))
            .collect();
        if near.is_empty() {
            return 0.0;
        }
        // The closed hand is manifold and consistently oriented, so the closest feature's
        // pseudo-normal decides inside in the same query as the distance.
        let field = PseudoNormalMesh::new(&mesh, "the posed hand")
            .expect("the open hand's closed mesh is manifold and oriented");
        near.iter()
            .map(|&p| -field.signed_distance(p))
            .fold(0.0, f64::max)
    }

    /// A surface point and outward normal with a clear approach.
    pub fn approach(&self, rng: &mut SplitMix64) -> (Vec3, Vec3) {
        let mut fallback = None;
        for _ in 0..32 {
            let (p, n) = if rng.next_f64() < 0.5 {
                self.samples.pick(rng)
            } else {
                let d = scale(
                    self.axes[rng.below(3)],
                    if rng.next_f64() < 0.5 { -1.0 } else { 1.0 },
                );
                self.extreme_sample(d, rng)
            };
            let Some(n) = self.outward(p, n) else {
                continue;
            };
            fallback.get_or_insert((p, n));
            let clear = [0.01, 0.02, 0.04, CLEARANCE]
                .iter()
                .all(|&s| self.field.at(add(p, scale(n, s))) > 0.5 * s);
            if clear {
                return (p, n);
            }
        }
        fallback.unwrap_or_else(|| {
            let (p, n) = self.samples.points[0];
            (p, n)
        })
    }

    /// A random sample among those facing `d` and near the extreme along it.
    fn extreme_sample(&self, d: Vec3, rng: &mut SplitMix64) -> (Vec3, Vec3) {
        let reach = |p: Vec3| dot(sub(p, self.centroid), d);
        let top = self
            .samples
            .points
            .iter()
            .map(|s| reach(s.0))
            .fold(f64::NEG_INFINITY, f64::max);
        let candidates: Vec<&(Vec3, Vec3)> = self
            .samples
            .points
            .iter()
            .filter(|s| dot(s.1, d).abs() > 0.8 && reach(s.0) >= top - 0.2 * top.abs() - 1e-4)
            .collect();
        if candidates.is_empty() {
            return self.samples.pick(rng);
        }
        *candidates[rng.below(candidates.len())]
    }

    /// The normal turned outward (meshes' windings are not always consistent), or
    /// `None` where the field cannot tell.
    fn outward(&self, p: Vec3, n: Vec3) -> Option<Vec3> {
        let e = 0.002;
        let (a, b) = (
            self.field.at(add(p, scale(n, e))),
            self.field.at(sub(p, scale(n, e))),
        );
        if a > 0.0 && a >= b {
            Some(n)
        } else if b > 0.0 && b > a {
            Some(scale(n, -1.0))
        } else {
            None
        }
    }

    /// The fingers' direction in the palm plane: half the time across the longest
    /// principal axis (±20 degrees), otherwise any.
    fn roll(&self, rng: &mut SplitMix64, normal: Vec3) -> Vec3 {
        let n = normal;
        let across = cross(self.axes[0], n);
        if rng.next_f64() < 0.5 && norm(across) > 0.3 {
            let a = scale(
                across,
                if rng.next_f64() < 0.5 { -1.0 } else { 1.0 } / norm(across),
            );
            rotate_about(a, n, rng.range(-20.0, 20.0).to_radians())
        } else {
            let t = any_perpendicular(n);
            rotate_about(t, n, rng.range(0.0, 2.0 * std::f64::consts::PI))
        }
    }

    /// The flat hand, palm facing the surface at `point`, fingers along `fingers`,
    /// moved along the normal to the nearest distance at which it is at most
    /// [`CONTACT_DEPTH`] in.
    pub fn place_palm(
        &self,
        hand: &HandFrame,
        point: Vec3,
        normal: Vec3,
        fingers: Vec3,
    ) -> HandConfig {
        let target_n = scale(normal, -1.0);
        let target_b = cross(target_n, fingers);
        let rest_b = cross(hand.palm_normal, hand.finger_dir);
        // R maps (palm normal, fingers, their cross) at rest onto the targets.
        let mut rotation = [[0.0; 3]; 3];
        for (a, row) in rotation.iter_mut().enumerate() {
            for (b, x) in row.iter_mut().enumerate() {
                *x = target_n[a] * hand.palm_normal[b]
                    + fingers[a] * hand.finger_dir[b]
                    + target_b[a] * rest_b[b];
            }
        }
        let all: Vec<usize> = (0..hand.hand.rig.v_template.len()).collect();
        let at = |h: f64| {
            HandConfig::with_palm_at(
                hand,
                rotation,
                add(point, scale(normal, h)),
                [0.0; N_JOINTS - 1],
            )
        };
        let ok = |h: f64| {
            let cfg = at(h);
            !hand.too_deep(&self.field, &hand.posed(&cfg), &all, CONTACT_DEPTH)
        };
        let h = if ok(0.0) {
            -bisect_n(0.0, 0.03, 14, |s| ok(-s))
        } else {
            let step = 0.005;
            let mut h = step;
            while h < 0.3 && !ok(h) {
                h += step;
            }
            -bisect_n(-h, -(h - step), 14, |s| ok(-s))
        };
        at(h)
    }

    /// Closes each finger base to tip until it is [`CONTACT_DEPTH`] in, the thumb at the
    /// twist that best opposes the fingers ([`Planner::oppose_thumb`]); the closed hand's
    /// [`Planner::imbalance`].
    pub fn close_fingers(&self, hand: &HandFrame, cfg: &mut HandConfig) -> f64 {
        for finger in 0..4 {
            self.close_finger(hand, cfg, finger);
        }
        self.oppose_thumb(hand, cfg)
    }

    /// Closes the thumb at each of [`THUMB_TWISTS_DEG`] and keeps the one whose contacts
    /// best oppose the rest ([`Planner::imbalance`], returned), ties to the smaller twist;
    /// a twist that puts the open thumb more than [`CONTACT_DEPTH`] in is skipped.
    fn oppose_thumb(&self, hand: &HandFrame, cfg: &mut HandConfig) -> f64 {
        let thumb = &hand.segments[THUMB_BASE - 1];
        // Vertices the thumb does not move touch the same whatever its twist.
        let n = hand.hand.rig.v_template.len();
        let fixed = self.contacts(
            hand,
            &hand.posed(cfg),
            (0..n).filter(|&i| !hand.moved_by_thumb[i]),
        );
        let mut best: Option<(f64, HandConfig)> = None;
        for deg in THUMB_TWISTS_DEG {
            let mut c = cfg.clone();
            c.thumb_twist = deg.to_radians();
            if deg != 0.0 && hand.too_deep(&self.field, &hand.posed(&c), thumb, CONTACT_DEPTH) {
                continue;
            }
            self.close_finger(hand, &mut c, 4);
            let moved = self.contacts(
                hand,
                &hand.posed(&c),
                (0..n).filter(|&i| hand.moved_by_thumb[i]),
            );
            let score = balance(merge_by_vertex(&fixed, moved));
            if best.as_ref().is_none_or(|b| score < b.0) {
                best = Some((score, c));
            }
        }
        let (score, closed) = best.expect("the untwisted thumb is always tried");
        *cfg = closed;
        score
    }

    /// Closes one finger base to tip: stage k turns joints k..3 together towards their
    /// limits until a vertex of the moving part is [`CONTACT_DEPTH`] in.
    fn close_finger(&self, hand: &HandFrame, cfg: &mut HandConfig, finger: usize) {
        for k in 0..3 {
            let moving: Vec<usize> = (3 * finger + 1 + k..3 * finger + 4).collect();
            let start = cfg.flex;
            let with = |s: f64| {
                let mut c = cfg.clone();
                for &j in &moving {
                    c.flex[j - 1] = start[j - 1] + s * (hand.max_flex[j - 1] - start[j - 1]);
                }
                c
            };
            let verts = &hand.segments[moving[0] - 1];
            let ok =
                |s: f64| !hand.too_deep(&self.field, &hand.posed(&with(s)), verts, CONTACT_DEPTH);
            let step = 0.125;
            let mut s = 0.0;
            while s < 1.0 && ok(s + step) {
                s += step;
            }
            let s = if s >= 1.0 {
                1.0
            } else {
                bisect_n(s, s + step, 8, ok)
            };
            *cfg = with(s);
        }
    }

    /// G-HOP's refinement objective at a configuration.
    pub fn objective(&self, hand: &HandFrame, cfg: &HandConfig) -> Objective {
        self.evaluate(hand, cfg, false).0
    }

    /// The objective and, if asked, its gradient: translation (3), rotation (3, as a
    /// rotation vector applied on the left about the wrist) and flexion (15).
    fn evaluate(
        &self,
        hand: &HandFrame,
        cfg: &HandConfig,
        gradient: bool,
    ) -> (Objective, [f64; 21]) {
        let posed = hand.posed(cfg);
        let n = hand.hand.rig.v_template.len();
        let mut dist: Vec<Option<(f64, Vec3)>> = vec![None; n];
        let mut verts = vec![[0.0; 3]; n];
        for i in 0..n {
            verts[i] = hand.vertex(&posed, i);
            // Zone vertices attract from ZONE_REACH; the others only count inside, and
            // a deep one (rare) is found by the pruned test first.
            dist[i] = if hand.in_zone[i] {
                self.field.closest_within(verts[i], ZONE_REACH)
            } else {
                self.field.closest_within(verts[i], NEAR).or_else(|| {
                    self.field
                        .is_below(verts[i], -NEAR)
                        .then(|| self.field.closest(verts[i]))
                })
            };
        }
        // dE/dv per vertex (cm^2 per m).
        let mut grads: Vec<(usize, Vec3)> = Vec::new();
        let mut obj = Objective {
            missed_contact: 0.0,
            penetration: 0.0,
            max_depth: 0.0,
        };
        for i in 0..n {
            if let Some((sd, c)) = dist[i] {
                if sd < 0.0 {
                    obj.penetration += (100.0 * sd).powi(2);
                    obj.max_depth = obj.max_depth.max(-sd);
                    let d = -sd;
                    if d > 1e-9 {
                        // Inside: the distance grows towards the surface point c.
                        let dir = scale(sub(c, verts[i]), 1.0 / d);
                        let g = 2.0 * PENETRATION_WEIGHT * (100.0 * sd) * 100.0;
                        grads.push((i, scale(dir, g)));
                    }
                }
            }
        }
        for zone in &hand.zones {
            if zone
                .iter()
                .any(|&i| dist[i].is_some_and(|(sd, _)| sd < 0.0))
            {
                continue;
            }
            let best = zone
                .iter()
                .filter_map(|&i| dist[i].map(|(sd, c)| (i, sd, c)))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((i, d, c)) = best {
                obj.missed_contact += (100.0 * d).powi(2);
                if d > 1e-9 {
                    let dir = scale(sub(verts[i], c), 1.0 / d);
                    grads.push((i, scale(dir, 2.0 * (100.0 * d) * 100.0)));
                }
            }
        }
        let mut g = [0.0; 21];
        if !gradient {
            return (obj, g);
        }
        let wrist = add(posed.global[0].t, cfg.transl);
        let joint_pos: Vec<Vec3> = posed.global.iter().map(|r| add(r.t, cfg.transl)).collect();
        let joint_axis: Vec<Vec3> = (1..N_JOINTS)
            .map(|j| mat3::mul_vec(&posed.global[j].r, hand.axes[j - 1]))
            .collect();
        for (i, gv) in grads {
            let v = verts[i];
            for c in 0..3 {
                g[c] += gv[c];
            }
            let t = cross(sub(v, wrist), gv);
            for c in 0..3 {
                g[3 + c] += t[c];
            }
            let w = &hand.hand.rig.weights[i * N_JOINTS..(i + 1) * N_JOINTS];
            for j in 1..N_JOINTS {
                let wj: f64 = (0..N_JOINTS)
                    .filter(|&k| hand.below[j][k])
                    .map(|k| w[k])
                    .sum();
                if wj > 0.0 {
                    let dv = cross(joint_axis[j - 1], sub(v, joint_pos[j]));
                    g[5 + j] += wj * dot(dv, gv);
                }
            }
        }
        (obj, g)
    }

    /// `steps` Adam steps on the objective from `start`; the best iterate.
    pub fn refine(&self, hand: &HandFrame, start: &HandConfig, steps: usize) -> HandConfig {
        let mut cfg = start.clone();
        let mut best = (self.objective(hand, &cfg).total(), cfg.clone());
        let (mut m, mut v) = ([0.0; 21], [0.0; 21]);
        let (b1, b2, eps) = (0.9, 0.999, 1e-12);
        for step in 1..=steps {
            let (obj, g) = self.evaluate(hand, &cfg, true);
            if obj.total() < best.0 {
                best = (obj.total(), cfg.clone());
            }
            if obj.total() == 0.0 {
                break;
            }
            let decay = 1.0 - 0.5 * (step - 1) as f64 / steps as f64;
            let mut delta = [0.0; 21];
            for k in 0..21 {
                m[k] = b1 * m[k] + (1.0 - b1) * g[k];
                v[k] = b2 * v[k] + (1.0 - b2) * g[k] * g[k];
                let mh = m[k] / (1.0 - b1.powi(step as i32));
                let vh = v[k] / (1.0 - b2.powi(step as i32));
                let lr = LR[match k {
                    0..=2 => 0,
                    3..=5 => 1,
                    _ => 2,
                }] * decay;
                delta[k] = -lr * mh / (vh.sqrt() + eps);
            }
            for (t, d) in cfg.transl.iter_mut().zip(&delta) {
                *t += d;
            }
            let r = Pose::rotation_from_axis_angle([delta[3], delta[4], delta[5]]);
            // Rotating about the wrist keeps `transl`: MANO rotates about the root joint.
            cfg.rotation = mat3::mul(&r, &cfg.rotation);
            for j in 0..N_JOINTS - 1 {
                cfg.flex[j] =
                    (cfg.flex[j] + delta[6 + j]).clamp(hand.min_flex[j], hand.max_flex[j]);
            }
        }
        let last = self.objective(hand, &cfg).total();
        if last < best.0 {
            best = (last, cfg);
        }
        best.1
    }
}

/// Two lists of contacts, each in vertex order, as one in vertex order.
fn merge_by_vertex(a: &[(usize, Contact)], b: Vec<(usize, Contact)>) -> Vec<(usize, Contact)> {
    let mut out = Vec::with_capacity(a.len() + b.len());
    let mut a = a.iter().copied().peekable();
    for c in b {
        while let Some(x) = a.next_if(|x| x.0 < c.0) {
            out.push(x);
        }
        out.push(c);
    }
    out.extend(a);
    out
}

/// [`Planner::imbalance`] of contacts in vertex order: every k-th of them, at most
/// [`IMBALANCE_CONTACTS`], balanced about their centroid; 1 without contacts.
fn balance(contacts: Vec<(usize, Contact)>) -> f64 {
    if contacts.is_empty() {
        return 1.0;
    }
    let every = contacts.len().div_ceil(IMBALANCE_CONTACTS);
    let contacts: Vec<Contact> = contacts.into_iter().step_by(every).map(|c| c.1).collect();
    let centre = mean(&contacts.iter().map(|c| c.point).collect::<Vec<_>>());
    harness::grip::balanced_forces(&contacts, centre, IMBALANCE_LEVER, 0.0).1
}

/// The `heuristic` generator.
pub struct Heuristic;

impl GraspGenerator for Heuristic {
    fn name(&self) -> &'static str {
        "heuristic"
    }

    fn summary(&self) -> &'static str {
        "grasp planner: palm onto a sampled approach, fingers closed to contact, G-HOP's contact/penetration refinement"
    }

    fn needs(&self) -> &'static str {
        "nothing"
    }

    fn prepare(&self, target: &Target) -> Result<Box<dyn Prepared + '_>> {
        Ok(Box::new(Planner::new(target.mesh, &target.spec.id)?))
    }
}

impl Prepared for Planner {
    fn grasp(&self, _index: usize, seed: u64, opts: &GenerateOptions) -> Result<GraspRecord> {
        let hand = frame(opts.side);
        let plan = self.plan(hand, seed);
        record(
            hand,
            &plan.config,
            opts,
            serde_json::json!({
                "approach_point": plan.approach_point,
                "approach_normal": plan.approach_normal,
                "imbalance": plan.imbalance,
                "thumb_twist_deg": plan.config.thumb_twist.to_degrees(),
                "objective_before": plan.objective_before,
                "objective_after": plan.objective_after,
            }),
        )
    }
}

/// Eigenvectors of a symmetric 3x3 matrix, largest eigenvalue first (Jacobi sweeps).
fn principal_axes(mut a: Mat3) -> [Vec3; 3] {
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..50 {
        let (p, q) = [(0, 1), (0, 2), (1, 2)]
            .into_iter()
            .max_by(|x, y| a[x.0][x.1].abs().total_cmp(&a[y.0][y.1].abs()))
            .unwrap();
        if a[p][q].abs() < 1e-18 {
            break;
        }
        let theta = 0.5 * (a[q][q] - a[p][p]) / a[p][q];
        let t = theta.signum().max(0.0) * 2.0 - 1.0;
        let t = t / (theta.abs() + (theta * theta + 1.0).sqrt());
        let c = 1.0 / (t * t + 1.0).sqrt();
        let s = t * c;
        let mut j = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        j[p][p] = c;
        j[q][q] = c;
        j[p][q] = s;
        j[q][p] = -s;
        // a = J^T a J, v = v J
        let jt = mat3::transpose(&j);
        a = mat3::mul(&mat3::mul(&jt, &a), &j);
        v = mat3::mul(&v, &j);
    }
    let mut order = [0, 1, 2];
    order.sort_by(|&x, &y| a[y][y].total_cmp(&a[x][x]));
    order.map(|k| {
        let e = [v[0][k], v[1][k], v[2][k]];
        scale(e, 1.0 / norm(e))
    })
}

fn rotate_about(v: Vec3, axis: Vec3, angle: f64) -> Vec3 {
    mat3::mul_vec(&Pose::rotation_from_axis_angle(scale(axis, angle)), v)
}

fn any_perpendicular(n: Vec3) -> Vec3 {
    let a = if n[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let t = cross(n, a);
    scale(t, 1.0 / norm(t))
}
