//! The sampler on a learned model with a known answer: a tiny `UNet3d` trained here
//! (`diffusion_loss` + `AdamW`, 800 steps of 64) on a two-component mixture in grid
//! form, then DDIM-100 with guidance 1 and 3, against the data's moments and against
//! the same sampler run on the mixture's exact epsilon (which fixes what DDIM-100
//! itself does: it shrinks the within-component spread to 0.78 s; DDIM-1000, 0.88 s).
//!
//! Data: a 1 x 2^3 grid, every value `mu_k + s n` (n iid standard), mu = +-0.5,
//! s = 0.1. Category A is always `+`; category B is `-` with probability 0.7, `+` with
//! 0.3; the categories are equally frequent, so the unconditional mixture is 0.65 `+`.
//! The grid is 2^3 and the UNet one level (8 channels) because training costs ~0.075 s a
//! step on 2 cores, mostly in candle's backward: 4^3 with two levels took 10x longer
//! a step. Parameters are redrawn from a seed (`reseed_parameters`), so the run is
//! deterministic.

use std::time::Instant;

use candle_core::{DType, Device, Result, Tensor};
use candle_nn::{VarBuilder, VarMap};
use ghop::diffusion::{ddim_sample, seeded_noise, Denoiser, Guided, Schedule};
use ghop::nn::{Resample, UNet3d, UNetConfig};
use ghop::train::{diffusion_loss, reseed_parameters, step_seed, AdamW};
use harness::rng::SplitMix64;

const S: usize = 2;
const MU: f64 = 0.5;
const SD: f64 = 0.1;
/// P(+ | A), P(+ | B).
const P_PLUS: [f64; 2] = [1.0, 0.3];
const D: usize = 4;

fn toy_config() -> UNetConfig {
    UNetConfig {
        in_channels: 1,
        out_channels: 1,
        grid_size: S,
        model_channels: 8,
        channel_mult: vec![1],
        num_res_blocks: 1,
        attention_resolutions: vec![2],
        num_head_channels: 8,
        dropout: 0.0,
        context_dim: D,
        transformer_depth: 1,
        ff_mult: 2,
        use_scale_shift_norm: true,
        resample: Resample::Isotropic,
        time_sinusoid_dim: 16,
        time_embed_dim: 64,
        norm_groups: 4,
        norm_eps: 1e-5,
        transformer_norm_eps: 1e-6,
        layer_norm_eps: 1e-5,
    }
}

/// Context of category 0 (A), 1 (B), 2 (unconditional).
fn ctx_vec(c: usize) -> Vec<f32> {
    let mut v = vec![0f32; D];
    v[c] = 1.0;
    v
}

/// A batch of `b` samples: categories alternate, signs drawn per sample.
fn batch(b: usize, seed: u64, dev: &Device) -> Result<(Tensor, Tensor)> {
    let mut r = SplitMix64(seed);
    let (mut means, mut ctx) = (Vec::new(), Vec::new());
    for i in 0..b {
        let c = i % 2;
        let plus = r.next_f64() < P_PLUS[c];
        means.push(if plus { MU } else { -MU } as f32);
        ctx.extend(ctx_vec(c));
    }
    let mean = Tensor::from_vec(means, (b, 1, 1, 1, 1), dev)?;
    let noise = seeded_noise(&[b, 1, S, S, S], r.next_u64(), DType::F32, dev)?;
    let x0 = (noise.affine(SD, 0.0)?.broadcast_add(&mean))?;
    Ok((x0, Tensor::from_vec(ctx, (b, 1, D), dev)?))
}

struct Net<'a>(&'a UNet3d);

impl Denoiser<Tensor> for Net<'_> {
    fn eps(&self, x: &Tensor, t: &Tensor, ctx: &Tensor) -> Result<Tensor> {
        // Detached: the parameters are `Var`s, and a tracked graph through 100 steps
        // keeps every activation alive (tens of GB).
        Ok(self.0.forward(&x.detach(), t, ctx)?.detach())
    }
}

/// The exact epsilon of the mixture (per element of the batch, the `+` weight of its
/// context): x_t | k ~ N(sqrt(a) mu_k, (a s^2 + 1 - a) I), so E[eps | x_t] is the
/// posterior-weighted sum of the components' epsilons.
struct Oracle(Vec<f64>);

