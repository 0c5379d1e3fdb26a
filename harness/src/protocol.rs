//! Named protocols: each published evaluation is a fixed set of parameters, and adding
//! one is a new entry in [`PROTOCOLS`], not new plumbing. Definitions:
//! `docs/protocols.md`.

use serde::Serialize;

use crate::error::{Error, Result};

/// How a protocol decides that a point is inside a mesh.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InsideTest {
    /// ObMan/GraspTTA ray parity (wrong on open and self-intersecting meshes), as
    /// their code computes it: float32, with its determinant offset.
    Parity,
    /// The same ray parity in plain float64 with no offset: OakInk's
    /// `check_mesh_contains` (libmesh's ray test) comes closest to this.
    PlainParity,
    /// Generalized winding number >= 0.5.
    WindingNumber,
    /// Sign of the closest feature's pseudo-normal (libigl's `signed_distance`, HALO).
    PseudoNormal,
}

/// Which of the hand's face sets a volume rule or the drop test uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HandFaces {
    /// The faces as published (MANO: open at the wrist).
    Open,
    /// Watertight (MANO: with the wrist cap).
    Closed,
    /// HALO's seal: a vertex at the wrist loop's centre and a fan to it
    /// (`HandMesh::sealed`).
    Sealed,
}

/// How a protocol counts the hand-object intersection volume.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "method", rename_all = "snake_case")]
pub enum VolumeRule {
    /// Object surface voxels (subdivide to pitch/2, round to the grid) inside the hand.
    SurfaceShell {
        /// Voxel side (m): 5 mm in `grasptta` and `obman`.
        pitch_m: f64,
        /// The hand faces that the voxel centres are tested against.
        hand: HandFaces,
    },
    /// Every grid point inside both meshes.
    Filled {
        /// Grid spacing (m): 1 mm in `strict`, centres at (i + 1/2) pitch in the hand frame.
        pitch_m: f64,
        /// The hand faces that bound the hand's solid.
        hand: HandFaces,
    },
    /// HALO's grid over the overlap of the two boxes, padded by one step, only when a
    /// hand vertex is inside the object.
    BoxGrid {
        /// Grid spacing (m): 1 mm in `halo` (HALO's own default is 5 mm).
        pitch_m: f64,
        /// The hand faces that bound the hand's solid.
        hand: HandFaces,
    },
    /// OakInk's: the centres of the object's filled voxels on an `n`^3 cube over its
    /// box (binvox), counted inside the hand.
    ObjectVoxels {
        /// Voxels along the cube's side: 128 in `oakink`.
        n: u32,
        /// The hand faces that the voxel centres are tested against (by ray parity).
        hand: HandFaces,
    },
}

/// What an inside hand vertex's depth is measured to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DepthRule {
    /// The closest point of the object's surface.
    Surface,
    /// The nearest object vertex (OakInk's `cdist`).
    NearestVertex,
}

/// Which simulation a protocol runs to see whether the grasp holds the object.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SimRule {
    /// GraspTTA/ObMan `run_simulation`: 35 steps, 1 kg, one gravity axis.
    Legacy,
    /// `strict`: the articulated hand squeezes, then holds against m g in six directions;
    /// a mesh hand instead has the object dropped for 1 s along each of the six axes.
    Strict,
    /// The published code runs no drop test.
    None,
    /// OakInk's: the legacy drop, displacement = the final centre's distance from the
    /// scene's origin (its `norm(pos_end)`), so the object's initial offset counts.
    LegacyFromOrigin,
}

/// One named evaluation: the fixed parameters that every figure of a run depends on.
#[derive(Clone, Debug, Serialize)]
pub struct Protocol {
    /// What results carry and `--protocol` takes: `strict`, `grasptta`, `obman`, ...
    pub name: &'static str,
    /// Bumped whenever the protocol's numbers change for the same input; results of
    /// different versions are never merged, resumed or compared. History: the
    /// protocols page of the docs.
    pub version: u32,
    /// One line of prose on what the protocol follows; `regress` ignores it when it compares
    /// definitions.
    pub summary: &'static str,
    /// Inside test for hand vertices against the object and for volume points.
    pub inside: InsideTest,
    /// What an inside vertex's depth is measured to.
    pub depth: DepthRule,
    /// How the intersection volume is counted.
    pub volume: VolumeRule,
    /// A hand vertex is in contact when inside the object or this close (m).
    pub contact_m: f64,
    /// A second, tighter contact threshold reported as `contact_2mm` (m).
    pub contact_tight_m: Option<f64>,
    /// Faces of the hand that the drop test collides with.
    pub sim_hand: HandFaces,
    /// The simulation run when `--no-sim` is not given.
    pub sim: SimRule,
    /// Most vertices a convex hull of the object keeps: 64 reproduces the legacy code's
    /// V-HACD (`maxNumVerticesPerCH`); `strict` keeps parry's exact hulls.
    pub max_hull_vertices: u32,
    /// Keep the per-vertex contact map in the JSONL (for plots).
    pub keep_contact_map: bool,
}

