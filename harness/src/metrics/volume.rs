//! Intersection volume of hand and object, the two ways the protocols count it.

use crate::geometry::voxel::unique_indices;
use crate::geometry::{Inside, SurfaceMesh, WindingMesh};
use crate::mesh::{norm, Aabb, Vec3};

/// `grasptta`/`obman`: the object's surface voxels (grid indices of its subdivided
/// vertices, `points`, in the hand frame) whose centres are inside the hand.
/// Returns (volume m^3, voxels counted).
pub fn shell_volume(
    points: impl Iterator<Item = Vec3>,
    hand_bounds: &Aabb,
    inside_hand: impl Fn(Vec3) -> bool,
    pitch: f64,
) -> (f64, usize) {
    // A point rounds to a centre at most pitch * sqrt(3) / 2 away, so points farther
    // than one pitch from the hand's box cannot give a centre inside the hand.
    let reach = hand_bounds.expanded(pitch);
    let idx = unique_indices(points.filter(|p| reach.contains(p)), pitch);
    let n = idx
        .iter()
        .filter(|i| inside_hand(i.map(|k| k as f64 * pitch)))
        .count();
    (n as f64 * pitch.powi(3), n)
}

/// A closed (or nearly closed) surface for the filled-voxel count.
pub struct Solid<'a> {
    /// Distance queries to the mesh, to skip grid blocks that no surface crosses.
    pub surface: &'a SurfaceMesh,
    /// Winding numbers of the mesh, which classify grid points.
    pub winding: &'a WindingMesh,
    /// Closed and consistently oriented: the winding number is then 0 or 1.
    pub watertight: bool,
    /// Maps a grid (hand-frame) point into the mesh's own coordinates.
    pub to_local: &'a (dyn Fn(Vec3) -> Vec3 + Sync),
}

/// Winding numbers within this of 0.5 are resolved voxel by voxel on open meshes.
const OPEN_MESH_MARGIN: f64 = 0.25;

#[derive(Clone, Copy, PartialEq, Debug)]
enum State {
    Inside,
    Outside,
    Mixed,
}

impl Solid<'_> {
    /// The inside state shared by every grid point within `radius` of `centre`, when
    /// the surface is farther than that: the winding number of a closed mesh cannot
    /// change without crossing it. An open mesh's winding number varies smoothly off
    /// the surface, so it also needs to be clearly away from 0.5.
    fn state(&self, centre: Vec3, radius: f64) -> State {
        let local = (self.to_local)(centre);
        if radius > 0.0
            && self
                .surface
                .distance_within(local, radius * 1.000001 + 1e-9)
                .is_some()
        {
            return State::Mixed;
        }
        if radius == 0.0 {
            return if self.winding.contains(local) {
                State::Inside
            } else {
                State::Outside
            };
        }
        let w = self.winding.winding_number(local);
        if !self.watertight && (w - 0.5).abs() < OPEN_MESH_MARGIN {
            return State::Mixed;
        }
        if w >= 0.5 {
            State::Inside
        } else {
            State::Outside
        }
    }
}

/// `strict`: voxel centres ((i + 1/2) x `pitch` in the hand frame, so that faces on
/// round coordinates never pass through a row of centres) within `region` that are
/// inside both solids, exact per centre. Blocks of the grid that no
/// surface crosses are classified at once and only blocks on a surface are split.
/// Returns (volume m^3, points counted).
pub fn filled_volume(a: &Solid, b: &Solid, region: &Aabb, pitch: f64) -> (f64, usize) {
    let (origin, lo, hi) = centred_lattice(region, pitch);
    lattice_volume(a, b, origin, lo, hi, pitch)
}

/// [`filled_volume`]'s lattice over `region`: its origin and the index range inside.
fn centred_lattice(region: &Aabb, pitch: f64) -> (Vec3, [i64; 3], [i64; 3]) {
    let lo: [i64; 3] = region.min.map(|c| (c / pitch - 0.5).ceil() as i64);
    let hi: [i64; 3] = region.max.map(|c| (c / pitch - 0.5).floor() as i64);
    ([0.5 * pitch; 3], lo, hi)
}

/// `strict`'s depth of the object in the hand: the farthest from `hand`'s surface that a
/// voxel centre of [`filled_volume`]'s lattice inside both solids lies (m; 0 when none
/// is). The hand's vertices inside the object measure only one side of a penetration: a
/// wall thinner than the hand's vertex spacing can pass through a finger or the palm with
/// no hand vertex deep in it, and in the simulation such a hand is locked onto the wall.
/// Blocks that cannot beat the deepest point found so far are skipped.
pub fn deepest_in_hand(hand: &Solid, object: &Solid, region: &Aabb, pitch: f64) -> f64 {
    let (origin, lo, hi) = centred_lattice(region, pitch);
    let mut best = 0.0;
    if (0..3).all(|k| lo[k] <= hi[k]) {
        deepest(
            hand,
            object,
            origin,
            lo,
            hi,
            pitch,
            [State::Mixed; 2],
            &mut best,
        );
    }
    best
}

#[allow(clippy::too_many_arguments)]
fn deepest(
    hand: &Solid,
    object: &Solid,
    origin: Vec3,
    lo: [i64; 3],
    hi: [i64; 3],
    pitch: f64,
    known: [State; 2],
    best: &mut f64,
) {
    let Some((centre, radius, states)) = block(hand, object, origin, lo, hi, pitch, known) else {
        return;
    };
    // No point of the block is farther from the hand's surface than its centre's
    // distance plus the block's radius.
    let d = hand.surface.distance((hand.to_local)(centre));
    if d + radius <= *best {
        return;
    }
    if lo == hi {
        // A single point is never Mixed: it is inside both.
        *best = d;
        return;
    }
    let (hi_left, lo_right) = split(lo, hi);
    deepest(hand, object, origin, lo, hi_left, pitch, states, best);
    deepest(hand, object, origin, lo_right, hi, pitch, states, best);
}

