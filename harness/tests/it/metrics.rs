//! Geometry metrics against independently derived values: analytic caps and volumes,
//! lattice counts, and the two inside tests against each other.

use std::f64::consts::PI;

use crate::common;
use common::{score, score_posed, translated};
use harness::geometry::parity::{Precision, RAY_DIRECTION};
use harness::geometry::{Inside, ParityMesh, WindingMesh};
use harness::mesh::{dot, norm, Mesh};
use harness::pose::Pose;
use harness::primitives::{cuboid, icosphere, mug, tessellated_box, torus};

const R: f64 = 0.05;
const H: f64 = 0.0088;

/// A 2 cm slab whose face cuts `h` deep into a sphere of radius R centred at the origin.
fn slab(h: f64) -> Mesh {
    translated(
        tessellated_box([0.02, 0.12, 0.12], 0.002),
        [R - h + 0.01, 0.0, 0.0],
    )
}

#[test]
fn sphere_cap_depth_matches_geometry() {
    let f = score("grasptta", icosphere(R, 5), slab(H), false);
    // The deepest slab vertex is the face centre, H below the sphere's surface.
    assert!(
        (f.max_depth_cm - H * 100.0).abs() < 0.02,
        "{}",
        f.max_depth_cm
    );
    // Mean over the face-grid vertices inside the sphere of R - |p|, from the formula.
    let face = slab(H);
    let depths: Vec<f64> = face
        .vertices
        .iter()
        .map(|p| R - norm(*p))
        .filter(|d| *d > 0.0)
        .collect();
    let want = depths.iter().sum::<f64>() / depths.len() as f64;
    assert!(
        (f.mean_depth_cm - want * 100.0).abs() < 0.02,
        "{} vs {}",
        f.mean_depth_cm,
        want * 100.0
    );
    assert!(f.contact);
}

/// Voxel centres ((i + 1/2) mm) of the true sphere cap, counted by formula.
fn cap_lattice_count(pitch: f64) -> usize {
    let n = (R / pitch).ceil() as i64 + 1;
    let c = |i: i64| (i as f64 + 0.5) * pitch;
    let mut count = 0;
    for i in -n..n {
        for j in -n..n {
            for k in -n..n {
                let (x, y, z) = (c(i), c(j), c(k));
                if x >= R - H && x * x + y * y + z * z <= R * R {
                    count += 1;
                }
            }
        }
    }
    count
}

#[test]
fn filled_volume_matches_the_sphere_cap() {
    let cap = PI * H * H * (3.0 * R - H) / 3.0 * 1e6; // 11.45 cm^3
    let strict = score("strict", icosphere(R, 5), slab(H), false);
    // Exact per voxel centre: the count the formula gives for the true sphere, up to
    // the few centres within the icosphere's 6 um of the sphere.
    let lattice = cap_lattice_count(0.001) as f64 * 1e-3;
    assert!(
        (strict.volume_cm3 - lattice).abs() < 0.1,
        "filled {} vs lattice {lattice}",
        strict.volume_cm3
    );
    // And within a half-voxel layer of the cap's cross-section (pi a^2 x 0.5 mm = 6%) of the volume.
    assert!(
        (strict.volume_cm3 - cap).abs() < 0.06 * cap,
        "filled {} vs cap {cap}",
        strict.volume_cm3
    );
    // The surface-shell count of grasptta is biased high on the same overlap.
    let shell = score("grasptta", icosphere(R, 5), slab(H), false);
    assert!(
        shell.volume_cm3 > 1.2 * cap,
        "shell {} vs cap {cap}",
        shell.volume_cm3
    );
}

/// A hand box enclosing the whole object: the filled count is the object's volume.
#[test]
fn filled_volume_of_enclosed_objects_is_their_volume() {
    let big = tessellated_box([0.3, 0.3, 0.3], 0.05);
    for (name, obj) in [
        ("sphere", icosphere(0.04, 4)),
        ("torus", torus(0.04, 0.015, 96, 32)),
        ("mug", mug(96)),
    ] {
        let want = obj.signed_volume() * 1e6;
        let f = score("strict", obj, big.clone(), false);
        assert!(
            (f.volume_cm3 - want).abs() < 0.01 * want,
            "{name}: {} vs {want}",
            f.volume_cm3
        );
    }
}

/// Surface voxels of a grid-aligned 6 x 5 x 10 cm box at 5 mm are the lattice points
/// on its surface: 13*11*21 - 11*9*19 = 1122, all inside an enclosing hand.
#[test]
fn shell_volume_counts_the_surface_lattice() {
    let f = score(
        "grasptta",
        cuboid([0.06, 0.05, 0.10]),
        tessellated_box([0.3, 0.3, 0.3], 0.05),
        false,
    );
    assert!(
        (f.volume_cm3 - 1122.0 * 0.125).abs() < 1e-9,
        "{}",
        f.volume_cm3
    );
}

