//! Tests for `ghop::grid` and `ghop::mcubes` against values derived here by hand
//! (analytic SDFs, hand-composed frame maps, brute-force nearest query points).

use std::f64::consts::PI;

use candle_core::{DType, Device, Tensor, Var};
use ghop::grid::{
    field_query_axis, h_to_n, hand_frame, linspace, n_to_u_from_object_to_hand, object_sdf_grid,
    sdf_to_n, sdf_to_n_composed, sdf_to_n_res, skeletal_field, Normalisation,
};
use ghop::mcubes::marching_cubes;
use harness::primitives::{cuboid, icosphere};

fn idx(res: usize, i: usize, j: usize, k: usize) -> usize {
    (i * res + j) * res + k
}

#[test]
fn sphere_sdf_in_u_frame() {
    let r = 0.05;
    let mesh = icosphere(r, 4);
    let res = 16;
    let (sdf, norm) = object_sdf_grid(&mesh, res).unwrap();
    assert_eq!(sdf.len(), res * res * res);
    // Independently: the largest absolute vertex coordinate goes to 0.9, so the
    // sphere's radius in u is 0.9 r / max|coord| (the icosphere is centred).
    let maxc = mesh
        .vertices
        .iter()
        .flat_map(|v| v.iter().map(|c| c.abs()))
        .fold(0.0, f64::max);
    let r_u = 0.9 * r / maxc;
    assert!((norm.scale - 0.9 / maxc).abs() < 1e-9);
    assert!(norm.centre.iter().all(|c| c.abs() < 1e-12));
    let lin = linspace(-1.0, 1.0, res);
    let mut worst: f64 = 0.0;
    for i in 0..res {
        for j in 0..res {
            for k in 0..res {
                let p = [lin[i], lin[j], lin[k]];
                let want = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() - r_u;
                let got = sdf[idx(res, i, j, k)] as f64;
                worst = worst.max((got - want).abs());
                if want < -0.01 {
                    assert!(got < 0.0, "inside point {p:?} has sdf {got}");
                }
                if want > 0.01 {
                    assert!(got > 0.0, "outside point {p:?} has sdf {got}");
                }
            }
        }
    }
    // Tessellation error of a 5120-face icosphere is ~8e-4 of the radius.
    assert!(worst < 2e-3, "worst error {worst}");
}

#[test]
fn box_sdf_layout_is_x_major() {
    // Full extents (0.2, 0.1, 0.05): largest half extent 0.1 -> scale 9, half
    // extents in u (0.9, 0.45, 0.225). Exact box SDF (the mesh is the box itself).
    let mesh = cuboid([0.2, 0.1, 0.05]);
    let res = 9;
    let (sdf, norm) = object_sdf_grid(&mesh, res).unwrap();
    assert!((norm.scale - 9.0).abs() < 1e-9);
    let h = [0.9, 0.45, 0.225];
    let lin = linspace(-1.0, 1.0, res);
    for i in 0..res {
        for j in 0..res {
            for k in 0..res {
                let p = [lin[i], lin[j], lin[k]];
                let q: Vec<f64> = (0..3).map(|a| p[a].abs() - h[a]).collect();
                let outside = q.iter().map(|x| x.max(0.0).powi(2)).sum::<f64>().sqrt();
                let inside = q.iter().cloned().fold(f64::NEG_INFINITY, f64::max).min(0.0);
                let want = outside + inside;
                let got = sdf[idx(res, i, j, k)] as f64;
                assert!((got - want).abs() < 1e-5, "at {p:?}: {got} vs {want}");
            }
        }
    }
}

/// A linear field on the u grid: trilinear sampling reproduces it exactly.
fn linear_sdf(res: usize, f: impl Fn([f64; 3]) -> f64, dtype: DType) -> Tensor {
    let lin = linspace(-1.0, 1.0, res);
    let mut v = Vec::with_capacity(res * res * res);
    for &x in &lin {
        for &y in &lin {
            for &z in &lin {
                v.push(f([x, y, z]));
            }
        }
    }
    Tensor::from_vec(v, (1, 1, res, res, res), &Device::Cpu)
        .unwrap()
        .to_dtype(dtype)
        .unwrap()
}