/// `halo`: HALO's `uniform_box_sampling` grid over `region` (the overlap of the two
/// meshes' boxes), padded by one step: per axis the points `min - pitch + i pitch`,
/// `i = 0 ..= floor((max - min + 2 pitch) / pitch)`, inside both solids.
/// Returns (volume m^3, points counted).
pub fn box_grid_volume(a: &Solid, b: &Solid, region: &Aabb, pitch: f64) -> (f64, usize) {
    let origin = region.min.map(|c| c - pitch);
    let hi = [0, 1, 2].map(|k| ((region.max[k] - region.min[k] + 2.0 * pitch) / pitch) as i64);
    lattice_volume(a, b, origin, [0; 3], hi, pitch)
}

/// `oakink`: the centres of a solid's filled voxels on binvox's grid, `n` voxels a side
/// over the cube on its box's minimum corner with the box's longest side. Returns
/// (centres, the volume of one voxel in m^3).
pub fn filled_voxel_centres(solid: &Solid, bounds: &Aabb, n: u32) -> (Vec<Vec3>, f64) {
    let side = (0..3)
        .map(|k| bounds.max[k] - bounds.min[k])
        .fold(0.0, f64::max);
    let pitch = side / n as f64;
    let origin = bounds.min.map(|c| c + 0.5 * pitch);
    let hi = [n as i64 - 1; 3];
    let mut out = Vec::new();
    collect(solid, origin, [0; 3], hi, pitch, State::Mixed, &mut out);
    (out, pitch.powi(3))
}

fn collect(
    s: &Solid,
    origin: Vec3,
    lo: [i64; 3],
    hi: [i64; 3],
    pitch: f64,
    known: State,
    out: &mut Vec<Vec3>,
) {
    let centre: Vec3 = [0, 1, 2].map(|k| origin[k] + (lo[k] + hi[k]) as f64 * 0.5 * pitch);
    let half: Vec3 = [0, 1, 2].map(|k| (hi[k] - lo[k]) as f64 * 0.5 * pitch);
    let state = match known {
        State::Mixed => s.state(centre, norm(half)),
        other => other,
    };
    match state {
        State::Outside => {}
        State::Inside => {
            for i in lo[0]..=hi[0] {
                for j in lo[1]..=hi[1] {
                    for k in lo[2]..=hi[2] {
                        out.push([
                            origin[0] + i as f64 * pitch,
                            origin[1] + j as f64 * pitch,
                            origin[2] + k as f64 * pitch,
                        ]);
                    }
                }
            }
        }
        State::Mixed => {
            let (hi_left, lo_right) = split(lo, hi);
            collect(s, origin, lo, hi_left, pitch, State::Mixed, out);
            collect(s, origin, lo_right, hi, pitch, State::Mixed, out);
        }
    }
}

/// The lattice block `lo..=hi`'s centre and bounding radius, and the two solids' states
/// over it (those in `known` kept); `None` when it is outside either.
fn block(
    a: &Solid,
    b: &Solid,
    origin: Vec3,
    lo: [i64; 3],
    hi: [i64; 3],
    pitch: f64,
    known: [State; 2],
) -> Option<(Vec3, f64, [State; 2])> {
    let centre: Vec3 = [0, 1, 2].map(|k| origin[k] + (lo[k] + hi[k]) as f64 * 0.5 * pitch);
    let half: Vec3 = [0, 1, 2].map(|k| (hi[k] - lo[k]) as f64 * 0.5 * pitch);
    let radius = norm(half);
    let mut states = known;
    for (s, solid) in states.iter_mut().zip([a, b]) {
        if *s == State::Mixed {
            *s = solid.state(centre, radius);
        }
        if *s == State::Outside {
            return None;
        }
    }
    Some((centre, radius, states))
}

/// Halves a block of grid indices across its longest side: the first half's upper
/// corner and the second half's lower corner.
fn split(lo: [i64; 3], hi: [i64; 3]) -> ([i64; 3], [i64; 3]) {
    let axis = (0..3).max_by_key(|&k| hi[k] - lo[k]).unwrap();
    let mid = (lo[axis] + hi[axis]).div_euclid(2);
    let (mut hi_left, mut lo_right) = (hi, lo);
    hi_left[axis] = mid;
    lo_right[axis] = mid + 1;
    (hi_left, lo_right)
}

/// Points `origin + i pitch`, `lo <= i <= hi`, inside both solids.
fn lattice_volume(
    a: &Solid,
    b: &Solid,
    origin: Vec3,
    lo: [i64; 3],
    hi: [i64; 3],
    pitch: f64,
) -> (f64, usize) {
    if (0..3).any(|k| lo[k] > hi[k]) {
        return (0.0, 0);
    }
    let n = count(a, b, origin, lo, hi, pitch, [State::Mixed; 2]);
    (n as f64 * pitch.powi(3), n as usize)
}

fn count(
    a: &Solid,
    b: &Solid,
    origin: Vec3,
    lo: [i64; 3],
    hi: [i64; 3],
    pitch: f64,
    known: [State; 2],
) -> u64 {
    let Some((_, _, states)) = block(a, b, origin, lo, hi, pitch, known) else {
        return 0;
    };
    if states == [State::Inside; 2] {
        return (0..3).map(|k| (hi[k] - lo[k] + 1) as u64).product();
    }
    // Mixed: split the longest side (a single point is never Mixed).
    let (hi_left, lo_right) = split(lo, hi);
    count(a, b, origin, lo, hi_left, pitch, states)
        + count(a, b, origin, lo_right, hi, pitch, states)
}