/// Rigid motions of the whole scene do not change depth or the filled volume.
#[test]
fn object_pose_is_applied() {
    let base = score("strict", icosphere(R, 4), slab(H), false);
    let pose = Pose {
        rotation: Pose::rotation_from_axis_angle([0.3, -0.5, 0.2]),
        translation: [0.01, -0.02, 0.03],
    };
    // Put the object where the pose says and the hand likewise: same figures.
    let hand = slab(H).map_vertices(|p| pose.apply(*p));
    let moved = score_posed("strict", icosphere(R, 4), &pose, hand, false);
    assert!((moved.max_depth_cm - base.max_depth_cm).abs() < 1e-6);
    // The voxel grid turns with the hand frame: equal up to voxel rounding.
    assert!((moved.volume_cm3 - base.volume_cm3).abs() < 0.1 * base.volume_cm3);
    assert_eq!(moved.n_contact, base.n_contact);
}

#[test]
fn no_overlap_no_penetration() {
    let f = score("strict", icosphere(R, 4), slab(-0.003), false);
    assert_eq!((f.max_depth_cm, f.volume_cm3, f.n_inside), (0.0, 0.0, 0));
    assert!(f.contact, "3 mm away is contact at 5 mm");
    assert_eq!(f.contact_2mm, Some(false), "but not at 2 mm");
    let far = score("grasptta", icosphere(R, 4), slab(-0.02), false);
    assert!(!far.contact && far.contact_area_frac == 0.0);
}

