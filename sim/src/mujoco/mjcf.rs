//! A scene as MJCF, MuJoCo's XML, written from the engine-neutral description. Every
//! value is checked here, before MuJoCo sees it: MuJoCo ends the process on some bad
//! models, and one bad grasp must fail alone, with a message.

use std::fmt::Write;

use parry3d::query::{Ray, RayCast};
use parry3d::shape::TriMesh;
use rapier3d::math::{Pose, Vector};
use rapier3d::prelude::{MassProperties, SharedShape};

use crate::articulated::ArticulatedHand;
use crate::mesh::to_f64;
use crate::SimError;

/// A two-sided triangle becomes a prism this thick (m), half on each side: MuJoCo
/// collides convex shapes only, so a triangle mesh (the static hand, the palm) is one
/// prism per triangle. An object deeper than half of it is pushed out the far side, as
/// bullet's two-sided triangles push it.
pub(crate) const PRISM_M: f64 = 2e-3;

/// An outward triangle's prism reaches this far (m) inward: as deep as `strict`'s
/// penetration gate, so that no grasp it simulates pokes through a prism and is pushed
/// out the wrong side (rapier's oriented triangles always push outward); but never
/// past half the mesh's thickness behind the triangle (a ray cast inward), or a thin
/// part's far side would poke out of its near side.
pub(crate) const OUTWARD_PRISM_M: f64 = 1e-2;

/// Each prism's triangle is grown in its plane until its edges stand this far (m) past
/// the mesh's: neighbouring prisms overlap, so that an object pressed a fraction of a
/// millimetre into the surface at a shared edge is pushed out along the surface normal
/// and not sideways out of one prism into the next (MuJoCo has no concave meshes, hence
/// no fix for internal edges). Growth is capped at half the triangle's size.
pub(crate) const PRISM_OVERLAP_M: f64 = 5e-4;

/// Triangles with a smaller area (m^2) are left out: they span no prism qhull can hull.
const MIN_TRIANGLE_M2: f64 = 1e-10;

/// A mesh must enclose at least this volume (m^3) to be handed to MuJoCo.
const MIN_VOLUME_M3: f64 = 1e-13;

/// What every contact of the scene shares.
pub(crate) struct Contact {
    /// Sliding friction (MuJoCo takes the larger of two geoms'; both get this).
    pub friction: f64,
    /// `solref`: the contact spring's time constant (s) and damping ratio.
    pub solref: [f64; 2],
}

/// The global options.
pub(crate) struct Options {
    pub timestep: f64,
    pub gravity: [f64; 3],
    /// `Euler` (semi-implicit: the legacy drop's free fall) or `implicitfast` (joint
    /// damping and actuator gains implicit: the squeeze's stiff finger motors).
    pub integrator: &'static str,
    pub iterations: u32,
}

/// MuJoCo's `solref` for a contact spring of natural frequency `hz`: time constant
/// 1 / (2 pi hz), damping ratio 1. MuJoCo's spring stiffness is 1 / (timeconst
/// dampratio)^2, so rapier's overdamped ratios (strict's 10) would soften it a
/// hundredfold and let objects sink through the hand's thin prisms; and MuJoCo raises
/// a time constant under two time steps to two time steps (strict's 60 Hz becomes
/// 19 Hz at 1/240 s, 38 Hz at 1/480 s).
pub(crate) fn solref(hz: f64) -> [f64; 2] {
    [1.0 / (2.0 * std::f64::consts::PI * hz), 1.0]
}

/// The model being written: assets, bodies and actuators.
#[derive(Default)]
pub(crate) struct Mjcf {
    assets: String,
    world: String,
    actuators: String,
    meshes: usize,
    /// Per actuator: the link and axis it drives.
    pub(crate) actuated: Vec<(usize, usize)>,
    /// Triangles left out as degenerate.
    pub(crate) skipped_triangles: usize,
}

fn finite(values: &[f64], what: &str) -> Result<(), SimError> {
    if values.iter().all(|v| v.is_finite() && v.abs() < 1e6) {
        Ok(())
    } else {
        Err(SimError::InvalidInput(format!(
            "{what} has a non-finite or absurd value: {values:?}"
        )))
    }
}