fn transform(rot: [[f64; 3]; 3], t: [f64; 3]) -> Tensor {
    let mut m = vec![0.0f64; 16];
    for r in 0..3 {
        for c in 0..3 {
            m[r * 4 + c] = rot[r][c];
        }
        m[r * 4 + 3] = t[r];
    }
    m[15] = 1.0;
    Tensor::from_vec(m, (1, 4, 4), &Device::Cpu).unwrap()
}

const EYE: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

#[test]
fn sdf_to_n_identity_like_map() {
    let f = |u: [f64; 3]| 0.05 * (u[0] + 2.0 * u[1] - 0.5 * u[2]);
    let sdf = linear_sdf(64, f, DType::F32);
    // s_u = 5 and t = c - centre make x_u = 5 (0.2 x_n + c - t - centre) = x_n, and
    // the u -> n scale 1 / (5 * 0.2) = 1.
    let norm = Normalisation {
        centre: [0.01, 0.02, -0.03],
        scale: 5.0,
    };
    let c = [0.1, -0.05, 0.2];
    let t = [
        c[0] - norm.centre[0],
        c[1] - norm.centre[1],
        c[2] - norm.centre[2],
    ];
    let m = n_to_u_from_object_to_hand(&transform(EYE, t).to_dtype(DType::F32).unwrap(), &norm, c)
        .unwrap();
    let out = sdf_to_n(&sdf, &m).unwrap();
    assert_eq!(out.dims(), &[1, 1, 64, 64, 64]);
    let v: Vec<f32> = out.flatten_all().unwrap().to_vec1().unwrap();
    let lin = linspace(-1.5, 1.5, 64);
    // A point just outside the box, unclamped, by hand: x_n = (1.0238, -1.0238,
    // 0.4048) -> border sample at (1, -1, 0.4048): 0.05 (1 - 2 - 0.2024) = -0.06012;
    // box distance 0.0238 sqrt 2 = 0.03367; sum -0.02645 -> / 0.2 = -0.1323.
    let got = v[idx(64, 53, 10, 40)] as f64;
    let p = [lin[53], lin[10], lin[40]];
    assert!((p[0] - 1.0238095).abs() < 1e-6 && (p[2] - 0.4047619).abs() < 1e-6);
    assert!((got - (-0.13226)).abs() < 2e-4, "got {got}");
    // Inside the box: x_n = (-0.5476, 0.4048, -0.0238): f = 0.05 (-0.5476 + 0.8095
    // + 0.0119) = 0.013690 -> 0.06845.
    let got = v[idx(64, 20, 40, 31)] as f64;
    assert!((got - 0.068452).abs() < 1e-4, "got {got}");
    // The corner: box distance 0.5 sqrt 3 -> clamped to +0.2 -> 1.
    assert_eq!(v[idx(64, 63, 63, 63)], 1.0);
    // Every point against the closed form.
    let mut clamped = 0;
    for i in 0..64 {
        for j in 0..64 {
            for k in 0..64 {
                let p = [lin[i], lin[j], lin[k]];
                let pc = p.map(|x| x.clamp(-1.0, 1.0));
                let boxd = p
                    .iter()
                    .map(|x| (x.abs() - 1.0).max(0.0).powi(2))
                    .sum::<f64>()
                    .sqrt();
                let raw = f(pc) + boxd;
                if raw.abs() >= 0.2 {
                    clamped += 1;
                }
                let want = raw.clamp(-0.2, 0.2) / 0.2;
                let got = v[idx(64, i, j, k)] as f64;
                assert!((got - want).abs() < 1e-4, "at {p:?}: {got} vs {want}");
            }
        }
    }
    assert!(clamped > 1000, "the clamp is exercised ({clamped} points)");
}

