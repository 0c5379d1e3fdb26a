//! Our safetensors weights: saved and loaded back, the networks compute the same.

use candle_core::{DType, Device, Tensor};
use ghop::nn::build_on_varmap;
use ghop::nn::config::GhopConfig;

#[test]
fn saved_weights_load_into_the_same_networks() {
    let dev = Device::Cpu;
    let mut cfg = GhopConfig::small();
    cfg.vqvae = None;
    let (varmap, unet, _) = build_on_varmap(&cfg, &dev).unwrap();
    // Random values everywhere (a fresh UNet's zero-initialised output layers would make
    // any two networks agree).
    for var in varmap.all_vars() {
        var.set(&Tensor::randn(0f32, 0.05, var.shape(), &dev).unwrap())
            .unwrap();
    }
    let x = Tensor::randn(0f32, 1.0, (1, 23, 16, 16, 16), &dev).unwrap();
    let t = Tensor::new(&[250u32], &dev).unwrap();
    let ctx = Tensor::randn(0f32, 1.0, (1, 1, cfg.unet.context_dim), &dev).unwrap();
    let y = unet.forward(&x, &t, &ctx).unwrap();

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.safetensors");
    ghop::weights::save(&varmap, &cfg, &path).unwrap();
    let (cfg2, _, unet2, vq) = ghop::weights::load(&path, &dev).unwrap();
    assert!(vq.is_none());
    assert_eq!(cfg2.to_json().unwrap(), cfg.to_json().unwrap());
    let y2 = unet2.forward(&x, &t, &ctx).unwrap();
    let d = (y - y2)
        .unwrap()
        .abs()
        .unwrap()
        .max_all()
        .unwrap()
        .to_dtype(DType::F64)
        .unwrap();
    assert_eq!(d.to_scalar::<f64>().unwrap(), 0.0);

    // Weights of another shape are refused, naming the files.
    let mut other = cfg.clone();
    other.unet.model_channels *= 2;
    std::fs::write(ghop::weights::config_path(&path), other.to_json().unwrap()).unwrap();
    let err = ghop::weights::load(&path, &dev).err().unwrap();
    assert!(format!("{err:#}").contains("w.safetensors"), "{err:#}");
    // And a missing configuration says what is expected.
    std::fs::remove_file(ghop::weights::config_path(&path)).unwrap();
    let err = ghop::weights::load(&path, &dev).err().unwrap();
    assert!(format!("{err:#}").contains("config.json"), "{err:#}");
}
