//! Training the G-HOP denoiser: the epsilon-prediction loss with classifier-free
//! guidance dropout (`diffusion_loss`), an AdamW whose state can be saved and resumed
//! (`AdamW`; candle's keeps its moments private), checkpoints in a folder
//! (`Checkpoint`) and a small generic loop (`train_loop`). See `shared/GHOP.md`,
//! "Diffusion": t in 0..=998, AdamW lr 1e-4 wd 0.01, grad clip 10, text drop p = 0.2.
//!
//! Every random draw of a step is a function of (run seed, step), so a resumed run
//! repeats the losses of an uninterrupted one (with dropout 0: candle's dropout masks
//! come from an unseeded generator).

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use candle_core::backprop::GradStore;
use candle_core::{DType, Result, Tensor, Var};
use candle_nn::VarMap;

use crate::diffusion::{seeded_noise, Schedule};
use crate::nn::{GhopConfig, UNet3d};

/// Largest training timestep drawn (GHOP.md: "t in 0..998").
pub const MAX_TRAIN_T: u32 = 998;
/// Probability that an element's text is replaced by the unconditional embedding.
pub const TEXT_DROP: f64 = 0.2;
/// Gradient clipping norm of G-HOP.
pub const GRAD_CLIP: f64 = 10.0;

/// The generator of every draw here (t, text drop, noise seeds), as elsewhere in graspbench.
use harness::rng::SplitMix64;

/// The seed of step `step` of a run seeded `seed`: independent of how the run was
/// split into sessions, so resuming repeats the same draws.
pub fn step_seed(seed: u64, step: usize) -> u64 {
    SplitMix64(seed ^ (step as u64).wrapping_mul(0xD1B5_4A32_D192_ED03)).next_u64()
}

/// Redraws the randomly initialised parameters of `varmap` from `seed`, so that a run
/// starts the same every time (candle cannot seed its CPU generator, so a fresh
/// `VarMap` differs per process). Constant parameters (zero-initialised output convs,
/// norm scales and shifts) are kept; other weights of rank >= 2 become
/// N(0, 2 / fan_in) (fan_in: the product of all but the first dimension, kaiming's
/// variance); other rank-1 parameters (the biases) become 0.
pub fn reseed_parameters(varmap: &VarMap, seed: u64) -> Result<()> {
    let data = varmap.data().lock().expect("VarMap lock");
    let mut names: Vec<&String> = data.keys().collect();
    names.sort();
    for (i, name) in names.into_iter().enumerate() {
        let v = &data[name];
        let flat = v.flatten_all()?;
        let (lo, hi) = (
            flat.min(0)?.to_dtype(DType::F64)?.to_scalar::<f64>()?,
            flat.max(0)?.to_dtype(DType::F64)?.to_scalar::<f64>()?,
        );
        if lo == hi {
            continue;
        }
        let new = if v.rank() >= 2 {
            let fan_in: usize = v.dims()[1..].iter().product();
            seeded_noise(v.dims(), step_seed(seed, i), v.dtype(), v.device())?
                .affine((2.0 / fan_in as f64).sqrt(), 0.0)?
        } else {
            v.zeros_like()?
        };
        v.set(&new)?;
    }
    Ok(())
}

/// The random choices of one loss evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct Draw {
    /// Timestep per element, uniform in `0..=MAX_TRAIN_T`.
    pub t: Vec<u32>,
    /// Whether the element's context is replaced by the unconditional one.
    pub drop: Vec<bool>,
    /// Seed of the epsilon noise (`diffusion::seeded_noise`).
    pub noise_seed: u64,
}

impl Draw {
    /// The draws `diffusion_loss` makes for a batch of `batch` at `seed`.
    pub fn new(seed: u64, batch: usize) -> Draw {
        let mut r = SplitMix64(seed);
        let t = (0..batch)
            .map(|_| r.below(MAX_TRAIN_T as usize + 1) as u32)
            .collect();
        let drop = (0..batch).map(|_| r.next_f64() < TEXT_DROP).collect();
        Draw {
            t,
            drop,
            noise_seed: r.next_u64(),
        }
    }
}

