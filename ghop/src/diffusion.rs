//! The diffusion process of G-HOP (GLIDE/guided-diffusion conventions): 1000 steps with
//! betas linear in sqrt space (float64), epsilon prediction, timestep respacing as
//! guided-diffusion's `space_timesteps`, DDIM (eta 0) with classifier-free guidance and
//! x0 clamped to [-1, 1], x0 from epsilon, and q-sampling.
//!
//! Coefficients are computed in f64 and applied to tensors of any float dtype.

use candle_core::{DType, Device, Result, Tensor};

/// Training steps.
pub const STEPS: usize = 1000;
/// Respaced sampling steps.
pub const SAMPLING_STEPS: usize = 100;
/// Classifier-free guidance scale.
pub const GUIDANCE: f64 = 4.0;

/// A noise schedule: per step its beta and the cumulative product of alphas.
#[derive(Clone, Debug, PartialEq)]
pub struct Schedule {
    /// The original step each entry stands for (`0..1000` before respacing).
    pub timesteps: Vec<usize>,
    pub betas: Vec<f64>,
    pub alphas_cumprod: Vec<f64>,
}

impl Schedule {
    /// G-HOP's: betas = linspace(sqrt(0.0015), sqrt(0.0195), 1000)^2.
    pub fn ghop() -> Schedule {
        let (a, b) = (0.0015f64.sqrt(), 0.0195f64.sqrt());
        let betas: Vec<f64> = (0..STEPS)
            .map(|i| {
                // numpy's linspace: start + i * step, the last value exactly `stop`.
                let s = if i == STEPS - 1 {
                    b
                } else {
                    a + i as f64 * ((b - a) / (STEPS - 1) as f64)
                };
                s * s
            })
            .collect();
        Schedule::from_betas(betas)
    }

    fn from_betas(betas: Vec<f64>) -> Schedule {
        let mut acc = 1.0;
        let alphas_cumprod = betas
            .iter()
            .map(|b| {
                acc *= 1.0 - b;
                acc
            })
            .collect();
        Schedule {
            timesteps: (0..betas.len()).collect(),
            betas,
            alphas_cumprod,
        }
    }

    pub fn len(&self) -> usize {
        self.betas.len()
    }

    pub fn is_empty(&self) -> bool {
        self.betas.is_empty()
    }

    /// The schedule at `count` evenly spaced steps (guided-diffusion's
    /// `SpacedDiffusion`): each kept step's beta is `1 - abar_t / abar_prev_kept`, so
    /// the kept cumulative products are unchanged.
    pub fn respaced(&self, count: usize) -> Schedule {
        let keep = space_timesteps(self.len(), count);
        let (mut betas, mut abar, mut last) = (Vec::new(), Vec::new(), 1.0);
        for &t in &keep {
            let a = self.alphas_cumprod[t];
            betas.push(1.0 - a / last);
            abar.push(a);
            last = a;
        }
        Schedule {
            timesteps: keep.iter().map(|&t| self.timesteps[t]).collect(),
            betas,
            alphas_cumprod: abar,
        }
    }

    /// x_t = sqrt(abar_t) x0 + sqrt(1 - abar_t) noise, at index `i` of this schedule.
    pub fn q_sample(&self, x0: &Tensor, i: usize, noise: &Tensor) -> Result<Tensor> {
        let a = self.alphas_cumprod[i];
        (x0.affine(a.sqrt(), 0.0)? + noise.affine((1.0 - a).sqrt(), 0.0)?)?.contiguous()
    }

    /// x0 predicted from x_t and epsilon at index `i`.
    pub fn x0_from_eps(&self, x_t: &Tensor, i: usize, eps: &Tensor) -> Result<Tensor> {
        let a = self.alphas_cumprod[i];
        (x_t.affine(1.0 / a.sqrt(), 0.0)? - eps.affine(((1.0 - a) / a).sqrt(), 0.0)?)?.contiguous()
    }

    /// epsilon implied by x_t and x0 at index `i`.
    pub fn eps_from_x0(&self, x_t: &Tensor, i: usize, x0: &Tensor) -> Result<Tensor> {
        let a = self.alphas_cumprod[i];
        let s = (1.0 - a).sqrt();
        (x_t.affine(1.0 / s, 0.0)? - x0.affine(a.sqrt() / s, 0.0)?)?.contiguous()
    }

    /// One DDIM step (eta 0) from index `i` to `i - 1` (to x0 at `i = 0`) given the
    /// model's epsilon: x0 clamped to [-1, 1], epsilon recomputed from it (as
    /// guided-diffusion), then `sqrt(abar_prev) x0 + sqrt(1 - abar_prev) eps`.
    pub fn ddim_step(&self, x_t: &Tensor, i: usize, eps: &Tensor) -> Result<Tensor> {
        let x0 = self.x0_from_eps(x_t, i, eps)?.clamp(-1.0, 1.0)?;
        let eps = self.eps_from_x0(x_t, i, &x0)?;
        let prev = if i == 0 {
            1.0
        } else {
            self.alphas_cumprod[i - 1]
        };
        (x0.affine(prev.sqrt(), 0.0)? + eps.affine((1.0 - prev).sqrt(), 0.0)?)?.contiguous()
    }
}