fn xyz(p: [f64; 3]) -> String {
    format!("{} {} {}", p[0], p[1], p[2])
}

fn pose_attrs(p: Pose) -> String {
    let (t, q) = (p.translation, p.rotation);
    format!(
        "pos=\"{} {} {}\" quat=\"{} {} {} {}\"",
        t.x, t.y, t.z, q.w, q.x, q.y, q.z
    )
}

impl Mjcf {
    /// A mesh asset over `points`, which must span a volume; returns its name.
    fn mesh(&mut self, points: &[[f64; 3]], what: &str) -> Result<String, SimError> {
        finite(&points.concat(), what)?;
        let hull: Vec<Vector> = points
            .iter()
            .map(|p| Vector::new(p[0] as f32, p[1] as f32, p[2] as f32))
            .collect();
        let volume = SharedShape::convex_hull(&hull)
            .map(|s| f64::from(s.mass_properties(1.0).mass()))
            .unwrap_or(0.0);
        if points.len() < 4 || volume < MIN_VOLUME_M3 {
            return Err(SimError::InvalidInput(format!(
                "{what}: {} points spanning {volume:e} m^3 are no convex body",
                points.len()
            )));
        }
        let name = format!("m{}", self.meshes);
        self.meshes += 1;
        let vertex: Vec<String> = points.iter().map(|p| xyz(*p)).collect();
        let _ = writeln!(
            self.assets,
            "<mesh name=\"{name}\" vertex=\"{}\"/>",
            vertex.join(" ")
        );
        Ok(name)
    }

    /// Appends a mesh geom of class `class` to `out`.
    fn mesh_geom(
        &mut self,
        out: &mut String,
        points: &[[f64; 3]],
        class: &str,
        what: &str,
    ) -> Result<(), SimError> {
        let mesh = self.mesh(points, what)?;
        let _ = writeln!(
            out,
            "<geom type=\"mesh\" mesh=\"{mesh}\" class=\"{class}\"/>"
        );
        Ok(())
    }

