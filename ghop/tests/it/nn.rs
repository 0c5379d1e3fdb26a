//! The G-HOP networks: official sizes and parameter names against
//! `shared/reference/ghop_unet_keys.tsv`, small-configuration forward passes, and
//! nearest-code quantisation.

use std::collections::BTreeMap;

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use ghop::nn::{
    count_parameters, parameter_shapes, total_parameters, vqvae::quantize_nearest, GhopConfig,
    UNet3d, UNetConfig, VqVae, VqVaeConfig,
};

/// Reference names and shapes; panics with a clear message when the file is missing.
fn reference_keys() -> BTreeMap<String, Vec<usize>> {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference/ghop_unet_keys.tsv");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "reference key list {} is missing or unreadable ({e}); it is required to check \
             the official parameter names",
            path.display()
        )
    });
    let mut out = BTreeMap::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let (name, shape) = line
            .split_once('\t')
            .unwrap_or_else(|| panic!("line {}: no tab in {line:?}", i + 1));
        let dims: Vec<usize> = shape
            .trim()
            .trim_start_matches('[')
            .trim_end_matches(']')
            .split(',')
            .filter(|s| !s.trim().is_empty())
            .map(|s| s.trim().parse().expect("shape entry"))
            .collect();
        out.insert(name.to_string(), dims);
    }
    assert!(!out.is_empty(), "{} has no entries", path.display());
    out
}

/// Compare our variables under `prefix` with the reference entries under `prefix`.
fn compare(varmap: &VarMap, prefix: &str) -> (usize, Vec<String>) {
    let reference: BTreeMap<_, _> = reference_keys()
        .into_iter()
        .filter(|(k, _)| k.starts_with(prefix))
        .collect();
    let ours: BTreeMap<_, _> = parameter_shapes(varmap).into_iter().collect();
    let mut problems = Vec::new();
    for (name, shape) in &reference {
        match ours.get(name) {
            None => problems.push(format!("missing: {name} {shape:?}")),
            Some(s) if s != shape => {
                problems.push(format!("shape: {name} ours {s:?} ref {shape:?}"))
            }
            _ => {}
        }
    }
    for (name, shape) in &ours {
        if !reference.contains_key(name) {
            problems.push(format!("not in reference: {name} {shape:?}"));
        }
    }
    (reference.len(), problems)
}

fn within(n: usize, target: f64, tol: f64) -> bool {
    ((n as f64 - target) / target).abs() <= tol
}

#[test]
fn official_unet_matches_reference_names_shapes_and_size() {
    let varmap = VarMap::new();
    let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
    let t0 = std::time::Instant::now();
    let _unet = UNet3d::new(&UNetConfig::official(), vb.pp("glide_model")).unwrap();
    let built = t0.elapsed();
    let total = total_parameters(&varmap);
    eprintln!(
        "official UNet: {total} parameters ({:.1} MB f32), built in {built:.2?}",
        total as f64 * 4.0 / 1e6
    );
    for (m, n) in count_parameters(&varmap) {
        eprintln!("  {m:40} {n:>10}");
    }
    let (nref, problems) = compare(&varmap, "glide_model.");
    for p in &problems {
        eprintln!("{p}");
    }
    assert!(
        nref > 600,
        "reference lists only {nref} glide_model entries"
    );
    assert!(
        problems.is_empty(),
        "{} name/shape mismatches (listed above)",
        problems.len()
    );
    assert!(
        within(total, 47.3e6, 0.01),
        "UNet has {total} parameters, expected ~47.3M"
    );
}

#[test]
fn official_vqvae_matches_reference_names_shapes_and_size() {
    let varmap = VarMap::new();
    let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
    let _vq = VqVae::new(&VqVaeConfig::official(), vb.pp("ae").pp("model")).unwrap();
    let total = total_parameters(&varmap);
    eprintln!("official VQ-VAE: {total} parameters (incl. 2 buffer elements)");
    for (m, n) in count_parameters(&varmap) {
        eprintln!("  {m:40} {n:>10}");
    }
    let (nref, problems) = compare(&varmap, "ae.model.");
    for p in &problems {
        eprintln!("{p}");
    }
    assert!(nref > 100, "reference lists only {nref} ae.model entries");
    assert!(
        problems.is_empty(),
        "{} name/shape mismatches (listed above)",
        problems.len()
    );
    assert!(
        within(total, 26.3e6, 0.01),
        "VQ-VAE has {total} parameters, expected ~26.3M"
    );
}