#[test]
fn sdf_to_n_rotation_and_scale() {
    // f(u) = 0.04 u_x; object -> hand rotation Rz(90 deg) (x_o -> y_h), t = c,
    // centre 0, s_u = 2.5: x_u = 2.5 R^T (0.2 x_n) = 0.5 (x_n.y, -x_n.x, x_n.z), and
    // u -> n scale 1 / (2.5 * 0.2) = 2. So the value is 2 * 0.04 * 0.5 x_n.y / 0.2
    // = 0.2 x_n.y, varying along the grid's second (Y) axis only.
    let sdf = linear_sdf(33, |u| 0.04 * u[0], DType::F32);
    let rz = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
    let c = [0.02, 0.03, -0.01];
    let norm = Normalisation {
        centre: [0.0; 3],
        scale: 2.5,
    };
    let m = n_to_u_from_object_to_hand(&transform(rz, c).to_dtype(DType::F32).unwrap(), &norm, c)
        .unwrap();
    let out = sdf_to_n(&sdf, &m).unwrap();
    let v: Vec<f32> = out.flatten_all().unwrap().to_vec1().unwrap();
    let lin = linspace(-1.5, 1.5, 64);
    for &(i, j, k) in &[
        (0, 0, 0),
        (10, 50, 3),
        (63, 17, 40),
        (31, 63, 63),
        (45, 5, 20),
    ] {
        let want = 0.2 * lin[j];
        let got = v[idx(64, i, j, k)] as f64;
        assert!(
            (got - want).abs() < 1e-5,
            "at ({i},{j},{k}): {got} vs {want}"
        );
    }
}

#[test]
fn sdf_to_n_gradients_reach_the_transform() {
    let f = |u: [f64; 3]| 0.03 * u[0] - 0.02 * u[1] + 0.05 * u[2];
    let sdf = linear_sdf(17, f, DType::F64);
    // (Offsets chosen so that no grid point maps onto the box face, where the
    // function has a kink and central differences disagree with either side.)
    let norm = Normalisation {
        centre: [0.0, 0.0137, 0.0],
        scale: 4.0,
    };
    let c = [0.0, 0.02, 0.05];
    let ang: f64 = 0.3;
    let rot = [
        [ang.cos(), 0.0, ang.sin()],
        [0.0, 1.0, 0.0],
        [-ang.sin(), 0.0, ang.cos()],
    ];
    let t0 = [0.01, 0.0, 0.04];
    let var = Var::from_tensor(&transform(rot, t0)).unwrap();
    let weights = Tensor::arange(0f64, (16 * 16 * 16) as f64, &Device::Cpu)
        .unwrap()
        .affine(1.0 / 4096.0, -0.3)
        .unwrap()
        .reshape((1, 1, 16, 16, 16))
        .unwrap();
    let loss_of = |tr: &Tensor| -> Tensor {
        let m = n_to_u_from_object_to_hand(tr, &norm, c).unwrap();
        let out = sdf_to_n_res(&sdf, &m, 16).unwrap();
        (out * &weights).unwrap().sum_all().unwrap()
    };
    let loss = loss_of(var.as_tensor());
    let grads = loss.backward().unwrap();
    let g: Vec<f64> = grads
        .get(var.as_tensor())
        .unwrap()
        .flatten_all()
        .unwrap()
        .to_vec1()
        .unwrap();
    assert!(g.iter().all(|x| x.is_finite()));
    // Translation entries (0,3), (1,3), (2,3) against central differences.
    let h = 1e-6;
    let mut any = false;
    for r in 0..3 {
        let mut tp = t0;
        tp[r] += h;
        let mut tm = t0;
        tm[r] -= h;
        let lp: f64 = loss_of(&transform(rot, tp)).to_scalar().unwrap();
        let lm: f64 = loss_of(&transform(rot, tm)).to_scalar().unwrap();
        let fd = (lp - lm) / (2.0 * h);
        let an = g[r * 4 + 3];
        assert!(
            (fd - an).abs() <= 1e-4 * (1.0 + fd.abs()),
            "t[{r}]: fd {fd} vs autograd {an}"
        );
        any |= an.abs() > 1e-3;
    }
    assert!(any, "non-zero gradient w.r.t. the translation: {g:?}");
    assert!(
        g[..3].iter().any(|x| x.abs() > 1e-6),
        "rotation gradient {g:?}"
    );
}