fn rng(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

/// On closed meshes plain parity is the winding number's answer. GraspTTA's test
/// (f32, determinant offset) is too, except for rays within the offset's reach of an
/// edge, where the offset opens gaps between front-facing triangles and overlaps
/// between back-facing ones: on these fine meshes (|det| ~ 1e-5) a fraction of a
/// percent of random points.
#[test]
fn inside_tests_agree_on_closed_meshes() {
    for m in [torus(0.05, 0.02, 48, 24), mug(64), icosphere(0.05, 3)] {
        let (plain, torch, w) = (
            ParityMesh::new(&m, Precision::Plain64),
            ParityMesh::new(&m, Precision::Torch32),
            WindingMesh::new(&m),
        );
        let mut r = rng(3);
        let mut differ = 0;
        for _ in 0..4000 {
            let q = [r() * 0.2, r() * 0.2, r() * 0.2 + 0.04];
            assert_eq!(plain.contains(q), w.contains(q), "{q:?}");
            differ += usize::from(torch.contains(q) != w.contains(q));
        }
        assert!(
            differ <= 20,
            "GraspTTA's test differs on {differ} of 4000 points"
        );
    }
}

/// A sphere with a hole where the parity ray leaves it: the ray escapes, so parity
/// says outside; the winding number (about 0.95) still says inside.
#[test]
fn inside_tests_differ_on_an_open_mesh() {
    let full = icosphere(0.05, 3);
    let d = RAY_DIRECTION.map(|c| c / norm(RAY_DIRECTION));
    let faces = full
        .faces
        .iter()
        .copied()
        .filter(|f| {
            let c = [0, 1, 2]
                .map(|k| f.iter().map(|&i| full.vertices[i as usize][k]).sum::<f64>() / 3.0);
            dot(c, d) / norm(c) < 0.95
        })
        .collect();
    let open = Mesh::new(full.vertices.clone(), faces);
    assert!(!open.is_watertight());
    let (p, w) = (
        ParityMesh::new(&open, Precision::Torch32),
        WindingMesh::new(&open),
    );
    let centre = [0.001, -0.002, 0.0005];
    assert!(!p.contains(centre));
    assert!(w.contains(centre));
    assert!((w.winding_number_exact(centre) - (1.0 - 0.5 * (1.0 - 0.95))).abs() < 0.02);
}

/// `halo`: the deepest hand vertex's depth, HALO's box grid (1 mm, the boxes' overlap
/// padded by a step) counted against the same points of the true sphere and slab, and
/// no drop test even when one is asked for.
#[test]
fn halo_depth_volume_and_no_drop_test() {
    let sphere = icosphere(R, 5);
    let hand = slab(H);
    let f = score("halo", sphere.clone(), hand.clone(), true);
    assert!(
        (f.max_depth_cm - H * 100.0).abs() < 0.02,
        "{}",
        f.max_depth_cm
    );
    assert!(f.sim.is_none() && f.displacement_cm.is_none());
    let (a, b) = (hand.aabb(), sphere.aabb());
    let p = 0.001;
    let lo: Vec<f64> = (0..3).map(|k| a.min[k].max(b.min[k])).collect();
    let hi: Vec<f64> = (0..3).map(|k| a.max[k].min(b.max[k])).collect();
    let n: Vec<i64> = (0..3)
        .map(|k| ((hi[k] - lo[k] + 2.0 * p) / p) as i64)
        .collect();
    let mut want = 0usize;
    for i in 0..=n[0] {
        for j in 0..=n[1] {
            for k in 0..=n[2] {
                let q = [
                    lo[0] - p + i as f64 * p,
                    lo[1] - p + j as f64 * p,
                    lo[2] - p + k as f64 * p,
                ];
                let in_slab =
                    q[0] > a.min[0] && q[0] < a.max[0] && q[1].abs() < 0.06 && q[2].abs() < 0.06;
                if in_slab && norm(q) < R {
                    want += 1;
                }
            }
        }
    }
    let want = want as f64 * 1e-3; // points x 1 mm^3, in cm^3
    assert!(
        (f.volume_cm3 - want).abs() < 0.03 * want,
        "{} vs {want}",
        f.volume_cm3
    );
    assert!(f.contact);
}

/// `halo`'s contact is penetration only: 1 mm away is no contact (5 mm elsewhere), and
/// no vertex inside means no volume.
#[test]
fn halo_contact_is_penetration() {
    let f = score("halo", icosphere(R, 4), slab(-0.001), false);
    assert!(!f.contact && f.volume_cm3 == 0.0 && f.max_depth_cm == 0.0);
    assert!(score("grasptta", icosphere(R, 4), slab(-0.001), false).contact);
}

/// HALO's seal closes a tube open at one end with a centre vertex and a fan: watertight,
/// outward, and the prism's volume.
#[test]
fn sealed_hand_closes_the_wrist_loop() {
    use harness::hand::HandMesh;
    let (n, r, h) = (16usize, 0.02, 0.05);
    let mut v: Vec<[f64; 3]> = Vec::new();
    for z in [0.0, h] {
        for i in 0..n {
            let t = 2.0 * PI * i as f64 / n as f64;
            v.push([r * t.cos(), r * t.sin(), z]);
        }
    }
    v.push([0.0, 0.0, 0.0]);
    let (bottom, c) = (0u32, 2 * n as u32);
    let mut faces = Vec::new();
    for i in 0..n as u32 {
        let j = (i + 1) % n as u32;
        let (t0, t1) = (i + n as u32, j + n as u32);
        faces.push([bottom + i, bottom + j, t1]);
        faces.push([bottom + i, t1, t0]);
        faces.push([c, bottom + j, bottom + i]);
    }
    let mut hand = HandMesh::from_mesh(Mesh::new(v, faces));
    assert!(!hand.open().is_watertight());
    hand.seal_ring = Some((n as u32..2 * n as u32).collect());
    let sealed = hand.sealed();
    assert!(sealed.is_watertight());
    assert_eq!(sealed.vertices.len(), 2 * n + 2);
    let prism = 0.5 * n as f64 * r * r * (2.0 * PI / n as f64).sin() * h;
    assert!(
        (sealed.signed_volume() - prism).abs() < 1e-12 * prism.max(1.0),
        "{}",
        sealed.signed_volume()
    );
}

/// `oakink`: depth to the nearest object vertex (a box has only its corners), and the
/// box's filled voxels on binvox's 128^3 cube counted by formula.
#[test]
fn oakink_depth_and_voxel_volume() {
    use harness::primitives::cuboid;
    let (a, b, c) = (0.06, 0.05, 0.1);
    let object = cuboid([a, b, c]);
    // A slab whose face is 5 mm into the box's +x face.
    let hand = translated(
        tessellated_box([0.02, 0.04, 0.04], 0.002),
        [a / 2.0 - 0.005 + 0.01, 0.0, 0.0],
    );
    let f = score("oakink", object.clone(), hand.clone(), false);
    let inside =
        |p: &[f64; 3]| p[0].abs() < a / 2.0 && p[1].abs() < b / 2.0 && p[2].abs() < c / 2.0;
    let want = hand
        .vertices
        .iter()
        .filter(|p| inside(p))
        .map(|p| {
            object
                .vertices
                .iter()
                .map(|q| norm([q[0] - p[0], q[1] - p[1], q[2] - p[2]]))
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max);
    assert!(
        (f.max_depth_cm - want * 100.0).abs() < 1e-6,
        "{} vs {}",
        f.max_depth_cm,
        want * 100.0
    );
    assert!(f.max_depth_cm > 2.0, "corners are far: {}", f.max_depth_cm);

    // Enclosed in a big hand: every filled voxel of the box counts.
    let f = score(
        "oakink",
        object,
        tessellated_box([0.3, 0.3, 0.3], 0.05),
        false,
    );
    let p = c / 128.0;
    let count = |e: f64| (e / p - 0.5).ceil().min(128.0);
    let want = count(a) * count(b) * count(c) * p.powi(3) * 1e6;
    assert!(
        (f.volume_cm3 - want).abs() < 1e-9,
        "{} vs {want}",
        f.volume_cm3
    );
}
