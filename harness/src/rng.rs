//! The one seeded random generator of the workspace (SplitMix64): generators, the
//! bootstrap intervals, diversity sampling and G-HOP's training draws all take their
//! numbers from it, so a seed means the same stream on every machine, thread count and
//! crate version.

use crate::mat3::Mat3;
use crate::mesh::{dot, scale, Vec3};
use crate::pose::Pose;

/// SplitMix64 (Steele et al. 2014) over its raw state.
#[derive(Clone, Debug)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// A generator for a user-given seed: the state is the seed mixed with the
    /// golden-ratio constant, so that seeds 0, 1, 2 do not start on nearby states.
    pub fn seeded(seed: u64) -> Self {
        SplitMix64(seed ^ 0x9E37_79B9_7F4A_7C15)
    }

    /// The next 64 bits of the stream.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform index in `0..n` (multiply-shift: no modulo bias); 0 when `n` is 0.
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() as u128 * n as u128) >> 64) as usize
    }

    /// Uniform in [0, 1) with 53 bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// Standard normal (Box-Muller, one value per pair of draws).
    pub fn normal(&mut self) -> f64 {
        let u = self.next_f64().max(1e-300);
        let v = self.next_f64();
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }

    /// Uniform on the unit sphere.
    pub fn unit_vector(&mut self) -> Vec3 {
        loop {
            let v = [self.normal(), self.normal(), self.normal()];
            let n = dot(v, v).sqrt();
            if n > 1e-9 {
                return scale(v, 1.0 / n);
            }
        }
    }

    /// A uniformly random rotation (a normalised Gaussian quaternion).
    pub fn rotation(&mut self) -> Mat3 {
        loop {
            let q = [self.normal(), self.normal(), self.normal(), self.normal()];
            if let Some(r) = Pose::rotation_from_quat_wxyz(q) {
                return r;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_reference_values() {
        // The first outputs of SplitMix64 from state 0 (Vigna's reference code).
        let mut r = SplitMix64(0);
        assert_eq!(r.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(r.next_u64(), 0x6E78_9E6A_A1B9_65F4);
    }

    #[test]
    fn below_stays_in_range_and_covers_it() {
        let mut r = SplitMix64::seeded(3);
        let mut seen = [0usize; 7];
        for _ in 0..7000 {
            seen[r.below(7)] += 1;
        }
        assert!(seen.iter().all(|&c| (800..1200).contains(&c)), "{seen:?}");
        assert_eq!(r.below(0), 0);
    }

    #[test]
    fn rotations_are_rotations() {
        let mut r = SplitMix64::seeded(1);
        for _ in 0..20 {
            let m = r.rotation();
            for i in 0..3 {
                for j in 0..3 {
                    let d: f64 = (0..3).map(|k| m[i][k] * m[j][k]).sum();
                    assert!((d - f64::from(u8::from(i == j))).abs() < 1e-12);
                }
            }
        }
    }
}