impl Denoiser<Vec<f64>> for Oracle {
    fn eps(&self, x: &Tensor, t: &Tensor, w_plus: &Vec<f64>) -> Result<Tensor> {
        let a = self.0[t.to_vec1::<u32>()?[0] as usize];
        let var = a * SD * SD + 1.0 - a;
        let (b, n) = (x.dim(0)?, x.elem_count() / x.dim(0)?);
        let xs = x.flatten_from(1)?.to_dtype(DType::F64)?.to_vec2::<f64>()?;
        let mut out = Vec::with_capacity(b * n);
        for (row, &wp) in xs.iter().zip(w_plus) {
            let ll = |m: f64| -> f64 {
                row.iter().map(|v| (v - a.sqrt() * m).powi(2)).sum::<f64>() / (-2.0 * var)
            };
            let (lp, lm) = (
                ll(MU) + wp.max(1e-300).ln(),
                ll(-MU) + (1.0 - wp).max(1e-300).ln(),
            );
            let rp = 1.0 / (1.0 + (lm - lp).exp());
            let m = rp * MU - (1.0 - rp) * MU;
            out.extend(
                row.iter()
                    .map(|v| (1.0 - a).sqrt() * (v - a.sqrt() * m) / var),
            );
        }
        Tensor::from_vec(out, x.dims(), x.device())?.to_dtype(x.dtype())
    }
}

/// Per sample: its grid mean and the variance of its values about it.
fn per_sample(x: &Tensor) -> Vec<(f64, f64)> {
    let v = x.flatten_from(1).unwrap().to_dtype(DType::F64).unwrap();
    v.to_vec2::<f64>()
        .unwrap()
        .iter()
        .map(|r| {
            let n = r.len() as f64;
            let m = r.iter().sum::<f64>() / n;
            (
                m,
                r.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0),
            )
        })
        .collect()
}

/// Sample moments: the `+` proportion (grid mean > 0), per component the mean of the
/// grid means with its standard error, and the within-sample spread
/// sqrt(mean of per-sample variances), an estimate of s with 7 n degrees of freedom.
#[derive(Debug)]
struct Moments {
    plus: f64,
    mean_plus: (f64, f64),
    mean_minus: (f64, f64),
    spread: f64,
}

fn moments(x: &Tensor) -> Moments {
    let p = per_sample(x);
    let mean_se = |v: Vec<f64>| {
        let n = v.len() as f64;
        let m = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
        (m, (var / n).sqrt())
    };
    let plus: Vec<f64> = p.iter().filter(|s| s.0 > 0.0).map(|s| s.0).collect();
    let minus: Vec<f64> = p.iter().filter(|s| s.0 <= 0.0).map(|s| s.0).collect();
    Moments {
        plus: plus.len() as f64 / p.len() as f64,
        mean_plus: mean_se(plus),
        mean_minus: mean_se(minus),
        spread: (p.iter().map(|s| s.1).sum::<f64>() / p.len() as f64).sqrt(),
    }
}

/// 4 binomial standard deviations of a proportion `p` from `n` samples.
fn tol(p: f64, n: usize) -> f64 {
    4.0 * (p * (1.0 - p) / n as f64).sqrt()
}