    /// One prism per triangle (see [`PRISM_M`], [`OUTWARD_PRISM_M`]: outward ones are
    /// limited by `mesh`'s thickness, in the frame of `vertices`), as geoms of class
    /// `hand`.
    fn prisms(
        &mut self,
        out: &mut String,
        vertices: &[[f64; 3]],
        faces: &[[u32; 3]],
        two_sided: bool,
        mesh: &TriMesh,
    ) -> Result<(), SimError> {
        for f in faces {
            let [a, b, c] = f.map(|i| vertices[i as usize]);
            let sub = |p: [f64; 3], q: [f64; 3]| [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
            let (u, v) = (sub(b, a), sub(c, a));
            let n = [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ];
            let twice_area = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            // (NaN areas too.)
            if twice_area.is_nan() || twice_area / 2.0 < MIN_TRIANGLE_M2 {
                self.skipped_triangles += 1;
                continue;
            }
            let n = n.map(|c| c / twice_area);
            let edge = |p: [f64; 3], q: [f64; 3]| {
                let d = sub(p, q);
                (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
            };
            // The inradius r = 2 area / perimeter: scaling about the incentre by
            // 1 + e / r moves every edge out by e.
            let perimeter = edge(a, b) + edge(b, c) + edge(c, a);
            let inradius = twice_area / perimeter;
            let w = [edge(b, c), edge(c, a), edge(a, b)].map(|l| l / perimeter);
            let centre: [f64; 3] = std::array::from_fn(|k| w[0] * a[k] + w[1] * b[k] + w[2] * c[k]);
            let grow = 1.0 + (PRISM_OVERLAP_M / inradius).min(0.5);
            let [a, b, c] = [a, b, c].map(|p| {
                let d = sub(p, centre);
                [0, 1, 2].map(|k| centre[k] + d[k] * grow)
            });
            let (front, back) = if two_sided {
                (PRISM_M / 2.0, -PRISM_M / 2.0)
            } else {
                let centre = [0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0);
                let v = |p: [f64; 3]| Vector::new(p[0] as f32, p[1] as f32, p[2] as f32);
                let inward = -v(n);
                let ray = Ray::new(v(centre) + inward * 1e-6, inward);
                let reach = 2.0 * OUTWARD_PRISM_M as f32;
                let thickness = mesh.cast_local_ray(&ray, reach, false).unwrap_or(reach);
                (
                    0.0,
                    -(0.5 * f64::from(thickness)).clamp(PRISM_M / 2.0, OUTWARD_PRISM_M),
                )
            };
            let at = |p: [f64; 3], d: f64| [p[0] + n[0] * d, p[1] + n[1] * d, p[2] + n[2] * d];
            let points = [a, b, c].map(|p| at(p, front));
            let backs = [a, b, c].map(|p| at(p, back));
            let prism = [points, backs].concat();
            self.mesh_geom(out, &prism, "hand", "a hand triangle")?;
        }
        Ok(())
    }

    /// The static hand: its triangles in the world body.
    pub(crate) fn static_hand(
        &mut self,
        vertices: &[[f64; 3]],
        faces: &[[u32; 3]],
        two_sided: bool,
        mesh: &TriMesh,
    ) -> Result<(), SimError> {
        let mut out = String::new();
        self.prisms(&mut out, vertices, faces, two_sided, mesh)?;
        self.world.push_str(&out);
        Ok(())
    }

    /// The free object at `pose` (its body frame), its hulls (body frame) and the
    /// mass model's mass, centre of mass and inertia. Written first, so that it is body
    /// 1 and its free joint's position and velocity come first.
    pub(crate) fn object(
        &mut self,
        pose: Pose,
        hulls: &[Vec<[f64; 3]>],
        props: &MassProperties,
    ) -> Result<(), SimError> {
        let com = to_f64(props.local_com);
        let i = props.reconstruct_inertia_matrix();
        let full = [
            i.x_axis.x, i.y_axis.y, i.z_axis.z, i.y_axis.x, i.z_axis.x, i.z_axis.y,
        ]
        .map(f64::from);
        let mass = f64::from(props.mass());
        finite(
            &[&com[..], &full[..], &[mass]].concat(),
            "the object's mass model",
        )?;
        if !(mass > 0.0 && full[..3].iter().all(|d| *d > 0.0)) {
            return Err(SimError::InvalidInput(format!(
                "the object's mass {mass} kg and inertia {full:?} must be positive"
            )));
        }
        let mut out = format!(
            "<body name=\"object\" {}>\n<freejoint/>\n",
            pose_attrs(pose)
        );
        let _ = writeln!(
            out,
            "<inertial pos=\"{}\" mass=\"{mass}\" fullinertia=\"{} {} {} {} {} {}\"/>",
            xyz(com),
            full[0],
            full[1],
            full[2],
            full[3],
            full[4],
            full[5]
        );
        for hull in hulls {
            self.mesh_geom(&mut out, hull, "object", "an object hull")?;
        }
        out.push_str("</body>\n");
        self.world.insert_str(0, &out);
        Ok(())
    }

    /// The articulated hand: nested bodies, a hinge per turning axis (three for a ball
    /// joint), a position actuator per axis whose torque cap is not zero (a zero cap is a
    /// limp joint: no actuator at all).
    pub(crate) fn articulated(
        &mut self,
        hand: &ArticulatedHand,
        gains: [f64; 2],
        armature: f64,
    ) -> Result<(), SimError> {
        let mut out = String::new();
        self.link(&mut out, hand, 0, gains, armature)?;
        self.world.push_str(&out);
        Ok(())
    }

    fn link(
        &mut self,
        out: &mut String,
        hand: &ArticulatedHand,
        i: usize,
        gains: [f64; 2],
        armature: f64,
    ) -> Result<(), SimError> {
        let link = &hand.links[i];
        let relative = match link.parent {
            Some(p) => hand.links[p].frame.inverse() * link.frame,
            None => link.frame,
        };
        let _ = writeln!(out, "<body name=\"l{i}\" {}>", pose_attrs(relative));
        if let Some(j) = &link.joint {
            let turning = if j.hinge { 1 } else { 3 };
            // An axis with no range is locked: no joint at all (MuJoCo refuses it).
            for k in (0..turning).filter(|&k| j.limits[k][1] - j.limits[k][0] > 1e-9) {
                let mut axis = [0.0; 3];
                axis[k] = 1.0;
                let _ = writeln!(
                    out,
                    "<joint name=\"j{i}_{k}\" type=\"hinge\" axis=\"{}\" range=\"{} {}\" armature=\"{armature}\"/>",
                    xyz(axis),
                    j.limits[k][0],
                    j.limits[k][1]
                );
                let cap = j.max_torque[k];
                if cap > 0.0 {
                    let _ = writeln!(
                        self.actuators,
                        "<position joint=\"j{i}_{k}\" kp=\"{}\" kv=\"{}\" forcerange=\"{} {cap}\"/>",
                        gains[0], gains[1], -cap
                    );
                    self.actuated.push((i, k));
                }
            }
        }
        let what = format!("link {i}");
        let shape = &link.shape;
        if let Some(mesh) = shape.as_trimesh() {
            let vertices: Vec<[f64; 3]> = mesh.vertices().iter().map(|p| to_f64(*p)).collect();
            self.prisms(out, &vertices, mesh.indices(), false, mesh)?;
        } else if let Some(hull) = shape.as_convex_polyhedron() {
            let points: Vec<[f64; 3]> = hull.points().iter().map(|p| to_f64(*p)).collect();
            self.mesh_geom(out, &points, "hand", &what)?;
        } else if let Some(c) = shape.as_capsule() {
            let (a, b) = (to_f64(c.segment.a), to_f64(c.segment.b));
            let _ = writeln!(
                out,
                "<geom type=\"capsule\" fromto=\"{} {}\" size=\"{}\" class=\"hand\"/>",
                xyz(a),
                xyz(b),
                c.radius
            );
        } else {
            return Err(SimError::InvalidInput(format!(
                "{what}: a shape MuJoCo is not given"
            )));
        }
        for child in (0..hand.links.len()).filter(|&c| hand.links[c].parent == Some(i)) {
            self.link(out, hand, child, gains, armature)?;
        }
        out.push_str("</body>\n");
        Ok(())
    }

    /// The whole document.
    pub(crate) fn finish(
        &self,
        options: &Options,
        contact: &Contact,
        link_density: f64,
    ) -> Result<String, SimError> {
        finite(
            &[
                &[options.timestep, contact.friction, link_density][..],
                &options.gravity,
                &contact.solref,
            ]
            .concat(),
            "the scene's options",
        )?;
        let mut x = String::with_capacity(
            self.assets.len() + self.world.len() + self.actuators.len() + 1024,
        );
        let _ = write!(
            x,
            "<mujoco model=\"graspbench\">\n\
             <compiler angle=\"radian\" autolimits=\"true\" balanceinertia=\"true\"/>\n\
             <option timestep=\"{}\" gravity=\"{}\" integrator=\"{}\" solver=\"Newton\" iterations=\"{}\" cone=\"elliptic\"><flag multiccd=\"enable\"/></option>\n\
             <default>\n\
             <geom contype=\"0\" conaffinity=\"0\" condim=\"3\" friction=\"{} 0 0\" solref=\"{} {}\"/>\n\
             <default class=\"object\"><geom conaffinity=\"1\"/></default>\n\
             <default class=\"hand\"><geom contype=\"1\" density=\"{link_density}\"/></default>\n\
             </default>\n",
            options.timestep,
            xyz(options.gravity),
            options.integrator,
            options.iterations,
            contact.friction,
            contact.solref[0],
            contact.solref[1],
        );
        let _ = write!(
            x,
            "<asset>\n{}</asset>\n<worldbody>\n{}</worldbody>\n<actuator>\n{}</actuator>\n</mujoco>\n",
            self.assets, self.world, self.actuators
        );
        Ok(x)
    }
}