/// GraspTTA/ObMan's evaluation code, the base of the legacy protocols.
const GRASPTTA: Protocol = Protocol {
    name: "grasptta",
    // 2: the parity test mirrors the original (determinant offset, f32, the direction
    // as written).
    version: 2,
    summary: "GraspTTA/ObMan code: parity inside test, 5 mm object-surface voxels inside the open hand, 35-step legacy drop",
    inside: InsideTest::Parity,
    depth: DepthRule::Surface,
    volume: VolumeRule::SurfaceShell { pitch_m: 0.005, hand: HandFaces::Open },
    contact_m: 0.005,
    contact_tight_m: None,
    sim_hand: HandFaces::Open,
    sim: SimRule::Legacy,
    max_hull_vertices: 64,
    keep_contact_map: false,
};

/// Every protocol this build knows, in the order the docs list them.
pub const PROTOCOLS: &[Protocol] = &[
    Protocol {
        name: "strict",
        // 2: an articulated hand squeezes and holds against m g in six directions
        // (1: a static hand, the object dropped for 1 s in six directions). 3: mesh
        // hands, which run the static drop, are gated by depth too. 4: the gate also
        // reads how deep the object reaches into the hand (a thin wall through a finger
        // or the palm, which no hand vertex is deep in).
        version: 4,
        summary: "graspbench's corrected protocol: closed hand, winding-number inside test, filled 1 mm voxels, an articulated hand that squeezes and holds the object against its weight in six directions",
        inside: InsideTest::WindingNumber,
        depth: DepthRule::Surface,
        volume: VolumeRule::Filled { pitch_m: 0.001, hand: HandFaces::Closed },
        contact_m: 0.005,
        contact_tight_m: Some(0.002),
        sim_hand: HandFaces::Closed,
        sim: SimRule::Strict,
        max_hull_vertices: u32::MAX,
        keep_contact_map: true,
    },
    GRASPTTA,
    Protocol {
        name: "obman",
        summary: "ObMan code: as grasptta with the closed (wrist-capped) hand for the volume; reported in cm and cm^3",
        volume: VolumeRule::SurfaceShell { pitch_m: 0.005, hand: HandFaces::Closed },
        ..GRASPTTA
    },
    Protocol {
        name: "halo",
        version: 1,
        summary: "HALO / Grasping Field code: pseudo-normal sign, penetration of the deepest hand vertex, 1 mm grid over the boxes' overlap inside both the sealed hand and the object, contact = penetration; no drop test",
        inside: InsideTest::PseudoNormal,
        depth: DepthRule::Surface,
        volume: VolumeRule::BoxGrid { pitch_m: 0.001, hand: HandFaces::Sealed },
        contact_m: 0.0,
        contact_tight_m: None,
        sim_hand: HandFaces::Closed,
        sim: SimRule::None,
        max_hull_vertices: 64,
        keep_contact_map: false,
    },
    Protocol {
        name: "oakink",
        summary: "OakInk grasp-generation code: parity inside test, depth to the nearest object vertex, the object's 128^3 filled voxels inside the closed hand, legacy drop with displacement from the origin",
        inside: InsideTest::PlainParity,
        depth: DepthRule::NearestVertex,
        volume: VolumeRule::ObjectVoxels { n: 128, hand: HandFaces::Closed },
        sim_hand: HandFaces::Closed,
        sim: SimRule::LegacyFromOrigin,
        ..GRASPTTA
    },
    Protocol {
        name: "ghop",
        summary: "our reading of G-HOP Tab. 2: grasptta's maxD, vol, disp, ratio plus avgD and contact area fraction",
        ..GRASPTTA
    },
];

/// The protocol `eval` runs when none is named.
pub const DEFAULT: &str = "strict";

/// The protocols by name for a CLI's help: "strict (default), grasptta, ...".
pub fn names_help() -> String {
    let names: Vec<String> = PROTOCOLS
        .iter()
        .map(|p| match p.name {
            DEFAULT => format!("{DEFAULT} (default)"),
            name => name.to_string(),
        })
        .collect();
    names.join(", ")
}

/// The protocol called `name`; an input error listing the known ones otherwise.
pub fn by_name(name: &str) -> Result<&'static Protocol> {
    if let Some(p) = PROTOCOLS.iter().find(|p| p.name == name) {
        return Ok(p);
    }
    let known: Vec<&str> = PROTOCOLS.iter().map(|p| p.name).collect();
    Err(Error::input(format!(
        "unknown protocol `{name}`; available: {}",
        known.join(", ")
    )))
}