/// The training loss at `rng_seed`: see [`diffusion_loss_with`] and [`Draw::new`].
pub fn diffusion_loss(
    unet: &UNet3d,
    schedule: &Schedule,
    x0: &Tensor,
    context: &Tensor,
    uncond: &Tensor,
    rng_seed: u64,
) -> Result<Tensor> {
    diffusion_loss_with(
        unet,
        schedule,
        x0,
        context,
        uncond,
        &Draw::new(rng_seed, x0.dim(0)?),
    )
}

/// Uniform MSE between the noise and the network's epsilon prediction (training mode)
/// at x_t = sqrt(abar_t) x0 + sqrt(1 - abar_t) noise, each element at its own t (so the
/// coefficients are `[B, 1, ...]` tensors, unlike `Schedule::q_sample`), with its
/// context `[B, M, D]` (or `[B, D]`) replaced by `uncond` (one element's context:
/// `[M, D]`, `[1, M, D]`, ...) where `draw.drop`.
pub fn diffusion_loss_with(
    unet: &UNet3d,
    schedule: &Schedule,
    x0: &Tensor,
    context: &Tensor,
    uncond: &Tensor,
    draw: &Draw,
) -> Result<Tensor> {
    let (b, dev, dt) = (x0.dim(0)?, x0.device(), x0.dtype());
    if draw.t.len() != b || context.dim(0)? != b {
        candle_core::bail!(
            "diffusion_loss: batch {b}, draws {}, contexts {}",
            draw.t.len(),
            context.dim(0)?
        );
    }
    let mut coef_shape = vec![b];
    coef_shape.resize(x0.rank(), 1);
    let coef = |f: &dyn Fn(f64) -> f64| -> Result<Tensor> {
        let v: Vec<f64> = draw
            .t
            .iter()
            .map(|&t| f(schedule.alphas_cumprod[t as usize]))
            .collect();
        Tensor::from_vec(v, coef_shape.as_slice(), dev)?.to_dtype(dt)
    };
    let noise = seeded_noise(x0.dims(), draw.noise_seed, dt, dev)?;
    let x_t = (x0.broadcast_mul(&coef(&|a| a.sqrt())?)?
        + noise.broadcast_mul(&coef(&|a| (1.0 - a).sqrt())?)?)?;

    let mut one = context.dims().to_vec();
    one[0] = 1;
    let u = uncond.reshape(one.as_slice())?.to_dtype(context.dtype())?;
    let mut mask_shape = vec![b];
    mask_shape.resize(context.rank(), 1);
    let m: Vec<f32> = draw.drop.iter().map(|&d| d as u8 as f32).collect();
    let m = Tensor::from_vec(m, mask_shape.as_slice(), dev)?.to_dtype(context.dtype())?;
    // 0/1 weights: each element gets exactly its context or exactly `uncond`.
    let ctx = (context.broadcast_mul(&m.affine(-1.0, 1.0)?)? + u.broadcast_mul(&m)?)?;

    let t = Tensor::from_vec(draw.t.clone(), b, dev)?;
    let eps = unet.forward_t(&x_t, &t, &ctx, true)?;
    (eps - noise)?.sqr()?.mean_all()
}

/// AdamW with torch's semantics (decoupled weight decay `p *= 1 - lr wd`, bias-corrected
/// moments, `eps` added after the square root) over the variables of a `VarMap`, sorted
/// by name so that state files and float summation orders are reproducible.
pub struct AdamW {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    pub weight_decay: f64,
    /// Steps taken (torch's `state["step"]`, the exponent of the bias corrections).
    pub step: u64,
    vars: Vec<(String, Var)>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
}

impl AdamW {
    /// Over every variable `varmap` holds now (build the networks first); betas
    /// (0.9, 0.999), eps 1e-8.
    pub fn new(varmap: &VarMap, lr: f64, weight_decay: f64) -> Result<AdamW> {
        let mut vars: Vec<(String, Var)> = varmap
            .data()
            .lock()
            .expect("VarMap lock")
            .iter()
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        let zeros = vars
            .iter()
            .map(|(_, v)| v.zeros_like())
            .collect::<Result<Vec<_>>>()?;
        Ok(AdamW {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay,
            step: 0,
            vars,
            m: zeros.clone(),
            v: zeros,
        })
    }

    pub fn set_lr(&mut self, lr: f64) {
        self.lr = lr;
    }