#[test]
fn query_axis_is_the_downsampled_grid() {
    let a = field_query_axis();
    assert_eq!(a.len(), 16);
    assert!((a[0] + 1.4285714).abs() < 1e-6 && (a[15] - 1.4285714).abs() < 1e-6);
    let want = linspace(-1.5 + 1.5 / 21.0, 1.5 - 1.5 / 21.0, 16);
    for (x, y) in a.iter().zip(&want) {
        assert!((x - y).abs() < 1e-12);
    }
}

#[test]
fn skeletal_field_values_clamp_and_gradient() {
    // Keypoints in n-units: the wrist far away, joint 5 (index1, channel 4) at a
    // known place, the others spread out.
    let mut kp = [[0.0f64; 3]; 21];
    for (j, p) in kp.iter_mut().enumerate() {
        *p = [
            -1.0 + 0.1 * j as f64,
            0.5 - 0.05 * j as f64,
            0.02 * j as f64,
        ];
    }
    kp[0] = [5.0, 5.0, 5.0];
    kp[5] = [0.1, -0.2, 0.33];
    let flat: Vec<f32> = kp.iter().flatten().map(|&x| x as f32).collect();
    let var = Var::from_tensor(&Tensor::from_vec(flat, (1, 21, 3), &Device::Cpu).unwrap()).unwrap();
    let field = skeletal_field(var.as_tensor()).unwrap();
    assert_eq!(field.dims(), &[1, 20, 16, 16, 16]);
    let v: Vec<f32> = field.flatten_all().unwrap().to_vec1().unwrap();
    let at = |ch: usize, i: usize, j: usize, k: usize| v[(ch * 16 + i) * 256 + j * 16 + k] as f64;
    // Query axis by hand: -1.5 + (4k + 1.5) * 3 / 63.
    let q = |k: usize| -1.5 + (4.0 * k as f64 + 1.5) * 3.0 / 63.0;
    let nearest = |x: f64| {
        (0..16)
            .min_by(|&a, &b| (q(a) - x).abs().total_cmp(&(q(b) - x).abs()))
            .unwrap()
    };
    let (i, j, k) = (nearest(0.1), nearest(-0.2), nearest(0.33));
    let want = (q(i) - 0.1).powi(2) + (q(j) + 0.2).powi(2) + (q(k) - 0.33).powi(2);
    assert!(want < 0.12);
    assert!(
        (at(4, i, j, k) - want).abs() < 1e-6,
        "{} vs {want}",
        at(4, i, j, k)
    );
    // Far from joint 5: clamped.
    assert_eq!(at(4, 15, 15, 0), 0.12f32 as f64);
    // Channel 0 is thumb1 (keypoint 1), not the wrist.
    let (i1, j1, k1) = (nearest(kp[1][0]), nearest(kp[1][1]), nearest(kp[1][2]));
    let want1 =
        (q(i1) - kp[1][0]).powi(2) + (q(j1) - kp[1][1]).powi(2) + (q(k1) - kp[1][2]).powi(2);
    assert!((at(0, i1, j1, k1) - want1).abs() < 1e-6);
    assert!(v.iter().all(|&x| (0.0..=0.12).contains(&x)));
    // Gradient: d field / d joint 5 = 2 (k - q) where unclamped; zero for the wrist.
    let grads = field.sum_all().unwrap().backward().unwrap();
    let g: Vec<f32> = grads
        .get(var.as_tensor())
        .unwrap()
        .flatten_all()
        .unwrap()
        .to_vec1()
        .unwrap();
    assert!(
        g[..3].iter().all(|&x| x == 0.0),
        "wrist gradient {:?}",
        &g[..3]
    );
    assert!(
        g[15..18].iter().any(|&x| x.abs() > 1e-3),
        "joint 5 gradient {:?}",
        &g[15..18]
    );
}

