//! Forward (and training step) times of the G-HOP UNet presets on this machine:
//! `cargo run --release -p ghop --example timings -- [small|official|PATH.json] [batch]`;
//! `-- sds` times the parts of one SDS iteration with the shipped prior on a sphere;
//! `-- conv` the inference paths of a 3^3 convolution; `-- guided` the shipped prior's
//! guided (batch-2) pass.

use std::time::Instant;

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use ghop::nn::{GhopConfig, UNet3d};

fn main() -> anyhow::Result<()> {
    // As the binary's `keep_freed_memory` (src/main.rs): mimalloc keeps what it frees,
    // unless MIMALLOC_PURGE_DELAY says otherwise.
    if std::env::var_os("MIMALLOC_PURGE_DELAY").is_none() {
        // SAFETY: sets one of mimalloc's process-wide options (15: purge_delay).
        unsafe { libmimalloc_sys::mi_option_set(15, -1) }
    }
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map(String::as_str).unwrap_or("small");
    if name == "sds" {
        return sds_parts();
    }
    if name == "conv" {
        return conv_paths();
    }
    if name == "guided" {
        return guided_pass();
    }
    let batch: usize = args.get(2).map(|b| b.parse()).transpose()?.unwrap_or(1);
    let cfg = match name {
        "small" => GhopConfig::small(),
        "official" => GhopConfig::official(),
        path => GhopConfig::from_json(&std::fs::read_to_string(path)?)?,
    };
    let dev = Device::Cpu;
    let varmap = VarMap::new();
    let unet = UNet3d::new(
        &cfg.unet,
        VarBuilder::from_varmap(&varmap, DType::F32, &dev),
    )?;
    let s = cfg.unet.grid_size;
    let x = Tensor::randn(0f32, 1.0, (batch, cfg.unet.in_channels, s, s, s), &dev)?;
    let t = Tensor::full(500u32, batch, &dev)?;
    let ctx = Tensor::randn(0f32, 1.0, (batch, 1, cfg.unet.context_dim), &dev)?;
    unet.forward(&x, &t, &ctx)?; // warm-up
    let n = 3;
    let t0 = Instant::now();
    for _ in 0..n {
        unet.forward(&x, &t, &ctx)?;
    }
    let fwd = t0.elapsed().as_secs_f64() / n as f64;
    let t0 = Instant::now();
    for _ in 0..n {
        let y = unet.forward_t(&x, &t, &ctx, true)?;
        y.sqr()?.mean_all()?.backward()?;
    }
    let step = t0.elapsed().as_secs_f64() / n as f64;
    let params: usize = varmap.all_vars().iter().map(|v| v.elem_count()).sum();
    println!(
        "{name}: {params} UNet parameters, batch {batch}: forward {:.1} ms, forward+backward {:.1} ms ({} threads)",
        fwd * 1e3,
        step * 1e3,
        candle_core::utils::get_num_threads()
    );
    Ok(())
}

/// One SDS iteration of the shipped prior, part by part: the grid build (64^3 resample,
/// pooling, hand field) forward, the guided UNet pass (conditional + unconditional),
/// and the backward through the grid build.
fn sds_parts() -> anyhow::Result<()> {
    use candle_core::Var;
    let dev = Device::Cpu;
    let prior = ghop::prior::Prior::shipped(&dev)?;
    let mesh = harness::primitives::icosphere(0.04, 3);
    let (sdf_u, norm) = ghop::grid::object_sdf_tensor(&mesh, ghop::grid::SDF_RES, &dev)?;
    let rot = Var::from_tensor(&Tensor::new(&[[1f32, 0., 0., 0., 1., 0.]], &dev)?)?;
    let theta = Var::from_tensor(&prior.hand.mean_pose().unsqueeze(0)?)?;
    let cond = prior.context(&["an image of a hand grasping a ball".to_string()])?;
    let uncond = prior.context(&[String::new()])?;
    let first = prior.first_stage();
    let n = 20;
    let (mut build, mut unet, mut back) = (0.0, 0.0, 0.0);
    for _ in 0..=n {
        let t0 = Instant::now();
        let r = ghop::hand::rotation_6d(rot.as_tensor())?;
        let t = Tensor::new(&[[[0.0f32], [0.0], [0.0]]], &dev)?;
        let top = Tensor::cat(&[&r, &t], 2)?;
        let m = Tensor::cat(&[&top, &Tensor::new(&[[[0f32, 0., 0., 1.]]], &dev)?], 1)?;
        let x = ghop::interaction::build(
            &prior.cfg,
            &first,
            &prior.hand,
            &sdf_u,
            &norm,
            &m,
            theta.as_tensor(),
        )?;
        let t1 = Instant::now();
        let eps = prior.guided_eps_at(
            &x.detach(),
            50,
            &cond,
            &uncond,
            4.0,
            &ghop::diffusion::Guided::All,
        )?;
        let t2 = Instant::now();
        let loss = (&x - eps)?.sqr()?.mean_all()?;
        let _grads = loss.backward()?;
        let t3 = Instant::now();
        build += (t1 - t0).as_secs_f64();
        unet += (t2 - t1).as_secs_f64();
        back += (t3 - t2).as_secs_f64();
    }
    let k = 1e3 / (n + 1) as f64;
    println!(
        "one SDS iteration (shipped prior, {} threads): grid build {:.1} ms, guided UNet {:.1} ms, backward {:.1} ms",
        candle_core::utils::get_num_threads(),
        build * k,
        unet * k,
        back * k
    );
    Ok(())
}