    /// Names of the optimised variables, in state order.
    pub fn names(&self) -> Vec<&str> {
        self.vars.iter().map(|(k, _)| k.as_str()).collect()
    }

    /// Global L2 norm of the gradients present in `grads`.
    pub fn grad_norm(&self, grads: &GradStore) -> Result<f64> {
        let mut s = 0.0;
        for (_, var) in &self.vars {
            if let Some(g) = grads.get(var.as_tensor()) {
                s += g
                    .to_dtype(DType::F64)?
                    .sqr()?
                    .sum_all()?
                    .to_scalar::<f64>()?;
            }
        }
        Ok(s.sqrt())
    }

    /// One update. With `clip = Some(c)` the gradients are first scaled as
    /// `torch.nn.utils.clip_grad_norm_(c)`: by `min(1, c / (norm + 1e-6))`. Variables
    /// without a gradient are left alone, moments included (as torch). Returns the
    /// gradient norm before clipping.
    pub fn step(&mut self, grads: &GradStore, clip: Option<f64>) -> Result<f64> {
        let norm = self.grad_norm(grads)?;
        let scale = clip.map_or(1.0, |c| (c / (norm + 1e-6)).min(1.0));
        self.step += 1;
        let bc1 = 1.0 - self.beta1.powi(self.step as i32);
        let bc2 = 1.0 - self.beta2.powi(self.step as i32);
        for (i, (_, var)) in self.vars.iter().enumerate() {
            let Some(g) = grads.get(var.as_tensor()) else {
                continue;
            };
            let g = if scale < 1.0 {
                g.affine(scale, 0.0)?
            } else {
                g.clone()
            };
            let m = (self.m[i].affine(self.beta1, 0.0)? + g.affine(1.0 - self.beta1, 0.0)?)?;
            let v =
                (self.v[i].affine(self.beta2, 0.0)? + g.sqr()?.affine(1.0 - self.beta2, 0.0)?)?;
            let denom = v.sqrt()?.affine(1.0 / bc2.sqrt(), self.eps)?;
            let p = var
                .as_tensor()
                .affine(1.0 - self.lr * self.weight_decay, 0.0)?;
            var.set(&(p - (&m / denom)?.affine(self.lr / bc1, 0.0)?)?)?;
            self.m[i] = m;
            self.v[i] = v;
        }
        Ok(norm)
    }

    /// Writes the moments (`m.NAME`, `v.NAME`) and the step (`step`, a scalar i64) to a
    /// safetensors file.
    pub fn save(&self, path: &Path) -> Result<()> {
        let mut t = HashMap::new();
        for (i, (k, _)) in self.vars.iter().enumerate() {
            t.insert(format!("m.{k}"), self.m[i].clone());
            t.insert(format!("v.{k}"), self.v[i].clone());
        }
        t.insert(
            "step".into(),
            Tensor::new(self.step as i64, &candle_core::Device::Cpu)?,
        );
        candle_core::safetensors::save(&t, path)
    }

    /// Reads what [`AdamW::save`] wrote; every variable must be there with its shape.
    pub fn load(&mut self, path: &Path) -> Result<()> {
        let dev = self.vars.first().map(|(_, v)| v.device().clone());
        let dev = dev.unwrap_or(candle_core::Device::Cpu);
        let mut t = candle_core::safetensors::load(path, &dev)?;
        let mut take = |k: String, like: &Var| -> Result<Tensor> {
            match t.remove(&k) {
                Some(x) if x.dims() == like.dims() => x.to_dtype(like.dtype()),
                Some(x) => candle_core::bail!("{k}: shape {:?}, want {:?}", x.dims(), like.dims()),
                None => candle_core::bail!("{}: no `{k}`", path.display()),
            }
        };
        for (i, (k, var)) in self.vars.iter().enumerate() {
            self.m[i] = take(format!("m.{k}"), var)?;
            self.v[i] = take(format!("v.{k}"), var)?;
        }
        let step = t.remove("step");
        let step =
            step.ok_or_else(|| candle_core::Error::Msg(format!("{}: no `step`", path.display())))?;
        self.step = step.to_dtype(DType::I64)?.to_scalar::<i64>()? as u64;
        Ok(())
    }
}