#[test]
fn hand_frame_centre_and_real_hand() {
    let mut kp = [[0.0f64; 3]; 21];
    kp[5] = [0.03, 0.09, -0.01];
    assert_eq!(hand_frame(&kp), [0.03, 0.09 - 0.08, -0.01]);
    let spec = harness::grasp::HandSpec {
        model: "open".into(),
        ..Default::default()
    };
    let hand = harness::hand::open::hand(harness::hand::mano::Side::Right)
        .build(&spec)
        .unwrap();
    let pts = hand.keypoints.expect("keypoints");
    assert_eq!(pts.len(), 21);
    let kp: [[f64; 3]; 21] = std::array::from_fn(|i| pts[i]);
    let c = hand_frame(&kp);
    let t = Tensor::from_vec(
        pts.iter().flatten().map(|&x| x as f32).collect::<Vec<_>>(),
        (1, 21, 3),
        &Device::Cpu,
    )
    .unwrap();
    let n: Vec<f32> = h_to_n(&t, c)
        .unwrap()
        .flatten_all()
        .unwrap()
        .to_vec1()
        .unwrap();
    // J[5] sits 0.08 m = 0.4 n-units above the centre.
    assert!(
        (n[15] as f64).abs() < 1e-5
            && (n[16] as f64 - 0.4).abs() < 1e-5
            && (n[17] as f64).abs() < 1e-5
    );
    // The hand (about 0.2 m long) fits the +-1.5 grid.
    assert!(n.iter().all(|x| x.abs() < 1.5), "{n:?}");
    let field = skeletal_field(&h_to_n(&t, c).unwrap()).unwrap();
    assert_eq!(field.dims(), &[1, 20, 16, 16, 16]);
}

fn sampled(res: usize, f: impl Fn([f64; 3]) -> f64) -> (Vec<f32>, [f64; 3], [f64; 3]) {
    let lin = linspace(-1.0, 1.0, res);
    let mut v = Vec::with_capacity(res * res * res);
    for &x in &lin {
        for &y in &lin {
            for &z in &lin {
                v.push(f([x, y, z]) as f32);
            }
        }
    }
    let s = 2.0 / (res - 1) as f64;
    (v, [-1.0; 3], [s; 3])
}

