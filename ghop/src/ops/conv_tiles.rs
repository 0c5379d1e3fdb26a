//! Stride-1 inference convolution straight from the zero-padded input, with no column
//! buffer: each output tile (two runs of 8 consecutive outputs along W, times up to 6
//! output channels) is accumulated in registers over every input channel and tap, as a
//! gemm micro-kernel would, but reading the input where it lies. The column buffer of
//! `conv3d_direct` was 27 times the input, written and then read back by the gemm; in
//! the shipped prior's UNet that copy cost a third as much as the multiplications.
//!
//! The loops are plain Rust over fixed-size arrays, compiled twice: with AVX2 and FMA
//! (chosen at run time when the CPU has them) and for the baseline target. For a given
//! CPU the result does not depend on the thread count: each output is summed by one
//! task in one fixed order (bias, then input channel by channel, taps in weight order).

use rayon::prelude::*;

/// Output channels per tile: 2 x 6 accumulators of 8 lanes, the two input vectors and
/// a broadcast weight fill AVX2's 16 registers.
const COB: usize = 6;
/// Outputs per vector.
const LANES: usize = 8;

/// Shapes of one stride-1 convolution: batch `b`, `c` input and `o` output channels,
/// the padded input `z = [D, H, W]`, the kernel `k` and the output `out`.
pub(crate) struct Shape {
    pub b: usize,
    pub c: usize,
    pub o: usize,
    pub z: [usize; 3],
    pub k: [usize; 3],
    pub out: [usize; 3],
}

/// Whether [`conv`] takes a convolution with this output width: whole vectors per line.
pub(crate) fn fits(out_w: usize) -> bool {
    out_w > 0 && out_w.is_multiple_of(LANES)
}

/// `out[b, o, z, y, x] = bias[o] + sum_{c, a, e, f} w[o, c, a, e, f] xp[b, c, z+a, y+e, x+f]`
/// for a zero-padded input `xp` `[B, C, D, H, W]` (padding already applied) and weights
/// `[O, C, kd, kh, kw]`; returns `[B, O, D', H', W']`. Needs `fits(W')`.
pub(crate) fn conv(xp: &[f32], w: &[f32], bias: Option<&[f32]>, s: &Shape) -> Vec<f32> {
    conv_by(xp, w, bias, s, |job, slab| job.block(slab))
}

type Block = fn(&Job, Slab);

/// [`conv`] with each block computed by `block`.
fn conv_by(xp: &[f32], w: &[f32], bias: Option<&[f32]>, s: &Shape, block: Block) -> Vec<f32> {
    let [zd, zh, zw] = s.z;
    let [kd, kh, kw] = s.k;
    let [od, oh, ow] = s.out;
    assert!(
        fits(ow),
        "conv_tiles: output width {ow} is not a multiple of {LANES}"
    );
    assert_eq!(
        [od + kd - 1, oh + kh - 1, ow + kw - 1],
        s.z,
        "conv_tiles: stride 1 only"
    );
    let (zvol, ovol, kvol) = (zd * zh * zw, od * oh * ow, kd * kh * kw);
    assert_eq!(xp.len(), s.b * s.c * zvol);
    assert_eq!(w.len(), s.o * s.c * kvol);
    // Each tap's offset in the padded volume, in weight order.
    let taps: Vec<usize> = super::conv3d::taps(s.k)
        .map(|(a, e, f)| (a * zh + e) * zw + f)
        .collect();
    // Each vector's first input index (tap 0), in output order.
    let starts: Vec<usize> = (0..ovol / LANES)
        .map(|v| {
            let (line, x0) = (v / (ow / LANES), v % (ow / LANES) * LANES);
            (line / oh * zh + line % oh) * zw + x0
        })
        .collect();
    // Weights regrouped per block of COB output channels: [block][C][tap][j].
    let blocks = s.o.div_ceil(COB);
    let mut wr = vec![0f32; blocks * COB * s.c * kvol];
    for (oc, wo) in w.chunks_exact(s.c * kvol).enumerate() {
        let (blk, j) = (oc / COB, oc % COB);
        let nb = COB.min(s.o - blk * COB);
        let dst = &mut wr[blk * COB * s.c * kvol..][..nb * s.c * kvol];
        for (ct, &v) in wo.iter().enumerate() {
            dst[ct * nb + j] = v;
        }
    }
    let mut out = vec![0f32; s.b * s.o * ovol];
    let job = Job {
        c: s.c,
        zvol,
        taps: &taps,
        starts: &starts,
    };
    out.par_chunks_mut(s.o * ovol)
        .zip(xp.par_chunks(s.c * zvol))
        .for_each(|(out_item, x_item)| {
            out_item
                .par_chunks_mut(COB * ovol)
                .enumerate()
                .for_each(|(blk, out_blk)| {
                    let nb = out_blk.len() / ovol;
                    let slab = Slab {
                        x: x_item,
                        w: &wr[blk * COB * s.c * kvol..][..nb * s.c * kvol],
                        bias: bias.map(|b| &b[blk * COB..][..nb]),
                        out: out_blk,
                    };
                    block(&job, slab);
                });
        });
    out
}

/// What every block of a convolution shares.
struct Job<'a> {
    c: usize,
    zvol: usize,
    taps: &'a [usize],
    starts: &'a [usize],
}