#[test]
fn learned_model_samples_reproduce_the_mixture() {
    let dev = Device::Cpu;
    let t0 = Instant::now();
    let varmap = VarMap::new();
    let unet = UNet3d::new(
        &toy_config(),
        VarBuilder::from_varmap(&varmap, DType::F32, &dev),
    )
    .unwrap();
    reseed_parameters(&varmap, 3).unwrap();
    let schedule = Schedule::ghop();
    let uncond = Tensor::from_vec(ctx_vec(2), (1, D), &dev).unwrap();
    let (steps, bsz) = (800, 64);
    let peak = 5e-3;
    let mut opt = AdamW::new(&varmap, peak, 0.0).unwrap();
    let mut avg = 0.0;
    for step in 0..steps {
        let lr = peak * 0.5 * (1.0 + (std::f64::consts::PI * step as f64 / steps as f64).cos());
        opt.set_lr(lr.max(1e-4));
        let (x0, ctx) = batch(bsz, step_seed(1, step), &dev).unwrap();
        let loss =
            diffusion_loss(&unet, &schedule, &x0, &ctx, &uncond, step_seed(2, step)).unwrap();
        opt.step(&loss.backward().unwrap(), Some(1.0)).unwrap();
        avg = 0.98 * avg + 0.02 * loss.to_scalar::<f32>().unwrap() as f64;
        if step % 100 == 0 {
            eprintln!(
                "step {step} loss {avg:.4} {:.1}s",
                t0.elapsed().as_secs_f64()
            );
        }
    }
    let t_train = t0.elapsed().as_secs_f64();

    let r = schedule.respaced(100);
    let n = 200;
    let cats: Vec<usize> = (0..3 * n).map(|i| i / n).collect();
    let ctx: Vec<f32> = cats.iter().flat_map(|&c| ctx_vec(c)).collect();
    let ctx = Tensor::from_vec(ctx, (3 * n, 1, D), &dev).unwrap();
    // The same starting noise for the three conditions.
    let z1 = seeded_noise(&[n, 1, S, S, S], 99, DType::F32, &dev).unwrap();
    let z = Tensor::cat(&[&z1, &z1, &z1], 0).unwrap();
    let x = ddim_sample(&Net(&unet), &r, z.clone(), &ctx, &ctx, 1.0, &Guided::All).unwrap();
    let oracle = Oracle(schedule.alphas_cumprod.clone());
    let wp = |c: usize| {
        if c == 2 {
            0.5 * (P_PLUS[0] + P_PLUS[1])
        } else {
            P_PLUS[c]
        }
    };
    let w: Vec<f64> = cats.iter().map(|&c| wp(c)).collect();
    let xo = ddim_sample(
        &oracle,
        &r,
        z.to_dtype(DType::F64).unwrap(),
        &w,
        &w,
        1.0,
        &Guided::All,
    )
    .unwrap();
    let mut m = Vec::new();
    for c in 0..3 {
        let (mc, mo) = (
            moments(&x.narrow(0, c * n, n).unwrap()),
            moments(&xo.narrow(0, c * n, n).unwrap()),
        );
        eprintln!("condition {c}: model {mc:?}\n             exact {mo:?}");
        m.push((mc, mo));
    }
    let zb = z.narrow(0, n, n).unwrap();
    let cb = ctx.narrow(0, n, n).unwrap();
    let cu = ctx.narrow(0, 2 * n, n).unwrap();
    let xg = ddim_sample(&Net(&unet), &r, zb.clone(), &cb, &cu, 3.0, &Guided::All).unwrap();
    let xog = ddim_sample(
        &oracle,
        &r,
        zb.to_dtype(DType::F64).unwrap(),
        &vec![wp(1); n],
        &vec![wp(2); n],
        3.0,
        &Guided::All,
    )
    .unwrap();
    let (g, go) = (moments(&xg), moments(&xog));
    eprintln!("guided 3 toward B: model {g:?}\n                   exact {go:?}");
    eprintln!(
        "train {t_train:.1}s total {:.1}s",
        t0.elapsed().as_secs_f64()
    );

    // Guidance 1: mixture proportions within 4 binomial sd of the data's.
    for (c, (mc, _)) in m.iter().enumerate() {
        let p = wp(c);
        assert!(
            (mc.plus - p).abs() <= tol(p, n).max(2.0 / n as f64),
            "condition {c}: + {} vs {p}",
            mc.plus
        );
        // Component means within 4 standard errors (+ 0.005 of model error) of +-0.5.
        for (mean, want) in [(mc.mean_plus, MU), (mc.mean_minus, -MU)] {
            if mean.0.is_finite() {
                assert!(
                    (mean.0 - want).abs() <= 4.0 * mean.1 + 0.005,
                    "condition {c}: {mean:?} vs {want}"
                );
            }
        }
        // The spread: between what DDIM-100 makes of the exact epsilon (0.78 s here; the
        // estimate has 1400 degrees of freedom, relative se 1.9%, hence 0.92) and s.
        assert!(
            mc.spread >= 0.92 * m[c].1.spread && mc.spread <= SD,
            "condition {c}: spread {}",
            mc.spread
        );
    }
    // Guidance 3 toward B sharpens its majority component: exact DDIM-100 gives 0.035
    // `+` on this noise (0.034 over 4000 draws; the tilted density p(x|B)^3 p(x)^-2,
    // 0.022); the learned model must at least be clearly below the conditional 0.3.
    assert!(g.plus < wp(1) - tol(wp(1), n), "guided + {}", g.plus);
    // Within a component guidance changes nothing (cond and uncond agree there): same band.
    assert!(
        g.spread >= 0.92 * go.spread && g.spread <= SD,
        "guided spread {}",
        g.spread
    );
    assert!(
        g.mean_minus.0 <= -MU + 4.0 * g.mean_minus.1,
        "guided mean {:?}",
        g.mean_minus
    );
}