/// A freshly built UNet of `cfg` with its zero-initialised output layers set to small
/// random weights, so that a check sees the whole network (a fresh UNet outputs zero).
fn live_unet(cfg: &UNetConfig) -> (VarMap, UNet3d) {
    let dev = Device::Cpu;
    let varmap = VarMap::new();
    let vb = VarBuilder::from_varmap(&varmap, DType::F32, &dev);
    let unet = UNet3d::new(cfg, vb).unwrap();
    for (name, var) in varmap.data().lock().unwrap().iter() {
        if name.ends_with("out_layers.3.weight")
            || name.ends_with("proj_out.weight")
            || name == "out.2.weight"
        {
            var.set(&Tensor::randn(0f32, 0.05, var.shape(), &dev).unwrap())
                .unwrap();
        }
    }
    (varmap, unet)
}

#[test]
fn small_unet_forward_shape_and_finite() {
    let cfg = UNetConfig::small();
    let dev = Device::Cpu;
    let (varmap, unet) = live_unet(&cfg);
    eprintln!("small UNet: {} parameters", total_parameters(&varmap));
    let x = Tensor::randn(0f32, 1.0, (1, cfg.in_channels, 16, 16, 16), &dev).unwrap();
    let t = Tensor::new(&[500u32], &dev).unwrap();
    let ctx = Tensor::randn(0f32, 1.0, (1, 1, cfg.context_dim), &dev).unwrap();
    let t0 = std::time::Instant::now();
    let y = unet.forward(&x, &t, &ctx).unwrap();
    eprintln!("small UNet forward (debug build): {:.2?}", t0.elapsed());
    assert_eq!(y.dims(), &[1, cfg.in_channels, 16, 16, 16]);
    let v: Vec<f32> = y.flatten_all().unwrap().to_vec1().unwrap();
    assert!(v.iter().all(|a| a.is_finite()), "non-finite output");
    assert!(v.iter().any(|a| *a != 0.0), "output is all zero");
    // Eval forward is deterministic (no dropout).
    let y2 = unet.forward(&x, &t, &ctx).unwrap();
    let d = (y - y2)
        .unwrap()
        .abs()
        .unwrap()
        .max_all()
        .unwrap()
        .to_scalar::<f32>()
        .unwrap();
    assert_eq!(d, 0.0);
}

#[test]
fn small_vqvae_encode_decode_shapes() {
    let cfg = VqVaeConfig::small();
    let dev = Device::Cpu;
    let varmap = VarMap::new();
    let vb = VarBuilder::from_varmap(&varmap, DType::F32, &dev);
    let vq = VqVae::new(&cfg, vb).unwrap();
    eprintln!("small VQ-VAE: {} parameters", total_parameters(&varmap));
    let x = Tensor::randn(0f32, 0.5, (1, 1, 64, 64, 64), &dev).unwrap();
    let t0 = std::time::Instant::now();
    let h = vq.encode(&x).unwrap();
    assert_eq!(h.dims(), &[1, 3, 16, 16, 16]);
    let (zq, idx) = vq.quantize(&h).unwrap();
    assert_eq!(zq.dims(), &[1, 3, 16, 16, 16]);
    assert_eq!(idx.dims(), &[1, 16, 16, 16]);
    let y = vq.decode(&zq).unwrap();
    eprintln!(
        "small VQ-VAE encode+quantize+decode (debug build): {:.2?}",
        t0.elapsed()
    );
    assert_eq!(y.dims(), &[1, 1, 64, 64, 64]);
    let v: Vec<f32> = y.flatten_all().unwrap().to_vec1().unwrap();
    assert!(v.iter().all(|a| a.is_finite()));
}

