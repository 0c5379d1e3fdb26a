//! `ghop::train`: AdamW against torch's update written out by hand, checkpoint resume
//! against an uninterrupted run, and the loss's determinism, per-element noising and
//! text-drop rate.

use candle_core::{DType, Device, Tensor};
use candle_nn::{Init, VarMap};
use ghop::diffusion::{seeded_noise, Schedule};
use ghop::nn::{GhopConfig, Resample, UNet3d, UNetConfig};
use ghop::train::{
    diffusion_loss, diffusion_loss_with, train_loop, AdamW, Checkpoint, Draw, LrSchedule,
    TrainOptions, MAX_TRAIN_T,
};

/// torch.optim.AdamW (amsgrad off) and clip_grad_norm_, step by step in f64, on
/// f(a, b) = 1.5 a^2 + b^3 (gradient (3a, 3b^2)).
fn torch_by_hand(clip: Option<f64>) -> [f64; 2] {
    let (lr, wd, b1, b2, eps) = (0.1f64, 0.01f64, 0.9f64, 0.999f64, 1e-8f64);
    let (mut p, mut m, mut v) = ([1.0f64, -2.0], [0.0f64; 2], [0.0f64; 2]);
    for step in 1..=3 {
        let mut g = [3.0 * p[0], 3.0 * p[1] * p[1]];
        if let Some(c) = clip {
            let norm = (g[0] * g[0] + g[1] * g[1]).sqrt();
            let coef = (c / (norm + 1e-6)).min(1.0);
            g = [g[0] * coef, g[1] * coef];
        }
        for i in 0..2 {
            p[i] *= 1.0 - lr * wd;
            m[i] = b1 * m[i] + (1.0 - b1) * g[i];
            v[i] = b2 * v[i] + (1.0 - b2) * g[i] * g[i];
            let (bc1, bc2) = (1.0 - b1.powi(step), 1.0 - b2.powi(step));
            p[i] -= lr / bc1 * m[i] / (v[i].sqrt() / bc2.sqrt() + eps);
        }
    }
    p
}

#[test]
fn adamw_matches_torch_by_hand() {
    for clip in [None, Some(1.0)] {
        let dev = Device::Cpu;
        let vm = VarMap::new();
        let a = vm.get(1, "a", Init::Const(1.0), DType::F64, &dev).unwrap();
        let b = vm.get(1, "b", Init::Const(-2.0), DType::F64, &dev).unwrap();
        let mut opt = AdamW::new(&vm, 0.1, 0.01).unwrap();
        assert_eq!(opt.names(), ["a", "b"]);
        for _ in 0..3 {
            let f = ((a.sqr().unwrap() * 1.5).unwrap() + b.powf(3.0).unwrap()).unwrap();
            let norm = opt
                .step(&f.sum_all().unwrap().backward().unwrap(), clip)
                .unwrap();
            assert!(norm > 1.0, "clipping must be active: {norm}");
        }
        let got = [
            a.to_vec1::<f64>().unwrap()[0],
            b.to_vec1::<f64>().unwrap()[0],
        ];
        let want = torch_by_hand(clip);
        for i in 0..2 {
            assert!(
                (got[i] - want[i]).abs() < 1e-12,
                "{clip:?}: {got:?} vs {want:?}"
            );
        }
        assert_eq!(opt.step, 3);
    }
}

