//! Our safetensors weights: saved and loaded back, the networks compute the same.

use candle_core::{DType, Device, Tensor};
use ghop::nn::build_on_varmap;
use ghop::nn::config::GhopConfig;

use crate::common;
use common::write_ckpt;

#[test]
fn saved_weights_load_into_the_same_networks() {
    let dev = Device::Cpu;
    let cfg = GhopConfig::small();
    let (varmap, unet, _) = build_on_varmap(&cfg, &dev).unwrap();
    // Random values everywhere (a fresh UNet's zero-initialised output layers would make
    // any two networks agree).
    for var in varmap.all_vars() {
        var.set(&Tensor::randn(0f32, 0.05, var.shape(), &dev).unwrap())
            .unwrap();
    }
    let x = Tensor::randn(0f32, 1.0, (1, cfg.unet.in_channels, 16, 16, 16), &dev).unwrap();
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
    assert_eq!(max_abs(&(y - y2).unwrap()), 0.0);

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

/// The same random weights written as an official-layout checkpoint and as our
/// safetensors give the same network outputs; the text tower's entries are handed back
/// and others reported as ignored; a checkpoint missing a parameter is refused naming it.
#[test]
fn official_checkpoint_layout_loads_like_safetensors() {
    let dev = Device::Cpu;
    let cfg = GhopConfig::small();
    let (varmap, _, _) = build_on_varmap(&cfg, &dev).unwrap();
    let values: std::collections::HashMap<String, Tensor> = varmap
        .data()
        .lock()
        .unwrap()
        .iter()
        .map(|(name, var)| {
            let t = Tensor::randn(0f32, 0.05, var.shape(), &dev).unwrap();
            var.set(&t).unwrap();
            (name.clone(), t)
        })
        .collect();
    let mut tensors = common::ckpt_entries(&values);
    tensors.push((
        "glide_model.text_cond_model.transformer.weight".into(),
        vec![2, 2],
        vec![1.0; 4],
    ));
    tensors.push(("glide_model.betas".into(), vec![3], vec![0.5; 3]));
    let dir = tempfile::tempdir().unwrap();
    let (ckpt, st) = (
        dir.path().join("last.ckpt"),
        dir.path().join("w.safetensors"),
    );
    write_ckpt(&ckpt, &tensors);
    ghop::weights::save(&varmap, &cfg, &st).unwrap();

    let (_, unet_a, _, report) = ghop::weights::load_ckpt(&ckpt, &cfg, &dev).unwrap();
    assert_eq!(report.loaded, tensors.len() - 2);
    assert_eq!(report.ignored, vec!["glide_model.betas".to_string()]);
    let text: Vec<&String> = report.text_tower.keys().collect();
    assert_eq!(text, vec!["glide_model.text_cond_model.transformer.weight"]);
    let (_, _, unet_b, _) = ghop::weights::load(&st, &dev).unwrap();
    let x = Tensor::randn(0f32, 1.0, (1, cfg.unet.in_channels, 16, 16, 16), &dev).unwrap();
    let t = Tensor::new(&[500u32], &dev).unwrap();
    let ctx = Tensor::randn(0f32, 1.0, (1, 1, cfg.unet.context_dim), &dev).unwrap();
    let (ya, yb) = (
        unet_a.forward(&x, &t, &ctx).unwrap(),
        unet_b.forward(&x, &t, &ctx).unwrap(),
    );
    assert_eq!(max_abs(&(&ya - &yb).unwrap()), 0.0);
    assert!(max_abs(&yb) > 0.0);

    // Drop one parameter: refused, naming it.
    let dropped = tensors[0].0.clone();
    write_ckpt(&ckpt, &tensors[1..]);
    let err = ghop::weights::load_ckpt(&ckpt, &cfg, &dev).err().unwrap();
    assert!(format!("{err:#}").contains(&dropped), "{err:#}");
}

/// The largest absolute value of a tensor.
fn max_abs(t: &Tensor) -> f64 {
    t.abs()
        .unwrap()
        .max_all()
        .unwrap()
        .to_dtype(DType::F64)
        .unwrap()
        .to_scalar::<f64>()
        .unwrap()
}

#[test]
fn a_checkpoint_tensor_larger_than_its_storage_is_refused_before_reading() {
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("last.ckpt");
    // A 1e12-element shape over a storage of 4 floats.
    write_ckpt(
        &ckpt,
        &[(
            "ae.model.w".into(),
            vec![1_000_000, 1_000_000],
            vec![0.0; 4],
        )],
    );
    let err = ghop::weights::read_ckpt(&ckpt).err().unwrap().to_string();
    assert!(
        err.contains("tensor `ae.model.w` of shape [1000000, 1000000] needs 4000000000000 bytes of storage `archive/data/0`, which has 16"),
        "{err}"
    );
}
