//! `exp` for the inference kernels' inner loops (SiLU, softmax, GELU), without branches or
//! calls so that loops over slices vectorise: libm's `expf` was a sixth of the UNet's
//! time. Cody-Waite range reduction and Cephes' degree-6 polynomial, within 2 ulp of
//! the exact value on the range where f32 `exp` is finite and normal.

const LN2_HI: f32 = 0.693_359_4;
const LN2_LO: f32 = -2.121_944_4e-4;
/// 1.5 * 2^23: adding and subtracting it rounds to the nearest integer.
const ROUND: f32 = 12_582_912.0;

/// `e^x`, with `x` clamped to `[-87, 88]` (so below ~1.6e-38 it returns that value,
/// not 0, and it never overflows).
#[inline(always)]
pub fn exp_f32(x: f32) -> f32 {
    let x = x.clamp(-87.0, 88.0);
    let t = x * std::f32::consts::LOG2_E + ROUND;
    // The integer n sits in t's low mantissa bits (an `as i32` would not vectorise).
    let ni = t.to_bits() as i32 - ROUND.to_bits() as i32;
    let n = t - ROUND;
    let r = x - n * LN2_HI - n * LN2_LO;
    let mut p = 1.987_569_2e-4f32;
    p = p * r + 1.398_199_9e-3;
    p = p * r + 8.333_452e-3;
    p = p * r + 4.166_579_6e-2;
    p = p * r + 1.666_666_5e-1;
    p = p * r + 0.5;
    let e = p * r * r + r + 1.0;
    e * f32::from_bits(((ni + 127) << 23) as u32)
}

/// `x * sigmoid(x)`.
#[inline(always)]
pub fn silu_f32(x: f32) -> f32 {
    x / (1.0 + exp_f32(-x))
}

super::multiversion! {
    /// Softmax of each `row`-long run of `x`, in place.
    pub fn softmax_rows(x: &mut [f32], row: usize) {
        for r in x.chunks_exact_mut(row) {
            let max = r.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v));
            for v in r.iter_mut() {
                *v = exp_f32(*v - max);
            }
            // Eight running sums (a fixed order, so still deterministic) vectorise.
            let mut acc = [0f32; 8];
            let mut chunks = r.chunks_exact(8);
            for c in &mut chunks {
                for (a, &v) in acc.iter_mut().zip(c) {
                    *a += v;
                }
            }
            let tail: f32 = chunks.remainder().iter().sum();
            let inv = 1.0 / (acc.iter().sum::<f32>() + tail);
            for v in r.iter_mut() {
                *v *= inv;
            }
        }
    }
}

/// `erf(x)` within 6e-7 (Abramowitz and Stegun 7.1.26, 1.5e-7, plus f32 rounding; on
/// the kernels' `exp`), without a branch or a call: GELU built on it is within
/// 2e-7 (1 + |x|) of the exact one (both tested).
#[inline(always)]
pub fn erf_f32(x: f32) -> f32 {
    let a = x.abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * a);
    let mut p = 1.061_405_4f32;
    p = p * t - 1.453_152_1;
    p = p * t + 1.421_413_8;
    p = p * t - 0.284_496_74;
    p = p * t + 0.254_829_6;
    let y = 1.0 - p * t * exp_f32(-a * a);
    y.copysign(x)
}

/// GELU with erf: `x (1 + erf(x / sqrt 2)) / 2`.
#[inline(always)]
pub fn gelu_f32(x: f32) -> f32 {
    0.5 * x * (1.0 + erf_f32(x * std::f32::consts::FRAC_1_SQRT_2))
}

super::multiversion! {
    /// GEGLU: each `2 * inner`-long row of `x` is `(a, gate)`; returns `a * gelu(gate)`
    /// per row, `inner` long.
    pub fn geglu_rows(x: &[f32], inner: usize) -> Vec<f32> {
        let mut out = vec![0f32; x.len() / 2];
        for (r, o) in x.chunks_exact(2 * inner).zip(out.chunks_exact_mut(inner)) {
            let (a, gate) = r.split_at(inner);
            for ((o, &a), &g) in o.iter_mut().zip(a).zip(gate) {
                *o = a * gelu_f32(g);
            }
        }
        out
    }
}