#[test]
fn adamw_state_round_trips() {
    let dev = Device::Cpu;
    let vm = VarMap::new();
    let w = vm.get(3, "w", Init::Const(0.5), DType::F32, &dev).unwrap();
    let wv = vm.data().lock().unwrap()["w"].clone();
    let mut opt = AdamW::new(&vm, 0.01, 0.0).unwrap();
    opt.step(
        &w.sqr().unwrap().sum_all().unwrap().backward().unwrap(),
        None,
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("o.safetensors");
    opt.save(&p).unwrap();
    let t = candle_core::safetensors::load(&p, &dev).unwrap();
    assert!(t.contains_key("m.w") && t.contains_key("v.w") && t.contains_key("step"));
    let mut again = AdamW::new(&vm, 0.01, 0.0).unwrap();
    again.load(&p).unwrap();
    assert_eq!(again.step, 1);
    // The next steps of both agree exactly.
    let w0 = w.to_vec1::<f32>().unwrap();
    opt.step(
        &w.sqr().unwrap().sum_all().unwrap().backward().unwrap(),
        None,
    )
    .unwrap();
    let w1 = w.to_vec1::<f32>().unwrap();
    wv.set(&Tensor::new(w0.as_slice(), &dev).unwrap()).unwrap();
    again
        .step(
            &w.sqr().unwrap().sum_all().unwrap().backward().unwrap(),
            None,
        )
        .unwrap();
    assert_eq!(w.to_vec1::<f32>().unwrap(), w1);
}

fn tiny() -> UNetConfig {
    UNetConfig {
        in_channels: 1,
        out_channels: 1,
        grid_size: 2,
        model_channels: 8,
        channel_mult: vec![1, 2],
        num_res_blocks: 1,
        attention_resolutions: vec![2],
        num_head_channels: 8,
        dropout: 0.0,
        context_dim: 4,
        transformer_depth: 1,
        ff_mult: 2,
        use_scale_shift_norm: true,
        resample: Resample::Isotropic,
        time_sinusoid_dim: 8,
        time_embed_dim: 16,
        norm_groups: 4,
        norm_eps: 1e-5,
        transformer_norm_eps: 1e-6,
        layer_norm_eps: 1e-5,
    }
}

/// The networks under the checkpoint prefix, as `weights::load` rebuilds them.
fn build() -> (VarMap, UNet3d) {
    let (vm, unet, _) = ghop::nn::build_on_varmap(&tiny_cfg(), &Device::Cpu).unwrap();
    (vm, unet)
}

fn tiny_cfg() -> GhopConfig {
    GhopConfig {
        unet: tiny(),
        vqvae: None,
        ..GhopConfig::official()
    }
}

fn data(step: usize) -> anyhow::Result<(Tensor, Tensor)> {
    let dev = Device::Cpu;
    let x0 = seeded_noise(&[4, 1, 2, 2, 2], 100 + step as u64, DType::F32, &dev)?;
    let ctx = seeded_noise(&[4, 1, 4], 500 + step as u64, DType::F32, &dev)?;
    Ok((x0.affine(0.3, 0.0)?, ctx))
}

fn weights(vm: &VarMap) -> Vec<(String, Vec<f32>)> {
    let d = vm.data().lock().unwrap();
    let mut v: Vec<_> = d
        .iter()
        .map(|(k, t)| {
            (
                k.clone(),
                t.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
            )
        })
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

#[test]
fn resume_repeats_an_uninterrupted_run() {
    let cfg = tiny_cfg();
    let schedule = Schedule::ghop();
    let uncond = Tensor::zeros((1, 4), DType::F32, &Device::Cpu).unwrap();
    let opts = TrainOptions {
        steps: 6,
        lr: LrSchedule::Cosine {
            lr: 1e-2,
            min_lr: 1e-3,
            warmup: 2,
        },
        clip: Some(10.0),
        seed: 7,
        save_every: 3,
        log_every: 2,
    };
    let dirs = tempfile::tempdir().unwrap();
    let init = dirs.path().join("init.safetensors");
    let (vm, _) = build();
    vm.save(&init).unwrap();

    // Uninterrupted.
    let (mut vm_a, unet_a) = build();
    vm_a.load(&init).unwrap();
    let mut opt = AdamW::new(&vm_a, 0.0, 0.01).unwrap();
    let ck_a = Checkpoint::new(dirs.path().join("a"));
    let mut seen = Vec::new();
    let la = train_loop(
        &unet_a,
        &mut vm_a,
        &cfg,
        &mut opt,
        &schedule,
        &uncond,
        &opts,
        Some(&ck_a),
        data,
        |s| seen.push(s.step),
    )
    .unwrap();
    assert_eq!(seen, (0..6).collect::<Vec<_>>());
    assert_eq!(la.len(), 6);

    // Interrupted at step 4 (after the checkpoint at 3), then resumed in a fresh
    // process-like state: new random networks, new optimiser.
    let ck_b = Checkpoint::new(dirs.path().join("b"));
    let (mut vm_b, unet_b) = build();
    vm_b.load(&init).unwrap();
    let mut opt = AdamW::new(&vm_b, 0.0, 0.01).unwrap();
    let crash = |s: usize| {
        if s == 4 {
            anyhow::bail!("interrupted")
        }
        data(s)
    };
    let r = train_loop(
        &unet_b,
        &mut vm_b,
        &cfg,
        &mut opt,
        &schedule,
        &uncond,
        &opts,
        Some(&ck_b),
        crash,
        |_| {},
    );
    assert!(r.is_err());
    assert_eq!(ck_b.saved_step().unwrap(), Some(3));
    let (mut vm_c, unet_c) = build();
    let mut opt = AdamW::new(&vm_c, 0.0, 0.01).unwrap();
    let lc = train_loop(
        &unet_c,
        &mut vm_c,
        &cfg,
        &mut opt,
        &schedule,
        &uncond,
        &opts,
        Some(&ck_b),
        data,
        |_| {},
    )
    .unwrap();
    assert_eq!(lc, la[3..].to_vec(), "resumed losses");
    assert_eq!(opt.step, 6);
    assert_eq!(weights(&vm_c), weights(&vm_a), "final weights");
    assert_eq!(ck_b.losses().unwrap(), ck_a.losses().unwrap(), "loss.csv");
    let rows = ck_a.losses().unwrap();
    assert_eq!(
        rows.iter().map(|r| r.0).collect::<Vec<_>>(),
        (0..6).collect::<Vec<_>>()
    );
    for (r, l) in rows.iter().zip(&la) {
        assert_eq!(r.1, *l);
    }
    // The saved weights load as ordinary graspbench weights.
    let (c, vm_l, _, _) = ghop::weights::load(&ck_a.weights_path(), &Device::Cpu).unwrap();
    assert_eq!(c, cfg);
    assert_eq!(weights(&vm_l), weights(&vm_a));
}

#[test]
fn diffusion_loss_is_deterministic_and_noises_per_element() {
    let dev = Device::Cpu;
    let (_vm, unet) = build();
    let s = Schedule::ghop();
    let (x0, ctx) = data(0).unwrap();
    let uncond = Tensor::new(&[[0.5f32, -0.5, 0.25, 1.0]], &dev).unwrap();
    let l = |seed| {
        diffusion_loss(&unet, &s, &x0, &ctx, &uncond, seed)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap()
    };
    assert_eq!(l(3), l(3));
    assert_ne!(l(3), l(4));

    // The same loss written out element by element with `Schedule::q_sample`.
    let draw = Draw {
        t: vec![0, 998, 500, 17],
        drop: vec![false, true, true, false],
        noise_seed: 11,
    };
    let noise = seeded_noise(x0.dims(), 11, DType::F32, &dev).unwrap();
    let mut sq = 0.0f64;
    for i in 0..4 {
        let xi = x0.narrow(0, i, 1).unwrap();
        let ni = noise.narrow(0, i, 1).unwrap();
        let xt = s.q_sample(&xi, draw.t[i] as usize, &ni).unwrap();
        let c = if draw.drop[i] {
            uncond.unsqueeze(0).unwrap()
        } else {
            ctx.narrow(0, i, 1).unwrap()
        };
        let t = Tensor::new(&[draw.t[i]], &dev).unwrap();
        let e = unet.forward_t(&xt, &t, &c, true).unwrap();
        sq += (e - ni)
            .unwrap()
            .sqr()
            .unwrap()
            .sum_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap() as f64;
    }
    let want = sq / x0.elem_count() as f64;
    let got = diffusion_loss_with(&unet, &s, &x0, &ctx, &uncond, &draw)
        .unwrap()
        .to_scalar::<f32>()
        .unwrap() as f64;
    assert!(
        (got - want).abs() < 1e-5 * want.max(1e-3),
        "{got} vs {want}"
    );
}

/// 500 batches of 32: the drop count is Binomial(16000, 0.2), sd 0.0032 in rate; 4 sd
/// is 0.013. t is uniform on 0..=998: mean 499 (sd of the mean 2.3), both ends reached.
#[test]
fn text_drop_rate_and_timesteps() {
    let (mut drops, mut ts) = (0usize, Vec::new());
    for seed in 0..500 {
        let d = Draw::new(seed, 32);
        drops += d.drop.iter().filter(|&&x| x).count();
        ts.extend(d.t);
    }
    let rate = drops as f64 / 16000.0;
    assert!((rate - 0.2).abs() < 0.013, "drop rate {rate}");
    assert_eq!(*ts.iter().max().unwrap(), MAX_TRAIN_T);
    assert_eq!(*ts.iter().min().unwrap(), 0);
    let mean = ts.iter().map(|&t| t as f64).sum::<f64>() / ts.len() as f64;
    assert!((mean - 499.0).abs() < 10.0, "t mean {mean}");
    assert_eq!(Draw::new(9, 8), Draw::new(9, 8));
}

/// `ghop train --init`: a freshly seeded small network takes the shipped prior's
/// parameters, every one; weights of another configuration are refused.
#[test]
fn training_can_start_from_trained_weights() {
    let shipped = crate::common::prior();
    let cfg = GhopConfig::small();
    let (varmap, _, _) = ghop::nn::build_on_varmap(&cfg, &Device::Cpu).unwrap();
    ghop::train::reseed_parameters(&varmap, 7).unwrap();
    let differ = |a: &VarMap| {
        weights(a)
            .into_iter()
            .zip(weights(&shipped.varmap))
            .filter(|(x, y)| x != y)
            .count()
    };
    assert!(
        differ(&varmap) > 0,
        "a seeded network already equals the prior"
    );
    ghop::weights::copy_into(&varmap, &cfg, &shipped.varmap, &shipped.cfg, "shipped").unwrap();
    assert_eq!(differ(&varmap), 0);
    let (small, _) = build();
    let err = ghop::weights::copy_into(
        &small,
        &tiny_cfg(),
        &shipped.varmap,
        &shipped.cfg,
        "shipped",
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("not the one being trained"), "{err}");
}