/// The shipped (frozen) prior's guided pass, as SDS runs it: conditional and
/// unconditional in one batch of 2, 20 times.
fn guided_pass() -> anyhow::Result<()> {
    let dev = Device::Cpu;
    let prior = ghop::prior::Prior::shipped(&dev)?;
    let cond = prior.context(&["an image of a hand grasping a ball".to_string()])?;
    let uncond = prior.context(&[String::new()])?;
    let s = prior.cfg.unet.grid_size;
    let x = Tensor::randn(0f32, 1.0, (1, prior.cfg.unet.in_channels, s, s, s), &dev)?;
    let all = ghop::diffusion::Guided::All;
    prior.guided_eps_at(&x, 50, &cond, &uncond, 4.0, &all)?;
    let n = 20;
    let t0 = Instant::now();
    for _ in 0..n {
        prior.guided_eps_at(&x, 50, &cond, &uncond, 4.0, &all)?;
    }
    println!(
        "guided pass of the shipped prior (batch 2, {} threads): {:.1} ms",
        candle_core::utils::get_num_threads(),
        t0.elapsed().as_secs_f64() * 1e3 / n as f64
    );
    for b in [1usize, 5] {
        let xb = x.repeat((b, 1, 1, 1, 1))?;
        let t = Tensor::full(500u32, b, &dev)?;
        let c = cond.repeat((b, 1, 1))?;
        prior.unet.forward(&xb, &t, &c)?;
        let t0 = Instant::now();
        for _ in 0..n {
            prior.unet.forward(&xb, &t, &c)?;
        }
        println!(
            "  conditional pass, batch {b}: {:.1} ms per sample",
            t0.elapsed().as_secs_f64() * 1e3 / (n * b) as f64
        );
    }
    Ok(())
}

/// Inference forward of a 3^3 convolution by each path, at the small UNet's sizes.
fn conv_paths() -> anyhow::Result<()> {
    use ghop::ops::conv3d::{conv3d_direct, conv3d_im2col, conv3d_slices};
    use ghop::ops::Conv3dConfig;
    let dev = Device::Cpu;
    for (c, s) in [(16usize, 16usize), (32, 16), (32, 8), (64, 64)] {
        let x = Tensor::randn(0f32, 1.0, (2, c, s, s, s), &dev)?;
        let w = Tensor::randn(0f32, 0.1, (c, c, 3, 3, 3), &dev)?;
        let cfg = Conv3dConfig::uniform(1, 1);
        let reps = if s >= 64 { 1 } else { 10 };
        let mut line = format!("C {c}, {s}^3, batch 2:");
        type Conv =
            fn(&Tensor, &Tensor, Option<&Tensor>, Conv3dConfig) -> candle_core::Result<Tensor>;
        let paths: [(&str, Conv); 3] = [
            ("direct", conv3d_direct),
            ("im2col", conv3d_im2col),
            ("slices", conv3d_slices),
        ];
        for (name, f) in paths {
            f(&x, &w, None, cfg)?;
            let t0 = Instant::now();
            for _ in 0..reps {
                f(&x, &w, None, cfg)?;
            }
            line += &format!(
                " {name} {:.1} ms",
                t0.elapsed().as_secs_f64() * 1e3 / reps as f64
            );
        }
        println!("{line}");
    }
    Ok(())
}