/// One batch item's block of `nb = out.len() / (D'H'W')` output channels: its input
/// `x` `[C, D, H, W]`, weights `w` `[C][tap][nb]`, `bias` `[nb]` and output.
struct Slab<'a> {
    x: &'a [f32],
    w: &'a [f32],
    bias: Option<&'a [f32]>,
    out: &'a mut [f32],
}

impl Job<'_> {
    fn block(&self, slab: Slab) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU has AVX2 and FMA (checked just above).
            return unsafe { self.block_fma(slab) };
        }
        self.block_with(slab, |a, b, c| a * b + c)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn block_fma(&self, slab: Slab) {
        self.block_with(slab, f32::mul_add)
    }

    #[inline(always)]
    fn block_with<F: Fn(f32, f32, f32) -> f32 + Copy>(&self, slab: Slab, fma: F) {
        match slab.out.len() / (self.starts.len() * LANES) {
            6 => self.tiles::<6, F>(slab, fma),
            5 => self.tiles::<5, F>(slab, fma),
            4 => self.tiles::<4, F>(slab, fma),
            3 => self.tiles::<3, F>(slab, fma),
            2 => self.tiles::<2, F>(slab, fma),
            1 => self.tiles::<1, F>(slab, fma),
            n => unreachable!("conv_tiles: block of {n} channels"),
        }
    }

    /// Every tile of a block of `N` output channels: pairs of consecutive vectors (the
    /// last one paired with itself when their number is odd).
    #[inline(always)]
    fn tiles<const N: usize, F: Fn(f32, f32, f32) -> f32 + Copy>(&self, slab: Slab, fma: F) {
        let Slab { x, w, bias, out } = slab;
        let ovol = self.starts.len() * LANES;
        let kvol = self.taps.len();
        let init: [f32; N] = std::array::from_fn(|j| bias.map_or(0.0, |b| b[j]));
        for (p, pair) in self.starts.chunks(2).enumerate() {
            let (s0, s1) = (pair[0], pair[pair.len() - 1]);
            let mut acc = [[[0f32; LANES]; 2]; N];
            for (a, &v) in acc.iter_mut().zip(&init) {
                *a = [[v; LANES]; 2];
            }
            for (ci, plane) in x.chunks_exact(self.zvol).take(self.c).enumerate() {
                let wc = &w[ci * kvol * N..][..kvol * N];
                for (&off, wt) in self.taps.iter().zip(wc.chunks_exact(N)) {
                    let v0: &[f32; LANES] = plane[s0 + off..][..LANES].try_into().unwrap();
                    let v1: &[f32; LANES] = plane[s1 + off..][..LANES].try_into().unwrap();
                    for (a, &wj) in acc.iter_mut().zip(wt) {
                        for l in 0..LANES {
                            a[0][l] = fma(wj, v0[l], a[0][l]);
                            a[1][l] = fma(wj, v1[l], a[1][l]);
                        }
                    }
                }
            }
            let first = 2 * p * LANES;
            let n = pair.len() * LANES;
            for (j, a) in acc.iter().enumerate() {
                let o = &mut out[j * ovol + first..][..n];
                o[..LANES].copy_from_slice(&a[0]);
                if n > LANES {
                    o[LANES..].copy_from_slice(&a[1]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The baseline build of the tile loops (a CPU without AVX2 and FMA: products and
    /// sums rounded apart) against a direct sum in f64, and against what this CPU runs.
    #[test]
    fn the_baseline_loops_match_a_direct_sum() {
        let s = Shape {
            b: 2,
            c: 3,
            o: 8,
            z: [4, 3, 18],
            k: [3, 2, 3],
            out: [2, 2, 16],
        };
        let val = |i: usize, m: usize| ((i * 7919 % m) as f32 / m as f32) - 0.5;
        let xp: Vec<f32> = (0..s.b * s.c * 4 * 3 * 18).map(|i| val(i, 101)).collect();
        let w: Vec<f32> = (0..s.o * s.c * 18).map(|i| val(i, 37)).collect();
        let bias: Vec<f32> = (0..s.o).map(|i| val(i, 5)).collect();
        let baseline: Block = |job, slab| job.block_with(slab, |a, b, c| a * b + c);
        let got = conv_by(&xp, &w, Some(&bias), &s, baseline);
        let here = conv(&xp, &w, Some(&bias), &s);
        let mut n = 0;
        for bi in 0..2 {
            for (o, &bo) in bias.iter().enumerate() {
                for (z, y, x) in
                    (0..2).flat_map(|z| (0..2).flat_map(move |y| (0..16).map(move |x| (z, y, x))))
                {
                    let mut want = f64::from(bo);
                    for c in 0..3 {
                        for (a, e, f) in (0..3)
                            .flat_map(|a| (0..2).flat_map(move |e| (0..3).map(move |f| (a, e, f))))
                        {
                            let xi = (((bi * 3 + c) * 4 + z + a) * 3 + y + e) * 18 + x + f;
                            let wi = (((o * 3 + c) * 3 + a) * 2 + e) * 3 + f;
                            want += f64::from(xp[xi]) * f64::from(w[wi]);
                        }
                    }
                    let i = (((bi * 8 + o) * 2 + z) * 2 + y) * 16 + x;
                    assert!(
                        (f64::from(got[i]) - want).abs() < 1e-5,
                        "baseline at {i}: {} vs {want}",
                        got[i]
                    );
                    assert!(
                        (f64::from(here[i]) - want).abs() < 1e-5,
                        "dispatched at {i}"
                    );
                    n += 1;
                }
            }
        }
        assert_eq!(n, got.len());
    }
}