/// guided-diffusion's `space_timesteps(num, [count])`: `count` steps of `0..num`,
/// `round(k * (num - 1) / (count - 1))` accumulated in floating point as it does, with
/// Python's rounding (half to even).
pub fn space_timesteps(num: usize, count: usize) -> Vec<usize> {
    assert!(
        count >= 1 && count <= num,
        "cannot take {count} of {num} steps"
    );
    let stride = if count <= 1 {
        1.0
    } else {
        (num - 1) as f64 / (count - 1) as f64
    };
    let mut cur = 0.0f64;
    let mut out = Vec::with_capacity(count);
    for _ in 0..count {
        out.push(cur.round_ties_even() as usize);
        cur += stride;
    }
    out.sort_unstable();
    out.dedup();
    out
}

/// What the sampler asks of a network: epsilon for `x` at original timesteps `t` (one
/// per batch element) under a conditioning.
pub trait Denoiser<C> {
    fn eps(&self, x: &Tensor, t: &Tensor, cond: &C) -> Result<Tensor>;

    /// Classifier-free guided epsilon (`scale` 1: the conditional one alone). A network
    /// may override it to run both conditionings in one batch.
    fn guided_eps(
        &self,
        x: &Tensor,
        t: &Tensor,
        cond: &C,
        uncond: &C,
        scale: f64,
        guided: &Guided,
    ) -> Result<Tensor> {
        let e_c = self.eps(x, t, cond)?;
        if scale == 1.0 {
            return Ok(e_c);
        }
        guide(&e_c, &self.eps(x, t, uncond)?, scale, guided)
    }
}

/// Classifier-free guidance: which channels the guided combination applies to.
#[derive(Clone, Debug, PartialEq)]
pub enum Guided {
    /// Every channel (graspbench's default).
    All,
    /// Channels `0..n` only, the others conditional (the official code: 0..11).
    First(usize),
}

/// `uncond + scale (cond - uncond)` on the guided channels.
pub fn guide(cond: &Tensor, uncond: &Tensor, scale: f64, guided: &Guided) -> Result<Tensor> {
    let mixed = (uncond + (cond - uncond)?.affine(scale, 0.0)?)?;
    match guided {
        Guided::All => Ok(mixed),
        Guided::First(n) => {
            let c = cond.dim(1)?;
            let n = (*n).min(c);
            if n == c {
                return Ok(mixed);
            }
            Tensor::cat(&[mixed.narrow(1, 0, n)?, cond.narrow(1, n, c - n)?], 1)
        }
    }
}

/// DDIM (eta 0) from `x_t` (pure noise at the schedule's last index) down to x0 with
/// classifier-free guidance (`scale` 1 = no guidance, the unconditional model is then
/// not run).
pub fn ddim_sample<C, D: Denoiser<C>>(
    model: &D,
    schedule: &Schedule,
    x_t: Tensor,
    cond: &C,
    uncond: &C,
    scale: f64,
    guided: &Guided,
) -> Result<Tensor> {
    let b = x_t.dim(0)?;
    let mut x = x_t;
    for i in (0..schedule.len()).rev() {
        let t = Tensor::full(schedule.timesteps[i] as u32, b, x.device())?;
        let eps = model.guided_eps(&x, &t, cond, uncond, scale, guided)?;
        // Detached: a network with trainable weights would otherwise chain every step's
        // graph.
        x = schedule.ddim_step(&x, i, &eps)?.detach();
    }
    Ok(x)
}

/// Standard normal noise of `shape` from a seeded generator (Box-Muller over
/// SplitMix64), the same on every device and thread count.
pub fn seeded_noise(shape: &[usize], seed: u64, dtype: DType, device: &Device) -> Result<Tensor> {
    let n: usize = shape.iter().product();
    let mut rng = harness::rng::SplitMix64(seed);
    let mut next = || rng.next_f64();
    let mut v = Vec::with_capacity(n + 1);
    while v.len() < n {
        let (u1, u2) = (1.0 - next(), next());
        let r = (-2.0 * u1.ln()).sqrt();
        v.push(r * (2.0 * std::f64::consts::PI * u2).cos());
        v.push(r * (2.0 * std::f64::consts::PI * u2).sin());
    }
    v.truncate(n);
    Tensor::from_vec(v, shape, &Device::Cpu)?
        .to_dtype(dtype)?
        .to_device(device)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn python_rounding() {
        assert_eq!(space_timesteps(1000, 100)[..7], [0, 10, 20, 30, 40, 50, 61]);
        assert_eq!(space_timesteps(11, 3), vec![0, 5, 10]);
        assert_eq!(space_timesteps(10, 1), vec![0]);
    }
}