#[test]
fn quantize_picks_the_nearest_code() {
    let dev = Device::Cpu;
    let (k, e) = (7usize, 3usize);
    let codebook = Tensor::randn(0f32, 1.0, (k, e), &dev).unwrap();
    let h = Tensor::randn(0f32, 1.0, (2, e, 3, 2, 4), &dev).unwrap();
    let (zq, idx) = quantize_nearest(&h, &codebook).unwrap();
    let cb: Vec<Vec<f32>> = codebook.to_vec2().unwrap();
    let hv: Vec<Vec<Vec<Vec<Vec<f32>>>>> = {
        let flat: Vec<f32> = h.flatten_all().unwrap().to_vec1().unwrap();
        let (b, d, hh, w) = (2, 3, 2, 4);
        (0..b)
            .map(|bi| {
                (0..d)
                    .map(|di| {
                        (0..hh)
                            .map(|hi| {
                                (0..w)
                                    .map(|wi| {
                                        (0..e)
                                            .map(|c| {
                                                flat[(((bi * e + c) * d + di) * hh + hi) * w + wi]
                                            })
                                            .collect()
                                    })
                                    .collect()
                            })
                            .collect()
                    })
                    .collect()
            })
            .collect()
    };
    let idx: Vec<u32> = idx.flatten_all().unwrap().to_vec1().unwrap();
    let zq_flat: Vec<f32> = zq.flatten_all().unwrap().to_vec1().unwrap();
    let mut n = 0;
    for (bi, hb) in hv.iter().enumerate() {
        for (di, hd) in hb.iter().enumerate() {
            for (hi, hh_) in hd.iter().enumerate() {
                for (wi, z) in hh_.iter().enumerate() {
                    let dist = |c: &Vec<f32>| -> f32 {
                        z.iter().zip(c).map(|(a, b)| (a - b) * (a - b)).sum()
                    };
                    let best = (0..k)
                        .min_by(|&a, &b| dist(&cb[a]).partial_cmp(&dist(&cb[b])).unwrap())
                        .unwrap();
                    assert_eq!(idx[n] as usize, best, "voxel {n}");
                    for c in 0..e {
                        let got = zq_flat[(((bi * e + c) * 3 + di) * 2 + hi) * 4 + wi];
                        assert!((got - cb[best][c]).abs() < 1e-6);
                    }
                    n += 1;
                }
            }
        }
    }
    assert_eq!(n, 2 * 3 * 2 * 4);
}

#[test]
fn config_json_roundtrip() {
    for cfg in [GhopConfig::official(), GhopConfig::small()] {
        let s = cfg.to_json().unwrap();
        assert_eq!(GhopConfig::from_json(&s).unwrap(), cfg);
    }
}

#[test]
fn info_reports_modules_and_totals_for_small() {
    // The small preset has no first stage: its object channel is the SDF itself.
    let rows = ghop::nn::info(&GhopConfig::small());
    let get = |k: &str| rows.iter().find(|(n, _)| n == k).map(|(_, v)| *v);
    let unet = get("glide_model (total)").unwrap();
    assert_eq!(get("ae.model (total)"), Some(0));
    assert_eq!(get("total").unwrap(), unet);
    assert!(get("glide_model.input_blocks").unwrap() > 0);
    assert!(get("ae.model.encoder").is_none());
    for (k, v) in &rows {
        eprintln!("  {k:40} {v:>10}");
    }
}

#[test]
fn small_unet_gradients_reach_the_transformer_and_resblocks() {
    // candle-nn's fused layer norm and softmax have no backward pass; ours must.
    let cfg = UNetConfig::small();
    let dev = Device::Cpu;
    let (varmap, unet) = live_unet(&cfg);
    let x = Tensor::randn(0f32, 1.0, (2, cfg.in_channels, 16, 16, 16), &dev).unwrap();
    let t = Tensor::new(&[3f32, 700.0], &dev).unwrap();
    let ctx = Tensor::randn(0f32, 1.0, (2, 1, cfg.context_dim), &dev).unwrap();
    let y = unet.forward_t(&x, &t, &ctx, true).unwrap();
    let loss = y.sqr().unwrap().mean_all().unwrap();
    let grads = loss.backward().unwrap();
    let data = varmap.data().lock().unwrap();
    for name in [
        "middle_block.1.transformer_blocks.0.norm1.weight",
        "middle_block.1.transformer_blocks.0.attn1.to_q.weight",
        // attn2.to_q/to_k get no gradient with a single context token (softmax over one
        // key is 1), as in the official model; to_v does.
        "middle_block.1.transformer_blocks.0.attn2.to_v.weight",
        "middle_block.1.transformer_blocks.0.ff.net.0.proj.weight",
        "input_blocks.1.0.in_layers.2.weight",
        "input_blocks.1.0.emb_layers.1.weight",
        "time_embed.0.weight",
    ] {
        let var = data
            .get(name)
            .unwrap_or_else(|| panic!("no variable {name}"));
        let g = grads
            .get(var.as_tensor())
            .unwrap_or_else(|| panic!("no gradient for {name}"));
        let n = g
            .abs()
            .unwrap()
            .sum_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!(n.is_finite() && n > 0.0, "gradient of {name} is {n}");
    }
}

