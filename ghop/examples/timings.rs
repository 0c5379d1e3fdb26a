//! Forward (and training step) times of the G-HOP UNet presets on this machine:
//! `cargo run --release -p ghop --example timings -- [small|official|PATH.json] [batch]`.

use std::time::Instant;

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use ghop::nn::{GhopConfig, UNet3d};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map(String::as_str).unwrap_or("small");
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
