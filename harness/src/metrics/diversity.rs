//! Diversity of a method's grasps (HALO's `evaluate_cluster`, used by GraspTTA and
//! G-HOP's successors): the 21 hand keypoints of each grasp in cm, in a canonical
//! frame of the hand itself, flattened to 63-D and pooled over all objects; k-means with
//! k = 20 as `scipy.cluster.vq.kmeans` does it (20 restarts from k distinct
//! observations, Lloyd iterations until the mean distance changes by at most 1e-5,
//! clusters that lose all members dropped, the lowest mean distance kept), but seeded;
//! then the entropy (nats) of the cluster counts and the mean distance of each grasp to
//! its centre (cm, "cluster size").
//!
//! Canonical frame (ours; HALO's `transform_to_canonical` uses its biomechanical frame):
//! origin at the wrist keypoint, x toward the middle finger's base, z the palm normal
//! `x × (index base − pinky base)` made orthogonal, y = z × x. Global orientation and
//! position drop out, so two grasps differ only by articulation (and shape).

use crate::mesh::Vec3;
use crate::rng::SplitMix64;

/// Clusters, as HALO.
pub const K: usize = 20;
/// Restarts of k-means, as scipy's default `iter`.
pub const RESTARTS: usize = 20;
/// Stop when the mean distance changes by at most this, as scipy's default `thresh`.
pub const THRESHOLD: f64 = 1e-5;
/// The k-means seed: part of the figure's definition (HALO's was unseeded).
pub const SEED: u64 = 0x6469_7665_7273_6974;

/// Keypoint indices in the 21-keypoint order: wrist, index, middle and pinky bases.
const WRIST: usize = 0;
const INDEX1: usize = 5;
const MIDDLE1: usize = 9;
const PINKY1: usize = 17;

/// The 63 canonical coordinates (cm, rounded to 1e-6 cm so that one grasp turned or
/// moved gives the same features, not ones that differ by rounding noise and split
/// into clusters) of a hand's 21 keypoints, or `None` when the palm is degenerate.
pub fn canonical_keypoints_cm(kp: &[Vec3]) -> Option<Vec<f64>> {
    if kp.len() != 21 {
        return None;
    }
    let sub = |a: Vec3, b: Vec3| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let dot = |a: Vec3, b: Vec3| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let cross = |a: Vec3, b: Vec3| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let unit = |a: Vec3| {
        let n = dot(a, a).sqrt();
        (n > 1e-12).then(|| [a[0] / n, a[1] / n, a[2] / n])
    };
    let o = kp[WRIST];
    let x = unit(sub(kp[MIDDLE1], o))?;
    let z = unit(cross(x, sub(kp[INDEX1], kp[PINKY1])))?;
    let y = cross(z, x);
    Some(
        kp.iter()
            .flat_map(|p| {
                let d = sub(*p, o);
                [dot(d, x), dot(d, y), dot(d, z)].map(|c| (c * 100.0 * 1e6).round() / 1e6)
            })
            .collect(),
    )
}

/// Entropy (nats) and cluster size (mean distance to the assigned centre, in the
/// features' unit) of `features` (rows of equal length); `None` with fewer than `K`
/// rows (k-means needs k distinct observations).
pub fn entropy_and_cluster_size(features: &[Vec<f64>]) -> Option<(f64, f64)> {
    if features.len() < K {
        return None;
    }
    let mut rng = SplitMix64(SEED);
    let mut best: Option<(f64, Vec<Vec<f64>>)> = None;
    for _ in 0..RESTARTS {
        let init = sample_distinct(&mut rng, features.len(), K)
            .into_iter()
            .map(|i| features[i].clone())
            .collect();
        let (codes, distortion) = lloyd(features, init);
        if best.as_ref().is_none_or(|(d, _)| distortion < *d) {
            best = Some((distortion, codes));
        }
    }
    let (_, codes) = best?;
    let (labels, dist) = assign(features, &codes);
    let mut counts = vec![0usize; codes.len()];
    for l in &labels {
        counts[*l] += 1;
    }
    let n = features.len() as f64;
    let entropy = counts
        .iter()
        .filter(|&&c| c > 0)
        .map(|&c| {
            let p = c as f64 / n;
            -p * p.ln()
        })
        .sum();
    Some((entropy, dist.iter().sum::<f64>() / n))
}

/// `k` distinct indices of `0..n` (partial Fisher-Yates).
fn sample_distinct(rng: &mut SplitMix64, n: usize, k: usize) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).collect();
    for i in 0..k {
        let j = i + rng.below(n - i);
        idx.swap(i, j);
    }
    idx.truncate(k);
    idx
}