/// Forward timings at batch 1; run with
/// `RAYON_NUM_THREADS=2 cargo test --release -p ghop --test it nn:: -- --ignored --nocapture`.
#[test]
#[ignore]
fn bench_unet_forward_batch1() {
    let dev = Device::Cpu;
    for (label, cfg) in [
        ("small", UNetConfig::small()),
        ("official", UNetConfig::official()),
    ] {
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &dev);
        let unet = UNet3d::new(&cfg, vb).unwrap();
        let x = Tensor::randn(0f32, 1.0, (1, cfg.in_channels, 16, 16, 16), &dev).unwrap();
        let t = Tensor::new(&[500u32], &dev).unwrap();
        let ctx = Tensor::randn(0f32, 1.0, (1, 1, cfg.context_dim), &dev).unwrap();
        unet.forward(&x, &t, &ctx).unwrap();
        let n = 3;
        let t0 = std::time::Instant::now();
        for _ in 0..n {
            unet.forward(&x, &t, &ctx).unwrap();
        }
        eprintln!(
            "{label} UNet forward, batch 1: {:.1} ms ({} threads)",
            t0.elapsed().as_secs_f64() * 1e3 / n as f64,
            candle_core::utils::get_num_threads()
        );
    }
}

/// Small VQ-VAE timings at batch 1 (same command as [`bench_unet_forward_batch1`]).
#[test]
#[ignore]
fn bench_small_vqvae_batch1() {
    let dev = Device::Cpu;
    let cfg = VqVaeConfig::small();
    let varmap = VarMap::new();
    let vb = VarBuilder::from_varmap(&varmap, DType::F32, &dev);
    let vq = VqVae::new(&cfg, vb).unwrap();
    let x = Tensor::randn(0f32, 0.5, (1, 1, 64, 64, 64), &dev).unwrap();
    let t0 = std::time::Instant::now();
    let h = vq.encode(&x).unwrap();
    let t1 = std::time::Instant::now();
    let y = vq.quantize_decode(&h).unwrap();
    let t2 = std::time::Instant::now();
    assert_eq!(y.dims(), &[1, 1, 64, 64, 64]);
    eprintln!(
        "small VQ-VAE batch 1: encode {:.1} ms, quantize+decode {:.1} ms",
        (t1 - t0).as_secs_f64() * 1e3,
        (t2 - t1).as_secs_f64() * 1e3
    );
}

/// GroupNorm, alone, with SiLU and with FiLM + SiLU, on both paths (the fused inference
/// kernel for plain tensors, candle ops when the input tracks a gradient) against the
/// formula written out here in f64.
#[test]
fn group_norm_paths_match_the_formula() {
    use candle_core::{Module, Var};
    let dev = Device::Cpu;
    let (b, c, s, groups, eps) = (2usize, 8usize, 27usize, 4usize, 1e-5);
    let xv: Vec<f32> = (0..b * c * s)
        .map(|i| (i as f32 * 0.37).sin() * 2.0 + 0.3 * (i % 5) as f32)
        .collect();
    let wv: Vec<f32> = (0..c).map(|i| 0.5 + 0.1 * i as f32).collect();
    let bv: Vec<f32> = (0..c).map(|i| -0.2 + 0.05 * i as f32).collect();
    let scv: Vec<f32> = (0..b * c).map(|i| 0.1 * (i as f32).cos()).collect();
    let shv: Vec<f32> = (0..b * c).map(|i| 0.3 * (i as f32).sin()).collect();
    let tensors = std::collections::HashMap::from([
        (
            "weight".to_string(),
            Tensor::new(wv.as_slice(), &dev).unwrap(),
        ),
        (
            "bias".to_string(),
            Tensor::new(bv.as_slice(), &dev).unwrap(),
        ),
    ]);
    let gn = ghop::nn::norm::group_norm(
        groups,
        c,
        eps,
        VarBuilder::from_tensors(tensors, DType::F32, &dev),
    )
    .unwrap();
    // The formula.
    let cg = c / groups;
    let want = |film: bool, silu: bool| -> Vec<f64> {
        let mut out = vec![0f64; xv.len()];
        for bi in 0..b {
            for g in 0..groups {
                let idx: Vec<usize> = (0..cg * s).map(|k| (bi * c + g * cg) * s + k).collect();
                let n = idx.len() as f64;
                let mean = idx.iter().map(|&i| f64::from(xv[i])).sum::<f64>() / n;
                let var = idx
                    .iter()
                    .map(|&i| (f64::from(xv[i]) - mean).powi(2))
                    .sum::<f64>()
                    / n;
                for &i in &idx {
                    let ch = (i / s) % c;
                    let mut y = (f64::from(xv[i]) - mean) / (var + eps).sqrt() * f64::from(wv[ch])
                        + f64::from(bv[ch]);
                    if film {
                        y = y * (1.0 + f64::from(scv[bi * c + ch])) + f64::from(shv[bi * c + ch]);
                    }
                    if silu {
                        y /= 1.0 + (-y).exp();
                    }
                    out[i] = y;
                }
            }
        }
        out
    };
    let x = Tensor::from_vec(xv.clone(), (b, c, 3, 3, 3), &dev).unwrap();
    let scale = Tensor::from_vec(scv.clone(), (b, c, 1, 1, 1), &dev).unwrap();
    let shift = Tensor::from_vec(shv.clone(), (b, c, 1, 1, 1), &dev).unwrap();
    let tracked = Var::from_tensor(&x).unwrap();
    for (path, input) in [("fused", &x), ("composed", tracked.as_tensor())] {
        let got = [
            (gn.forward(input).unwrap(), want(false, false)),
            (gn.forward_silu(input).unwrap(), want(false, true)),
            (
                gn.forward_film_silu(input, &scale, &shift).unwrap(),
                want(true, true),
            ),
        ];
        for (k, (y, w)) in got.iter().enumerate() {
            assert_eq!(y.dims(), x.dims());
            let y: Vec<f32> = y.flatten_all().unwrap().to_vec1().unwrap();
            for (i, (a, e)) in y.iter().zip(w).enumerate() {
                assert!(
                    (f64::from(*a) - e).abs() < 1e-5,
                    "{path} form {k} [{i}]: {a} vs {e}"
                );
            }
        }
    }
}