/// Learning rate over a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LrSchedule {
    Constant(f64),
    /// Linear warm-up over `warmup` steps, then cosine from `lr` to `min_lr` at the end.
    Cosine {
        lr: f64,
        min_lr: f64,
        warmup: usize,
    },
}

impl LrSchedule {
    /// The rate of step `step` (0-based) of `total`.
    pub fn at(&self, step: usize, total: usize) -> f64 {
        match *self {
            LrSchedule::Constant(lr) => lr,
            LrSchedule::Cosine { lr, min_lr, warmup } => {
                if step < warmup {
                    return lr * (step + 1) as f64 / warmup as f64;
                }
                let span = total.saturating_sub(warmup).max(1) as f64;
                let p = ((step - warmup) as f64 / span).min(1.0);
                min_lr + 0.5 * (lr - min_lr) * (1.0 + (std::f64::consts::PI * p).cos())
            }
        }
    }
}

/// A training run's folder: `weights.safetensors` (+ `weights.config.json`, via
/// `weights::save`), `optim.safetensors`, `step.txt` (steps completed, written last so
/// it only names a complete checkpoint) and `loss.csv` (`step,loss,lr`, one row per
/// step, flushed every log interval).
#[derive(Clone, Debug)]
pub struct Checkpoint {
    pub dir: PathBuf,
}

impl Checkpoint {
    pub fn new(dir: impl Into<PathBuf>) -> Checkpoint {
        Checkpoint { dir: dir.into() }
    }

    pub fn weights_path(&self) -> PathBuf {
        self.dir.join("weights.safetensors")
    }

    pub fn loss_path(&self) -> PathBuf {
        self.dir.join("loss.csv")
    }

    /// Steps completed by the saved state, `None` if nothing was saved.
    pub fn saved_step(&self) -> anyhow::Result<Option<usize>> {
        let p = self.dir.join("step.txt");
        if !p.exists() {
            return Ok(None);
        }
        let s = std::fs::read_to_string(&p)?;
        Ok(Some(
            s.trim()
                .parse()
                .with_context(|| format!("{}: not a step", p.display()))?,
        ))
    }

    /// Saves weights, optimiser and step; each file goes through a temporary name, so
    /// an interruption leaves the previous checkpoint readable.
    pub fn save(
        &self,
        varmap: &VarMap,
        cfg: &GhopConfig,
        opt: &AdamW,
        step: usize,
    ) -> anyhow::Result<()> {
        std::fs::create_dir_all(&self.dir)?;
        let tmp = self.dir.join("tmp.weights.safetensors");
        crate::weights::save(varmap, cfg, &tmp)?;
        std::fs::rename(&tmp, self.weights_path())?;
        std::fs::rename(
            crate::weights::config_path(&tmp),
            crate::weights::config_path(&self.weights_path()),
        )?;
        let tmp = self.dir.join("tmp.optim.safetensors");
        opt.save(&tmp)?;
        std::fs::rename(&tmp, self.dir.join("optim.safetensors"))?;
        let tmp = self.dir.join("tmp.step.txt");
        std::fs::write(&tmp, format!("{step}\n"))?;
        std::fs::rename(&tmp, self.dir.join("step.txt"))?;
        Ok(())
    }

    /// Loads the saved state into `varmap` and `opt`, cuts `loss.csv` back to the saved
    /// step (later rows will be redone) and returns the steps completed.
    pub fn resume(&self, varmap: &mut VarMap, opt: &mut AdamW) -> anyhow::Result<usize> {
        let Some(step) = self.saved_step()? else {
            bail!("{}: no checkpoint to resume", self.dir.display());
        };
        varmap
            .load(self.weights_path())
            .with_context(|| format!("{}: weights do not fit", self.weights_path().display()))?;
        opt.load(&self.dir.join("optim.safetensors"))?;
        let kept: Vec<(usize, f64, f64)> =
            self.losses()?.into_iter().filter(|r| r.0 < step).collect();
        let mut text = String::from("step,loss,lr\n");
        for (s, l, lr) in kept {
            text += &format!("{s},{l:e},{lr:e}\n");
        }
        std::fs::write(self.loss_path(), text)?;
        Ok(step)
    }

