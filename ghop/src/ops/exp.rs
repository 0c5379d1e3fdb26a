//! `exp` for the inference kernels' inner loops (SiLU, softmax), without branches or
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