/// Lloyd iterations from `codes` (scipy's `_kmeans`): the final codebook and its mean
/// distance.
fn lloyd(obs: &[Vec<f64>], mut codes: Vec<Vec<f64>>) -> (Vec<Vec<f64>>, f64) {
    let mut prev = f64::INFINITY;
    loop {
        let (labels, dist) = assign(obs, &codes);
        let avg = dist.iter().sum::<f64>() / obs.len() as f64;
        let dim = obs[0].len();
        let mut sums = vec![vec![0.0; dim]; codes.len()];
        let mut counts = vec![0usize; codes.len()];
        for (o, &l) in obs.iter().zip(&labels) {
            counts[l] += 1;
            for (s, v) in sums[l].iter_mut().zip(o) {
                *s += v;
            }
        }
        codes = sums
            .into_iter()
            .zip(&counts)
            .filter(|(_, &c)| c > 0)
            .map(|(s, &c)| s.into_iter().map(|v| v / c as f64).collect())
            .collect();
        if (prev - avg).abs() <= THRESHOLD {
            return (codes, avg);
        }
        prev = avg;
    }
}

/// Each observation's nearest code (first on ties) and its Euclidean distance.
fn assign(obs: &[Vec<f64>], codes: &[Vec<f64>]) -> (Vec<usize>, Vec<f64>) {
    obs.iter()
        .map(|o| {
            codes
                .iter()
                .enumerate()
                .map(|(i, c)| {
                    let d2: f64 = o.iter().zip(c).map(|(a, b)| (a - b) * (a - b)).sum();
                    (i, d2.sqrt())
                })
                .fold(
                    (0, f64::INFINITY),
                    |best, x| if x.1 < best.1 { x } else { best },
                )
        })
        .unzip()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// With exactly k distinct grasps every restart starts from all of them: each is
    /// its own cluster, entropy ln k, size 0.
    #[test]
    fn k_distinct_grasps_give_log_k_entropy() {
        let features: Vec<Vec<f64>> = (0..K).map(|g| vec![g as f64, (g * g) as f64]).collect();
        let (e, size) = entropy_and_cluster_size(&features).unwrap();
        assert!((e - (K as f64).ln()).abs() < 1e-12, "{e}");
        assert_eq!(size, 0.0);
    }

    /// On spread data the result is a fixed point of Lloyd's iteration (each code the
    /// mean of its members), and the same every time.
    #[test]
    fn result_is_a_lloyd_fixed_point_and_deterministic() {
        let mut rng = SplitMix64(7);
        let features: Vec<Vec<f64>> = (0..200)
            .map(|_| (0..4).map(|_| rng.below(1000) as f64 / 10.0).collect())
            .collect();
        let a = entropy_and_cluster_size(&features).unwrap();
        assert_eq!(a, entropy_and_cluster_size(&features).unwrap());
        assert!(a.0 > 2.5 && a.0 <= (K as f64).ln() + 1e-12, "{a:?}");
        let init = features[..K].to_vec();
        let (codes, _) = lloyd(&features, init);
        let (codes2, _) = lloyd(&features, codes.clone());
        for (c, d) in codes.iter().zip(&codes2) {
            for (x, y) in c.iter().zip(d) {
                assert!((x - y).abs() < 1e-6, "{x} vs {y}");
            }
        }
    }

    #[test]
    fn identical_grasps_have_zero_entropy_and_size() {
        let features = vec![vec![1.0, 2.0, 3.0]; 30];
        let (e, size) = entropy_and_cluster_size(&features).unwrap();
        assert_eq!((e, size), (0.0, 0.0));
        assert!(entropy_and_cluster_size(&features[..19]).is_none());
    }

    #[test]
    fn canonical_frame_removes_rotation_and_translation() {
        let kp: Vec<Vec3> = (0..21)
            .map(|i| {
                let t = i as f64;
                [
                    0.01 * t.sin() + 0.002 * t,
                    0.03 * (t * 0.7).cos(),
                    0.004 * t,
                ]
            })
            .collect();
        let (c, s) = (0.3f64.cos(), 0.3f64.sin());
        let moved: Vec<Vec3> = kp
            .iter()
            .map(|p| {
                [
                    c * p[0] - s * p[2] + 0.5,
                    p[1] - 0.2,
                    s * p[0] + c * p[2] + 1.0,
                ]
            })
            .collect();
        let a = canonical_keypoints_cm(&kp).unwrap();
        let b = canonical_keypoints_cm(&moved).unwrap();
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-9, "{x} vs {y}");
        }
        assert_eq!(&a[..3], &[0.0, 0.0, 0.0]);
    }
}
