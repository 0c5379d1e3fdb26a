//! Tests for `ghop::ops`: conv3d and grid_sample_3d against naive references written
//! here, and their autograd gradients against central finite differences.

use candle_core::{DType, Device, Module, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use ghop::ops::conv3d::{conv3d_direct, conv3d_im2col, conv3d_slices};
use ghop::ops::{conv3d, conv3d_layer, grid_sample_3d, Conv3dConfig};

/// Small deterministic generator (splitmix64) so the tests need no extra crates.
struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
    fn vec(&mut self, n: usize, lo: f64, hi: f64) -> Vec<f64> {
        (0..n).map(|_| self.uniform(lo, hi)).collect()
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn to_vec(t: &Tensor) -> Vec<f64> {
    t.to_dtype(DType::F64)
        .unwrap()
        .flatten_all()
        .unwrap()
        .to_vec1::<f64>()
        .unwrap()
}

// ---------------------------------------------------------------------------------
// conv3d

struct ConvCase {
    b: usize,
    c: usize,
    o: usize,
    i: [usize; 3],
    k: [usize; 3],
    cfg: Conv3dConfig,
}

/// Naive conv3d, PyTorch semantics, on flat row-major buffers. Returns (out, out dims).
fn conv3d_ref(x: &[f64], w: &[f64], bias: Option<&[f64]>, cs: &ConvCase) -> (Vec<f64>, [usize; 3]) {
    let [d, h, wd] = cs.i;
    let [kd, kh, kw] = cs.k;
    let [sd, sh, sw] = cs.cfg.stride;
    let [pd, ph, pw] = cs.cfg.padding;
    let od = (d + 2 * pd - kd) / sd + 1;
    let oh = (h + 2 * ph - kh) / sh + 1;
    let ow = (wd + 2 * pw - kw) / sw + 1;
    let mut out = vec![0.0; cs.b * cs.o * od * oh * ow];
    for bi in 0..cs.b {
        for oc in 0..cs.o {
            for z in 0..od {
                for y in 0..oh {
                    for xx in 0..ow {
                        let mut s = bias.map_or(0.0, |b| b[oc]);
                        for ic in 0..cs.c {
                            for a in 0..kd {
                                for bb in 0..kh {
                                    for e in 0..kw {
                                        let iz = (z * sd + a) as isize - pd as isize;
                                        let iy = (y * sh + bb) as isize - ph as isize;
                                        let ix = (xx * sw + e) as isize - pw as isize;
                                        if iz < 0
                                            || iy < 0
                                            || ix < 0
                                            || iz >= d as isize
                                            || iy >= h as isize
                                            || ix >= wd as isize
                                        {
                                            continue;
                                        }
                                        let (iz, iy, ix) = (iz as usize, iy as usize, ix as usize);
                                        let xv =
                                            x[(((bi * cs.c + ic) * d + iz) * h + iy) * wd + ix];
                                        let wv =
                                            w[(((oc * cs.c + ic) * kd + a) * kh + bb) * kw + e];
                                        s += xv * wv;
                                    }
                                }
                            }
                        }
                        out[(((bi * cs.o + oc) * od + z) * oh + y) * ow + xx] = s;
                    }
                }
            }
        }
    }
    (out, [od, oh, ow])
}

type ConvFn = fn(&Tensor, &Tensor, Option<&Tensor>, Conv3dConfig) -> candle_core::Result<Tensor>;

fn check_conv_case(rng: &mut Rng, cs: &ConvCase, with_bias: bool, dtype: DType, tol: f64) {
    let dev = Device::Cpu;
    let [d, h, wd] = cs.i;
    let [kd, kh, kw] = cs.k;
    let xv = rng.vec(cs.b * cs.c * d * h * wd, -1.0, 1.0);
    let wv = rng.vec(cs.o * cs.c * kd * kh * kw, -1.0, 1.0);
    let bv = rng.vec(cs.o, -1.0, 1.0);
    let (want, [od, oh, ow]) = conv3d_ref(&xv, &wv, with_bias.then_some(&bv[..]), cs);
    let x = Tensor::from_vec(xv, (cs.b, cs.c, d, h, wd), &dev)
        .unwrap()
        .to_dtype(dtype)
        .unwrap();
    let w = Tensor::from_vec(wv, (cs.o, cs.c, kd, kh, kw), &dev)
        .unwrap()
        .to_dtype(dtype)
        .unwrap();
    let b = Tensor::from_vec(bv, cs.o, &dev)
        .unwrap()
        .to_dtype(dtype)
        .unwrap();
    let b = with_bias.then_some(&b);
    let mut fns: Vec<(&str, ConvFn)> = vec![("conv3d", conv3d), ("im2col", conv3d_im2col)];
    if cs.cfg.stride[1] == cs.cfg.stride[2] {
        fns.push(("slices", conv3d_slices));
    }
    if dtype == DType::F32 {
        fns.push(("direct", conv3d_direct));
    }
    for (name, f) in fns {
        let y = f(&x, &w, b, cs.cfg).unwrap();
        assert_eq!(y.dims(), &[cs.b, cs.o, od, oh, ow], "{name} shape");
        assert_eq!(y.dtype(), dtype);
        let err = max_abs_diff(&to_vec(&y), &want);
        assert!(
            err <= tol,
            "{name} {dtype:?} b{} c{} o{} i{:?} k{:?} {:?} bias {with_bias}: max err {err}",
            cs.b,
            cs.c,
            cs.o,
            cs.i,
            cs.k,
            cs.cfg
        );
    }
}

#[test]
fn conv3d_matches_naive_reference() {
    let mut rng = Rng(1);
    let mut n = 0;
    for &k in &[1usize, 3] {
        for &s in &[1usize, 2] {
            for &p in &[0usize, 1] {
                for &with_bias in &[false, true] {
                    for _ in 0..2 {
                        let i = [k + rng.below(4), k + rng.below(4), k + rng.below(4)];
                        let cs = ConvCase {
                            b: 1 + rng.below(2),
                            c: 1 + rng.below(3),
                            o: 1 + rng.below(3),
                            i,
                            k: [k; 3],
                            cfg: Conv3dConfig {
                                stride: [s; 3],
                                padding: [p; 3],
                            },
                        };
                        check_conv_case(&mut rng, &cs, with_bias, DType::F32, 1e-5);
                        check_conv_case(&mut rng, &cs, with_bias, DType::F64, 1e-10);
                        n += 1;
                    }
                }
            }
        }
    }
    assert_eq!(n, 32);
}

/// Stride 1 with output lines of whole 8-vectors: `conv3d_direct`'s register-tiled
/// kernel. Output channel counts cover full 6-channel blocks and every remainder, and an
/// odd number of vectors (the last one paired with itself).
#[test]
fn conv3d_tiled_path_matches_naive_reference() {
    let mut rng = Rng(3);
    let cases = [
        // (batch, in, out, input, kernel, padding)
        (2, 3, 6, [4, 4, 8], [3, 3, 3], [1, 1, 1]),
        (1, 2, 13, [3, 3, 16], [3, 3, 3], [1, 1, 1]),
        (2, 4, 5, [2, 2, 10], [1, 3, 3], [0, 1, 0]),
        (1, 5, 4, [3, 1, 8], [3, 1, 1], [1, 0, 0]),
        (1, 1, 3, [1, 3, 7], [1, 1, 2], [0, 0, 1]),
        (2, 3, 2, [5, 2, 24], [3, 2, 1], [1, 0, 0]),
        (1, 2, 1, [3, 3, 8], [1, 1, 1], [1, 1, 0]),
    ];
    for (b, c, o, i, k, padding) in cases {
        let cs = ConvCase {
            b,
            c,
            o,
            i,
            k,
            cfg: Conv3dConfig {
                stride: [1, 1, 1],
                padding,
            },
        };
        let ow = i[2] + 2 * padding[2] - k[2] + 1;
        assert_eq!(
            ow % 8,
            0,
            "case {i:?} {k:?} {padding:?} must reach the tiled kernel"
        );
        check_conv_case(&mut rng, &cs, true, DType::F32, 1e-5);
        check_conv_case(&mut rng, &cs, false, DType::F32, 1e-5);
    }
}

#[test]
fn conv3d_mixed_per_axis_stride_padding_kernel() {
    let mut rng = Rng(2);
    let cases = [
        ([3, 1, 2], [1, 2, 1], [1, 0, 1]),
        ([1, 3, 3], [2, 1, 1], [0, 1, 0]),
        ([2, 3, 1], [1, 2, 2], [1, 1, 0]),
        ([3, 3, 3], [2, 1, 2], [1, 0, 1]),
    ];
    for (k, stride, padding) in cases {
        let cs = ConvCase {
            b: 2,
            c: 3,
            o: 2,
            i: [5, 4, 6],
            k,
            cfg: Conv3dConfig { stride, padding },
        };
        check_conv_case(&mut rng, &cs, true, DType::F32, 1e-5);
        check_conv_case(&mut rng, &cs, true, DType::F64, 1e-10);
    }
}

#[test]
fn conv3d_channels_equal_height_equal_width() {
    // candle 0.9.2's CPU conv2d is wrong when C == H == W (huggingface/candle#3404);
    // conv3d must not inherit that. Both kd*C == H == W with and without conv padding.
    let mut rng = Rng(9);
    let cases = [
        (4, [3, 4, 4], [1, 3, 3], [0, 0, 0]),
        (4, [3, 4, 4], [1, 3, 3], [0, 1, 1]),
        (2, [4, 6, 6], [3, 3, 3], [0, 0, 0]),
        (2, [4, 4, 4], [2, 1, 1], [1, 0, 0]),
    ];
    for (c, i, k, padding) in cases {
        let cs = ConvCase {
            b: 2,
            c,
            o: 3,
            i,
            k,
            cfg: Conv3dConfig {
                stride: [1, 1, 1],
                padding,
            },
        };
        check_conv_case(&mut rng, &cs, true, DType::F32, 1e-5);
    }
}

#[test]
fn conv3d_chunked_over_depth_matches_unchunked() {
    // Large enough that both implementations split the output depth into chunks.
    let dev = Device::Cpu;
    let mut rng = Rng(3);
    let (c, o, s) = (64, 8, 40);
    let x = Tensor::from_vec(rng.vec(c * s * s * s, -1.0, 1.0), (1, c, s, s, s), &dev)
        .unwrap()
        .to_dtype(DType::F32)
        .unwrap();
    let w = Tensor::from_vec(rng.vec(o * c * 27, -0.1, 0.1), (o, c, 3, 3, 3), &dev)
        .unwrap()
        .to_dtype(DType::F32)
        .unwrap();
    let cfg = Conv3dConfig::uniform(1, 1);
    let a = conv3d_slices(&x, &w, None, cfg).unwrap();
    let b = conv3d_im2col(&x, &w, None, cfg).unwrap();
    // Spot check one output voxel against a direct sum.
    let xv = to_vec(&x);
    let wv = to_vec(&w);
    let (oc, z, y, xx) = (5, 0, 17, 39);
    let mut want = 0.0;
    for ic in 0..c {
        for a in 0..3 {
            for bb in 0..3 {
                for e in 0..3 {
                    let (iz, iy, ix) = (z + a, y + bb, xx + e);
                    if iz < 1 || iy < 1 || ix < 1 || iz > s || iy > s || ix > s {
                        continue;
                    }
                    want += xv[((ic * s + iz - 1) * s + iy - 1) * s + ix - 1]
                        * wv[((oc * c + ic) * 3 + a) * 9 + bb * 3 + e];
                }
            }
        }
    }
    let av = to_vec(&a);
    let got = av[((oc * s + z) * s + y) * s + xx];
    assert!((got - want).abs() < 1e-4, "{got} vs {want}");
    let err = max_abs_diff(&av, &to_vec(&b));
    assert!(err < 1e-4, "slices vs im2col: {err}");
}

/// Central finite differences of `f` at `v` (modified in place and restored).
fn finite_diff(v: &mut [f64], eps: f64, mut f: impl FnMut(&[f64]) -> f64) -> Vec<f64> {
    (0..v.len())
        .map(|i| {
            let orig = v[i];
            v[i] = orig + eps;
            let fp = f(v);
            v[i] = orig - eps;
            let fm = f(v);
            v[i] = orig;
            (fp - fm) / (2.0 * eps)
        })
        .collect()
}

fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().map(|v| v.abs()).fold(1e-3, f64::max);
    max_abs_diff(a, b) / scale
}

#[test]
fn conv3d_gradients_match_finite_differences() {
    let dev = Device::Cpu;
    let mut rng = Rng(4);
    let configs: [(ConvFn, Conv3dConfig); 5] = [
        (conv3d, Conv3dConfig::uniform(1, 1)),
        (conv3d_slices, Conv3dConfig::uniform(1, 1)),
        (conv3d_slices, Conv3dConfig::uniform(2, 1)),
        (conv3d_im2col, Conv3dConfig::uniform(2, 0)),
        (
            conv3d_im2col,
            Conv3dConfig {
                stride: [1, 2, 1],
                padding: [1, 0, 1],
            },
        ),
    ];
    for (f, cfg) in configs {
        let (b, c, o) = (1, 2, 2);
        let (xs, ws) = ((b, c, 4, 4, 3), (o, c, 3, 2, 3));
        let mut xv = rng.vec(b * c * 48, -1.0, 1.0);
        let mut wv = rng.vec(o * c * 18, -1.0, 1.0);
        let mut bv = rng.vec(o, -1.0, 1.0);
        // Loss = sum(conv(x, w, b) * r) with a fixed random r.
        let y0 = f(
            &Tensor::from_vec(xv.clone(), xs, &dev).unwrap(),
            &Tensor::from_vec(wv.clone(), ws, &dev).unwrap(),
            Some(&Tensor::from_vec(bv.clone(), o, &dev).unwrap()),
            cfg,
        )
        .unwrap();
        let r = Tensor::from_vec(rng.vec(y0.elem_count(), -1.0, 1.0), y0.shape(), &dev).unwrap();
        let loss = |xv: &[f64], wv: &[f64], bv: &[f64]| -> f64 {
            let y = f(
                &Tensor::from_slice(xv, xs, &dev).unwrap(),
                &Tensor::from_slice(wv, ws, &dev).unwrap(),
                Some(&Tensor::from_slice(bv, o, &dev).unwrap()),
                cfg,
            )
            .unwrap();
            (y * &r)
                .unwrap()
                .sum_all()
                .unwrap()
                .to_scalar::<f64>()
                .unwrap()
        };

        let x = Var::from_tensor(&Tensor::from_vec(xv.clone(), xs, &dev).unwrap()).unwrap();
        let w = Var::from_tensor(&Tensor::from_vec(wv.clone(), ws, &dev).unwrap()).unwrap();
        let bb = Var::from_tensor(&Tensor::from_vec(bv.clone(), o, &dev).unwrap()).unwrap();
        let y = f(x.as_tensor(), w.as_tensor(), Some(bb.as_tensor()), cfg).unwrap();
        let l = (y * &r).unwrap().sum_all().unwrap();
        let grads = l.backward().unwrap();
        let gx = to_vec(grads.get(&x).unwrap());
        let gw = to_vec(grads.get(&w).unwrap());
        let gb = to_vec(grads.get(&bb).unwrap());

        let eps = 1e-6;
        let (wc, bc) = (wv.clone(), bv.clone());
        let fx = finite_diff(&mut xv, eps, |x| loss(x, &wc, &bc));
        let xc = xv.clone();
        let fw = finite_diff(&mut wv, eps, |w| loss(&xc, w, &bc));
        let wc = wv.clone();
        let fb = finite_diff(&mut bv, eps, |b| loss(&xc, &wc, b));
        assert!(
            rel_err(&gx, &fx) < 1e-6,
            "{cfg:?} dx: {}",
            rel_err(&gx, &fx)
        );
        assert!(
            rel_err(&gw, &fw) < 1e-6,
            "{cfg:?} dw: {}",
            rel_err(&gw, &fw)
        );
        assert!(
            rel_err(&gb, &fb) < 1e-6,
            "{cfg:?} db: {}",
            rel_err(&gb, &fb)
        );
    }
}

#[test]
fn conv3d_layer_names_shapes_and_init() {
    let dev = Device::Cpu;
    let vm = VarMap::new();
    let vb = VarBuilder::from_varmap(&vm, DType::F32, &dev);
    let layer = conv3d_layer(4, 6, 3, Conv3dConfig::uniform(1, 1), vb.pp("conv")).unwrap();
    assert_eq!(layer.weight.dims(), &[6, 4, 3, 3, 3]);
    assert_eq!(layer.bias.as_ref().unwrap().dims(), &[6]);
    let names: Vec<String> = {
        let data = vm.data().lock().unwrap();
        let mut v: Vec<String> = data.keys().cloned().collect();
        v.sort();
        v
    };
    assert_eq!(
        names,
        vec!["conv.bias".to_string(), "conv.weight".to_string()]
    );
    let bound = 1.0 / ((4 * 27) as f64).sqrt();
    for t in [&layer.weight, layer.bias.as_ref().unwrap()] {
        let v = to_vec(t);
        assert!(v.iter().all(|x| x.abs() <= bound));
        // Not all zero / constant.
        let mx = v.iter().cloned().fold(f64::MIN, f64::max);
        let mn = v.iter().cloned().fold(f64::MAX, f64::min);
        assert!(mx - mn > 0.5 * bound);
    }
    let x = Tensor::zeros((2, 4, 5, 5, 5), DType::F32, &dev).unwrap();
    let y = layer.forward(&x).unwrap();
    assert_eq!(y.dims(), &[2, 6, 5, 5, 5]);
    // Zero input: output is the bias everywhere.
    let bv = to_vec(layer.bias.as_ref().unwrap());
    let yv = to_vec(&y);
    for (i, v) in yv.iter().enumerate() {
        let oc = (i / 125) % 6;
        assert!((v - bv[oc]).abs() < 1e-7);
    }
}

// ---------------------------------------------------------------------------------
// grid_sample_3d

/// Naive trilinear grid_sample (bilinear mode, border padding, align_corners=True),
/// written the way PyTorch's CPU kernel is: unnormalize, clip, 8 corners with bounds checks.
fn grid_sample_ref(input: &[f64], idims: [usize; 5], grid: &[f64], gdims: [usize; 4]) -> Vec<f64> {
    let [b, c, d, h, w] = idims;
    let [gb, od, oh, ow] = gdims;
    assert_eq!(b, gb);
    let unnorm = |g: f64, size: usize| -> f64 {
        let v = (g + 1.0) / 2.0 * (size as f64 - 1.0);
        v.clamp(0.0, size as f64 - 1.0)
    };
    let mut out = vec![0.0; b * c * od * oh * ow];
    for bi in 0..b {
        for p in 0..od * oh * ow {
            let g = &grid[(bi * od * oh * ow + p) * 3..][..3];
            let ix = unnorm(g[0], w);
            let iy = unnorm(g[1], h);
            let iz = unnorm(g[2], d);
            let (x0, y0, z0) = (ix.floor(), iy.floor(), iz.floor());
            let (tx, ty, tz) = (ix - x0, iy - y0, iz - z0);
            for ch in 0..c {
                let mut s = 0.0;
                for (dz, wz) in [(0.0, 1.0 - tz), (1.0, tz)] {
                    for (dy, wy) in [(0.0, 1.0 - ty), (1.0, ty)] {
                        for (dx, wx) in [(0.0, 1.0 - tx), (1.0, tx)] {
                            let (zz, yy, xx) = (z0 + dz, y0 + dy, x0 + dx);
                            if zz < 0.0
                                || yy < 0.0
                                || xx < 0.0
                                || zz > d as f64 - 1.0
                                || yy > h as f64 - 1.0
                                || xx > w as f64 - 1.0
                            {
                                continue;
                            }
                            let (zz, yy, xx) = (zz as usize, yy as usize, xx as usize);
                            s += wz * wy * wx * input[(((bi * c + ch) * d + zz) * h + yy) * w + xx];
                        }
                    }
                }
                out[(bi * c + ch) * od * oh * ow + p] = s;
            }
        }
    }
    out
}

fn check_grid_sample(input: &[f64], idims: [usize; 5], grid: &[f64], gdims: [usize; 4]) {
    let dev = Device::Cpu;
    let want = grid_sample_ref(input, idims, grid, gdims);
    let [gb, od, oh, ow] = gdims;
    for (dtype, tol) in [(DType::F32, 1e-5), (DType::F64, 1e-12)] {
        let x = Tensor::from_slice(input, &idims, &dev)
            .unwrap()
            .to_dtype(dtype)
            .unwrap();
        let g = Tensor::from_slice(grid, (gb, od, oh, ow, 3), &dev)
            .unwrap()
            .to_dtype(dtype)
            .unwrap();
        let y = grid_sample_3d(&x, &g).unwrap();
        assert_eq!(y.dims(), &[idims[0], idims[1], od, oh, ow]);
        assert_eq!(y.dtype(), dtype);
        let err = max_abs_diff(&to_vec(&y), &want);
        assert!(err <= tol, "{dtype:?} {idims:?} {gdims:?}: max err {err}");
    }
}

#[test]
fn grid_sample_matches_naive_reference_inside_and_outside() {
    let mut rng = Rng(5);
    for &(d, h, w) in &[(4usize, 5usize, 6usize), (3, 2, 7), (1, 3, 2), (2, 1, 1)] {
        let idims = [2, 3, d, h, w];
        let input = rng.vec(idims.iter().product(), -1.0, 1.0);
        let gdims = [2, 3, 4, 5];
        // Points in [-1.6, 1.6]: many outside [-1, 1] on some axis (border clamps).
        let grid = rng.vec(2 * 3 * 4 * 5 * 3, -1.6, 1.6);
        check_grid_sample(&input, idims, &grid, gdims);
    }
}

#[test]
fn grid_sample_corners_and_border() {
    let mut rng = Rng(6);
    let (d, h, w) = (3, 4, 5);
    let idims = [1, 2, d, h, w];
    let input = rng.vec(idims.iter().product(), -1.0, 1.0);
    // The 8 corners exactly at ±1, plus points beyond them.
    let mut grid = Vec::new();
    for &z in &[-1.0, 1.0] {
        for &y in &[-1.0, 1.0] {
            for &x in &[-1.0, 1.0] {
                grid.extend_from_slice(&[x, y, z]);
            }
        }
    }
    for &(x, y, z) in &[
        (-3.0, 0.2, 0.1),
        (2.5, -7.0, 1.5),
        (0.0, 0.0, -1.01),
        (1.0, 1.0, 9.0),
    ] {
        grid.extend_from_slice(&[x, y, z]);
    }
    let gdims = [1, 1, 3, 4];
    check_grid_sample(&input, idims, &grid, gdims);

    // Explicitly: -1 -> index 0, +1 -> index size-1.
    let dev = Device::Cpu;
    let x = Tensor::from_slice(&input, &idims, &dev).unwrap();
    let g = Tensor::from_slice(&grid, (1, 1, 3, 4, 3), &dev).unwrap();
    let y = to_vec(&grid_sample_3d(&x, &g).unwrap());
    let at = |ch: usize, z: usize, yy: usize, xx: usize| input[((ch * d + z) * h + yy) * w + xx];
    let mut p = 0;
    for z in [0, d - 1] {
        for yy in [0, h - 1] {
            for xx in [0, w - 1] {
                for ch in 0..2 {
                    assert!((y[ch * 12 + p] - at(ch, z, yy, xx)).abs() < 1e-12);
                }
                p += 1;
            }
        }
    }
    // (1, 1, 9) clamps to the last voxel.
    assert!((y[11] - at(0, d - 1, h - 1, w - 1)).abs() < 1e-12);
}

#[test]
fn grid_sample_identity_grid_returns_input() {
    let dev = Device::Cpu;
    let mut rng = Rng(7);
    let (b, c, d, h, w) = (2, 3, 5, 6, 7);
    let input = rng.vec(b * c * d * h * w, -1.0, 1.0);
    let lin = |i: usize, n: usize| -1.0 + 2.0 * i as f64 / (n - 1) as f64;
    let mut grid = Vec::new();
    for _ in 0..b {
        for z in 0..d {
            for y in 0..h {
                for x in 0..w {
                    grid.extend_from_slice(&[lin(x, w), lin(y, h), lin(z, d)]);
                }
            }
        }
    }
    for (dtype, tol) in [(DType::F32, 1e-6), (DType::F64, 1e-12)] {
        let x = Tensor::from_slice(&input, (b, c, d, h, w), &dev)
            .unwrap()
            .to_dtype(dtype)
            .unwrap();
        let g = Tensor::from_slice(&grid, (b, d, h, w, 3), &dev)
            .unwrap()
            .to_dtype(dtype)
            .unwrap();
        let y = grid_sample_3d(&x, &g).unwrap();
        let err = max_abs_diff(&to_vec(&y), &input);
        assert!(err <= tol, "{dtype:?}: {err}");
    }
}

#[test]
fn grid_sample_gradients_match_finite_differences() {
    let dev = Device::Cpu;
    let mut rng = Rng(8);
    let (b, c, d, h, w) = (2, 2, 3, 4, 5);
    let idims = (b, c, d, h, w);
    let (od, oh, ow) = (2, 2, 3);
    let gdims = (b, od, oh, ow, 3);
    let mut input = rng.vec(b * c * d * h * w, -1.0, 1.0);
    // Grid points strictly inside and at least 0.1 cell away from voxel centres, so the
    // loss is smooth in a neighbourhood of each point.
    let sizes = [w, h, d];
    let mut grid = Vec::new();
    for _ in 0..b * od * oh * ow {
        for &n in &sizes {
            let cells = (n - 1) as f64;
            let cell = rng.below(n - 1) as f64;
            let pos = cell + rng.uniform(0.1, 0.9); // continuous index
            grid.push(pos / cells * 2.0 - 1.0);
        }
    }
    let r = rng.vec(b * c * od * oh * ow, -1.0, 1.0);
    let rt = Tensor::from_slice(&r, (b, c, od, oh, ow), &dev).unwrap();
    let loss = |inp: &[f64], g: &[f64]| -> f64 {
        let y = grid_sample_3d(
            &Tensor::from_slice(inp, idims, &dev).unwrap(),
            &Tensor::from_slice(g, gdims, &dev).unwrap(),
        )
        .unwrap();
        (y * &rt)
            .unwrap()
            .sum_all()
            .unwrap()
            .to_scalar::<f64>()
            .unwrap()
    };
    let xi = Var::from_tensor(&Tensor::from_slice(&input, idims, &dev).unwrap()).unwrap();
    let xg = Var::from_tensor(&Tensor::from_slice(&grid, gdims, &dev).unwrap()).unwrap();
    let y = grid_sample_3d(xi.as_tensor(), xg.as_tensor()).unwrap();
    let grads = (y * &rt).unwrap().sum_all().unwrap().backward().unwrap();
    let gi = to_vec(grads.get(&xi).unwrap());
    let gg = to_vec(grads.get(&xg).unwrap());
    let eps = 1e-6;
    let gc = grid.clone();
    let fi = finite_diff(&mut input, eps, |inp| loss(inp, &gc));
    let ic = input.clone();
    let fg = finite_diff(&mut grid, eps, |g| loss(&ic, g));
    assert!(rel_err(&gi, &fi) < 1e-6, "d input: {}", rel_err(&gi, &fi));
    assert!(rel_err(&gg, &fg) < 1e-6, "d grid: {}", rel_err(&gg, &fg));
    assert!(gg.iter().any(|v| v.abs() > 1e-3));
}

#[test]
fn grid_sample_grid_gradient_is_zero_where_clamped() {
    let dev = Device::Cpu;
    let input = Tensor::arange(0.0f64, 24.0, &dev)
        .unwrap()
        .reshape((1, 1, 2, 3, 4))
        .unwrap();
    // x far outside on both sides, y and z inside.
    let g = Var::from_tensor(
        &Tensor::from_slice(&[-2.0f64, 0.3, 0.1, 2.0, -0.2, 0.4], (1, 1, 1, 2, 3), &dev).unwrap(),
    )
    .unwrap();
    let y = grid_sample_3d(&input, g.as_tensor()).unwrap();
    let grads = y.sum_all().unwrap().backward().unwrap();
    let gg = to_vec(grads.get(&g).unwrap());
    assert_eq!(gg[0], 0.0);
    assert_eq!(gg[3], 0.0);
    assert!(gg[1].abs() > 0.1 && gg[2].abs() > 0.1);
}

/// The kernels' `exp` against f64 `exp` on a dense sweep of its range: within 2 ulp
/// (relative 2.4e-7); and softmax rows sum to 1 and match the f64 formula.
#[test]
fn fast_exp_and_softmax_match_f64() {
    use ghop::ops::exp::{exp_f32, silu_f32, softmax_rows};
    let mut worst = 0f64;
    let n = 200_000;
    for i in 0..=n {
        let x = -87.0 + 175.0 * i as f64 / n as f64;
        let x32 = x as f32;
        let want = f64::from(x32).exp();
        let rel = (f64::from(exp_f32(x32)) - want).abs() / want;
        worst = worst.max(rel);
    }
    assert!(worst < 2.4e-7, "worst relative error {worst}");
    assert_eq!(exp_f32(0.0), 1.0);
    for x in [-30.0f32, -2.5, -0.1, 0.0, 0.7, 3.0, 40.0] {
        let want = f64::from(x) / (1.0 + (-f64::from(x)).exp());
        assert!(
            (f64::from(silu_f32(x)) - want).abs() <= 1e-6 * (1.0 + want.abs()),
            "silu({x})"
        );
    }
    let mut rows: Vec<f32> = (0..3 * 7)
        .map(|i| ((i * 37 % 11) as f32 - 5.0) * 1.7)
        .collect();
    let orig = rows.clone();
    softmax_rows(&mut rows, 7);
    for (r, o) in rows.chunks(7).zip(orig.chunks(7)) {
        let m = o
            .iter()
            .fold(f64::NEG_INFINITY, |m, &v| m.max(f64::from(v)));
        let z: f64 = o.iter().map(|&v| (f64::from(v) - m).exp()).sum();
        for (g, &v) in r.iter().zip(o) {
            let want = (f64::from(v) - m).exp() / z;
            assert!((f64::from(*g) - want).abs() < 1e-6, "{g} vs {want}");
        }
        assert!((r.iter().map(|&v| f64::from(v)).sum::<f64>() - 1.0).abs() < 1e-6);
    }
}

/// erf in f64 from its Taylor series (|x| <= 5: the largest term is ~1e9, so ~1e-7
/// relative cancellation is still far below what f32 resolves; erf(5) = 1 - 1.5e-12).
fn erf_f64(x: f64) -> f64 {
    if x.abs() > 5.0 {
        return x.signum();
    }
    let (mut term, mut sum) = (x, x);
    for n in 1..200 {
        term *= -x * x / n as f64;
        sum += term / (2 * n + 1) as f64;
    }
    sum * 2.0 / std::f64::consts::PI.sqrt()
}

/// The kernels' erf within 6e-7 of f64 erf on [-6, 6], GELU within 2e-7 (1 + |x|) of
/// the f64 formula, and GEGLU rows `a * gelu(gate)` from each row's two halves.
#[test]
fn fast_erf_gelu_and_geglu_match_f64() {
    use ghop::ops::exp::{erf_f32, geglu_rows, gelu_f32};
    assert!((erf_f64(1.0) - 0.842_700_792_949_715).abs() < 1e-14);
    let mut worst = (0f64, 0f64);
    let n = 120_000;
    for i in 0..=n {
        let x = (-6.0 + 12.0 * i as f64 / n as f64) as f32;
        let x64 = f64::from(x);
        worst.0 = worst.0.max((f64::from(erf_f32(x)) - erf_f64(x64)).abs());
        let want = 0.5 * x64 * (1.0 + erf_f64(x64 / std::f64::consts::SQRT_2));
        worst.1 = worst
            .1
            .max((f64::from(gelu_f32(x)) - want).abs() / (1.0 + x64.abs()));
    }
    assert!(
        worst.0 < 6e-7 && worst.1 < 2e-7,
        "worst erf, gelu errors {worst:?}"
    );
    assert_eq!(gelu_f32(0.0), 0.0);
    assert_eq!(gelu_f32(-30.0), 0.0);
    let x: Vec<f32> = (0..2 * 2 * 3).map(|i| (i as f32 - 5.5) * 0.6).collect();
    let g = geglu_rows(&x, 3);
    assert_eq!(g.len(), 6);
    for (r, gr) in x.chunks(6).zip(g.chunks(3)) {
        for j in 0..3 {
            let gate = f64::from(r[3 + j]);
            let want =
                f64::from(r[j]) * 0.5 * gate * (1.0 + erf_f64(gate / std::f64::consts::SQRT_2));
            assert!(
                (f64::from(gr[j]) - want).abs() < 1e-6,
                "{} vs {want}",
                gr[j]
            );
        }
    }
}