/// The shipped prior's inference UNet (plain tensors: fused GroupNorm, fused softmax,
/// direct convolution) gives what the trainable network on the same variables gives
/// (candle ops with autograd) on a batch of two.
#[test]
fn inference_kernels_match_the_trainable_network() {
    let dev = Device::Cpu;
    let prior = ghop::prior::Prior::shipped(&dev).unwrap();
    let vb = VarBuilder::from_varmap(&prior.varmap, DType::F32, &dev);
    let (trainable, _) = ghop::nn::build_on(&prior.cfg, vb).unwrap();
    let u = &prior.cfg.unet;
    let n = u.in_channels * u.grid_size.pow(3);
    let x: Vec<f32> = (0..2 * n).map(|i| (i as f32 * 0.013).sin()).collect();
    let s = u.grid_size;
    let x = Tensor::from_vec(x, (2, u.in_channels, s, s, s), &dev).unwrap();
    let t = Tensor::new(&[40u32, 700], &dev).unwrap();
    let ctx = prior
        .context(&["an image of a hand grasping a mug".into(), String::new()])
        .unwrap();
    let run = |unet: &UNet3d| -> Vec<f32> {
        let y = unet.forward(&x, &t, &ctx).unwrap();
        y.flatten_all().unwrap().to_vec1().unwrap()
    };
    let (a, b) = (run(&prior.unet), run(&trainable));
    let scale = b.iter().fold(0f32, |m, v| m.max(v.abs()));
    assert!(scale > 0.1, "{scale}");
    for (i, (p, q)) in a.iter().zip(&b).enumerate() {
        assert!((p - q).abs() < 1e-4 * (1.0 + scale), "[{i}]: {p} vs {q}");
    }
}