    /// Appends rows to `loss.csv` (with its header when new) and flushes.
    pub fn append_losses(&self, rows: &[(usize, f64, f64)]) -> anyhow::Result<()> {
        std::fs::create_dir_all(&self.dir)?;
        let p = self.loss_path();
        let new = !p.exists();
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&p)?;
        let mut text = String::new();
        if new {
            text += "step,loss,lr\n";
        }
        for (s, l, lr) in rows {
            // `{:e}` prints the shortest text that parses back to the same f64.
            text += &format!("{s},{l:e},{lr:e}\n");
        }
        f.write_all(text.as_bytes())?;
        f.sync_data()?;
        Ok(())
    }

    /// The rows of `loss.csv` (`step`, `loss`, `lr`); empty if there is none.
    pub fn losses(&self) -> anyhow::Result<Vec<(usize, f64, f64)>> {
        let p = self.loss_path();
        if !p.exists() {
            return Ok(Vec::new());
        }
        let mut out = Vec::new();
        for line in std::fs::read_to_string(&p)?.lines().skip(1) {
            let f: Vec<&str> = line.split(',').collect();
            if f.len() != 3 {
                continue; // a row cut by an interruption
            }
            out.push((f[0].parse()?, f[1].parse()?, f[2].parse()?));
        }
        Ok(out)
    }
}

/// What a [`train_loop`] runs.
#[derive(Clone, Debug)]
pub struct TrainOptions {
    /// Total steps of the run (a resumed run stops at the same total).
    pub steps: usize,
    pub lr: LrSchedule,
    /// Gradient clipping norm (G-HOP: 10).
    pub clip: Option<f64>,
    /// Run seed; step `s` draws with `step_seed(seed, s)`.
    pub seed: u64,
    /// Checkpoint every this many steps (and at the end); 0: only at the end.
    pub save_every: usize,
    /// Flush `loss.csv` every this many steps.
    pub log_every: usize,
}

/// One step's outcome, for the progress callback.
#[derive(Clone, Copy, Debug)]
pub struct StepInfo {
    pub step: usize,
    pub loss: f64,
    pub lr: f64,
    pub grad_norm: f64,
}

/// Trains `unet` (whose parameters are `varmap`'s, optimised by `opt`) for
/// `opts.steps` steps, resuming from `ckpt` when it holds a checkpoint. `data(step)`
/// gives the batch of a step (`x0` `[B, C, S, S, S]`, context `[B, M, D]`), a function
/// of the step so that resumed runs see the same data; `progress` sees every step.
/// Returns the losses of the steps run here.
#[allow(clippy::too_many_arguments)]
pub fn train_loop<D, P>(
    unet: &UNet3d,
    varmap: &mut VarMap,
    cfg: &GhopConfig,
    opt: &mut AdamW,
    schedule: &Schedule,
    uncond: &Tensor,
    opts: &TrainOptions,
    ckpt: Option<&Checkpoint>,
    mut data: D,
    mut progress: P,
) -> anyhow::Result<Vec<f64>>
where
    D: FnMut(usize) -> anyhow::Result<(Tensor, Tensor)>,
    P: FnMut(&StepInfo),
{
    let start = match ckpt {
        Some(c) if c.saved_step()?.is_some() => c.resume(varmap, opt)?,
        _ => 0,
    };
    let (mut losses, mut pending) = (Vec::new(), Vec::new());
    for step in start..opts.steps {
        let lr = opts.lr.at(step, opts.steps);
        opt.set_lr(lr);
        let (x0, ctx) = data(step)?;
        let loss = diffusion_loss(
            unet,
            schedule,
            &x0,
            &ctx,
            uncond,
            step_seed(opts.seed, step),
        )?;
        let grad_norm = opt.step(&loss.backward()?, opts.clip)?;
        let loss = loss.to_dtype(DType::F64)?.to_scalar::<f64>()?;
        losses.push(loss);
        pending.push((step, loss, lr));
        progress(&StepInfo {
            step,
            loss,
            lr,
            grad_norm,
        });
        let done = step + 1;
        let save = done == opts.steps || (opts.save_every > 0 && done % opts.save_every == 0);
        if let Some(c) = ckpt {
            if save || done % opts.log_every.max(1) == 0 {
                c.append_losses(&pending)?;
                pending.clear();
            }
            if save {
                c.save(varmap, cfg, opt, done)?;
            }
        }
    }
    Ok(losses)
}