#[test]
fn marching_sphere_is_watertight_outward_and_accurate() {
    let r = 0.7;
    let res = 40;
    let (v, origin, spacing) = sampled(res, |p| {
        (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() - r
    });
    let mesh = marching_cubes(&v, [res; 3], origin, spacing, 0.0);
    assert!(!mesh.faces.is_empty());
    assert!(mesh.is_watertight(), "not watertight");
    let vol = mesh.signed_volume();
    let want = 4.0 / 3.0 * PI * r * r * r;
    assert!(vol > 0.0, "inward: {vol}");
    assert!((vol - want).abs() < 0.03 * want, "volume {vol} vs {want}");
    for p in &mesh.vertices {
        let d = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        assert!((d - r).abs() < spacing[0], "vertex at radius {d}");
    }
}

#[test]
fn marching_torus_and_offset_iso() {
    // Genus 1, and a non-zero iso level.
    let (rr, rm) = (0.55, 0.25);
    let res = 36;
    let (v, origin, spacing) = sampled(res, |p| {
        let q = (p[0] * p[0] + p[1] * p[1]).sqrt() - rr;
        (q * q + p[2] * p[2]).sqrt() - rm
    });
    let mesh = marching_cubes(&v, [res; 3], origin, spacing, 0.05);
    assert!(mesh.is_watertight());
    let want = 2.0 * PI * PI * rr * (rm + 0.05) * (rm + 0.05);
    let vol = mesh.signed_volume();
    assert!((vol - want).abs() < 0.03 * want, "volume {vol} vs {want}");
    // Euler characteristic 0 (V - E + F with E = 3F / 2).
    let chi =
        mesh.vertices.len() as i64 - (3 * mesh.faces.len() / 2) as i64 + mesh.faces.len() as i64;
    assert_eq!(chi, 0);
}

#[test]
fn marching_the_object_grid_recovers_the_object() {
    // Object SDF grid of an icosphere, then back to a mesh: volume of the u-frame
    // sphere (radius 0.9 / max|coord| of the unit icosphere).
    let mesh = icosphere(0.04, 3);
    let res = 32;
    let (sdf, norm) = object_sdf_grid(&mesh, res).unwrap();
    let s = 2.0 / (res - 1) as f64;
    let out = marching_cubes(&sdf, [res; 3], [-1.0; 3], [s; 3], 0.0);
    assert!(out.is_watertight());
    let want = mesh.signed_volume() * norm.scale.powi(3);
    let vol = out.signed_volume();
    assert!((vol - want).abs() < 0.03 * want, "volume {vol} vs {want}");
}

/// The fused CPU kernel (f32) against the composed candle ops run in f64: values,
/// the transform's gradient and the volume's gradient, on a batch of two maps with
/// points outside the box, clamped distances and border-clamped sampling.
#[test]
fn fused_sdf_to_n_matches_the_composed_ops() {
    let (sdf32, _) = object_sdf_grid(&cuboid([0.05, 0.03, 0.02]), 12).unwrap();
    let base = Tensor::from_vec(sdf32, (1, 1, 12, 12, 12), &Device::Cpu).unwrap();
    let sdf64 = Tensor::cat(&[&base, &base.affine(0.5, 0.01).unwrap()], 0)
        .unwrap()
        .to_dtype(DType::F64)
        .unwrap();
    let norm = Normalisation {
        centre: [0.004, -0.002, 0.001],
        scale: 3.5,
    };
    let (a, b) = (0.4f64, -1.1f64);
    let rot_a = [
        [a.cos(), -a.sin(), 0.0],
        [a.sin(), a.cos(), 0.0],
        [0.0, 0.0, 1.0],
    ];
    let rot_b = [
        [b.cos(), 0.0, b.sin()],
        [0.0, 1.0, 0.0],
        [-b.sin(), 0.0, b.cos()],
    ];
    let tr = Tensor::cat(
        &[
            transform(rot_a, [0.01, -0.02, 0.03]),
            transform(rot_b, [-0.05, 0.0, 0.02]),
        ],
        0,
    )
    .unwrap();
    let weights = Tensor::arange(0f64, 2.0 * 9f64.powi(3), &Device::Cpu)
        .unwrap()
        .affine(1e-3, -0.5)
        .unwrap()
        .cos()
        .unwrap()
        .reshape((2, 1, 9, 9, 9))
        .unwrap();
    let run = |dtype: DType, fused: bool| -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let sdf = Var::from_tensor(&sdf64.to_dtype(dtype).unwrap()).unwrap();
        let trv = Var::from_tensor(&tr.to_dtype(dtype).unwrap()).unwrap();
        let m = n_to_u_from_object_to_hand(trv.as_tensor(), &norm, [0.0, 0.01, 0.02]).unwrap();
        let out = if fused {
            sdf_to_n_res(sdf.as_tensor(), &m, 9).unwrap()
        } else {
            sdf_to_n_composed(sdf.as_tensor(), &m, 9).unwrap()
        };
        let loss = (out.to_dtype(DType::F64).unwrap() * &weights)
            .unwrap()
            .sum_all()
            .unwrap();
        let grads = loss.backward().unwrap();
        let flat = |t: &Tensor| -> Vec<f64> {
            t.to_dtype(DType::F64)
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1()
                .unwrap()
        };
        (
            flat(&out),
            flat(grads.get(trv.as_tensor()).unwrap()),
            flat(grads.get(sdf.as_tensor()).unwrap()),
        )
    };
    let (v_ref, gm_ref, gs_ref) = run(DType::F64, false);
    let (v, gm, gs) = run(DType::F32, true);
    let clamped = v_ref.iter().filter(|x| x.abs() >= 1.0).count();
    let inside = v_ref.iter().filter(|x| x.abs() < 1.0).count();
    assert!(
        clamped > 50 && inside > 50,
        "{clamped} clamped, {inside} not"
    );
    let close = |what: &str, got: &[f64], want: &[f64], tol: f64| {
        assert_eq!(got.len(), want.len());
        let scale = want.iter().fold(0f64, |m, x| m.max(x.abs()));
        for (i, (g, w)) in got.iter().zip(want).enumerate() {
            assert!(
                (g - w).abs() <= tol * (1.0 + scale),
                "{what}[{i}]: {g} vs {w}"
            );
        }
    };
    close("values", &v, &v_ref, 1e-5);
    close("transform gradient", &gm, &gm_ref, 1e-4);
    close("volume gradient", &gs, &gs_ref, 1e-5);
    assert!(gm.iter().any(|g| g.abs() > 1e-3), "{gm:?}");
}