/// The guided pair (layers before the first cross-attention run once) gives what the
/// network gives on the doubled batch: on the shipped prior (attention at 8^3 only,
/// split in the third input block) and on a small UNet with attention at every level
/// (split in the first residual block's sequence, on an 8^3 grid), at batch 2 with two
/// timesteps.
#[test]
fn guided_pair_matches_the_doubled_batch() {
    let dev = Device::Cpu;
    let prior = ghop::prior::Prior::shipped(&dev).unwrap();
    let mut everywhere = UNetConfig::small();
    everywhere.attention_resolutions = vec![1, 2];
    everywhere.grid_size = 8; // 512 tokens at the first level, not 4,096
    let (_, dense) = live_unet(&everywhere);
    for unet in [&prior.unet, &dense] {
        let u = unet.config();
        let s = u.grid_size;
        let n = 2 * u.in_channels * s.pow(3);
        let x: Vec<f32> = (0..n).map(|i| (i as f32 * 0.017).cos()).collect();
        let x = Tensor::from_vec(x, (2, u.in_channels, s, s, s), &dev).unwrap();
        let t = Tensor::new(&[40u32, 700], &dev).unwrap();
        let ctx = |seed: f32| {
            let v: Vec<f32> = (0..2 * u.context_dim)
                .map(|i| (i as f32 * seed).sin())
                .collect();
            Tensor::from_vec(v, (2, 1, u.context_dim), &dev).unwrap()
        };
        let (cond, uncond) = (ctx(0.31), ctx(0.07));
        let pair = unet.forward_pair(&x, &t, &cond, &uncond).unwrap();
        let both = unet
            .forward(
                &Tensor::cat(&[&x, &x], 0).unwrap(),
                &Tensor::cat(&[&t, &t], 0).unwrap(),
                &Tensor::cat(&[&cond, &uncond], 0).unwrap(),
            )
            .unwrap();
        assert_eq!(pair.dims(), both.dims());
        let a: Vec<f32> = pair.flatten_all().unwrap().to_vec1().unwrap();
        let b: Vec<f32> = both.flatten_all().unwrap().to_vec1().unwrap();
        let scale = b.iter().fold(0f32, |m, v| m.max(v.abs()));
        assert!(scale > 0.01, "{scale}");
        for (i, (p, q)) in a.iter().zip(&b).enumerate() {
            assert!((p - q).abs() < 1e-5 * (1.0 + scale), "[{i}]: {p} vs {q}");
        }
        // The halves differ: the context matters, so the split came before its use.
        let half = a.len() / 2;
        let gap = (0..half)
            .map(|i| (a[i] - a[half + i]).abs())
            .fold(0f32, f32::max);
        assert!(gap > 1e-4, "cond and uncond halves equal: {gap}");
    }
}

/// Cross-attention over a one-token context (the prompt's pooled embedding): frozen
/// weights take the shortcut (every query gets the key's value), and agree with the
/// full attention, which a tracked input forces; with two tokens the queries matter.
#[test]
fn one_token_cross_attention_is_the_value_for_every_query() {
    use ghop::nn::attention::CrossAttention;
    let dev = Device::Cpu;
    let (qd, cd, heads, dh) = (8, 6, 2, 4);
    let inner = heads * dh;
    let shapes = [
        ("to_q.weight", vec![inner, qd]),
        ("to_k.weight", vec![inner, cd]),
        ("to_v.weight", vec![inner, cd]),
        ("to_out.0.weight", vec![qd, inner]),
        ("to_out.0.bias", vec![qd]),
    ];
    let tensors = shapes
        .iter()
        .map(|(n, s)| {
            (
                n.to_string(),
                Tensor::randn(0f32, 1.0, s.as_slice(), &dev).unwrap(),
            )
        })
        .collect();
    let attn = CrossAttention::new(
        qd,
        cd,
        heads,
        dh,
        VarBuilder::from_tensors(tensors, DType::F32, &dev),
    )
    .unwrap();
    let x = Tensor::randn(0f32, 1.0, (2, 5, qd), &dev).unwrap();
    let full = |x: &Tensor, c: &Tensor| {
        let xv = candle_core::Var::from_tensor(x).unwrap();
        attn.forward(xv.as_tensor(), Some(c)).unwrap()
    };
    let c1 = Tensor::randn(0f32, 1.0, (2, 1, cd), &dev).unwrap();
    let fast = attn.forward(&x, Some(&c1)).unwrap();
    let slow = full(&x, &c1);
    let diff = (fast.clone() - &slow)
        .unwrap()
        .abs()
        .unwrap()
        .max_all()
        .unwrap();
    assert!(diff.to_scalar::<f32>().unwrap() < 1e-5, "{diff}");
    // Same output for every query of a batch item.
    let rows = fast.to_vec3::<f32>().unwrap();
    assert!(rows.iter().all(|item| item.iter().all(|r| r == &item[0])));
    // Two context tokens: the softmax weights depend on the query, so the rows differ.
    let c2 = Tensor::randn(0f32, 1.0, (2, 2, cd), &dev).unwrap();
    let two = attn
        .forward(&x, Some(&c2))
        .unwrap()
        .to_vec3::<f32>()
        .unwrap();
    assert!(two[0][0] != two[0][1]);
}
