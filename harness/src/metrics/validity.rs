//! How well a ranking score predicts the physics (issue: the SDS score should say what
//! it is worth): Spearman's rank correlation of the score with a figure, and the AUROC
//! of the score for telling held from dropped grasps. Lower scores are better, so a
//! score that predicts well has a positive correlation with depth, volume and
//! displacement and an AUROC above 0.5.

/// Ranks from 1, ties given their mean rank.
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..v.len()).collect();
    order.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && v[order[j + 1]] == v[order[i]] {
            j += 1;
        }
        let mean = (i + j) as f64 / 2.0 + 1.0;
        for &k in &order[i..=j] {
            r[k] = mean;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rho of paired values: Pearson's correlation of their ranks. `None` for
/// fewer than 3 pairs or when either side is constant.
pub fn spearman(pairs: &[(f64, f64)]) -> Option<f64> {
    if pairs.len() < 3 {
        return None;
    }
    let a = ranks(&pairs.iter().map(|p| p.0).collect::<Vec<_>>());
    let b = ranks(&pairs.iter().map(|p| p.1).collect::<Vec<_>>());
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(&b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    (saa > 0.0 && sbb > 0.0).then(|| sab / (saa * sbb).sqrt())
}

/// Spearman's rho within groups (e.g. the grasps of one object, whose scores share a
/// level other groups do not): each group's rho weighted by its number of pairs, over
/// the groups where it is defined. `None` when it is defined in none.
pub fn spearman_within(groups: &[Vec<(f64, f64)>]) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0usize);
    for g in groups {
        if let Some(rho) = spearman(g) {
            sum += rho * g.len() as f64;
            n += g.len();
        }
    }
    (n > 0).then(|| sum / n as f64)
}

/// The AUROC over (held, dropped) pairs taken within groups only: the chance that a
/// held grasp scores lower than a dropped grasp of the same group. `None` without a
/// single such pair.
pub fn auroc_within(groups: &[(Vec<f64>, Vec<f64>)]) -> Option<f64> {
    let (mut wins, mut pairs) = (0.0, 0usize);
    for (held, dropped) in groups {
        if let Some(a) = auroc_lower_is_positive(held, dropped) {
            wins += a * (held.len() * dropped.len()) as f64;
            pairs += held.len() * dropped.len();
        }
    }
    (pairs > 0).then(|| wins / pairs as f64)
}

/// The probability that a random held grasp scores lower (better) than a random
/// dropped one, ties counting half (the Mann-Whitney form of the AUROC). `None` when
/// either class is empty.
pub fn auroc_lower_is_positive(held: &[f64], dropped: &[f64]) -> Option<f64> {
    if held.is_empty() || dropped.is_empty() {
        return None;
    }
    let mut wins = 0.0;
    for h in held {
        for d in dropped {
            wins += if h < d {
                1.0
            } else if h == d {
                0.5
            } else {
                0.0
            };
        }
    }
    Some(wins / (held.len() * dropped.len()) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spearman_of_a_monotone_pairing_is_one_and_of_its_reverse_minus_one() {
        let up: Vec<(f64, f64)> = (0..5).map(|i| (i as f64, (i * i) as f64)).collect();
        assert!((spearman(&up).unwrap() - 1.0).abs() < 1e-12);
        let down: Vec<(f64, f64)> = up.iter().map(|&(a, b)| (a, -b)).collect();
        assert!((spearman(&down).unwrap() + 1.0).abs() < 1e-12);
        // By hand: ranks (1, 2, 3) against (2, 1, 3): rho = 1 - 6 * 2 / (3 * 8) = 0.5.
        let r = spearman(&[(1.0, 5.0), (2.0, 4.0), (3.0, 9.0)]).unwrap();
        assert!((r - 0.5).abs() < 1e-12);
        assert_eq!(spearman(&[(1.0, 2.0), (2.0, 2.0), (3.0, 2.0)]), None);
    }

    #[test]
    fn within_groups_only_pairs_of_a_group_count() {
        // Two groups at very different levels: pooled, the low group's dropped grasp
        // beats the high group's held one; within groups every held grasp wins.
        let groups = [(vec![1.0], vec![2.0]), (vec![100.0], vec![101.0, 102.0])];
        assert_eq!(auroc_within(&groups), Some(1.0));
        let pooled = auroc_lower_is_positive(&[1.0, 100.0], &[2.0, 101.0, 102.0]).unwrap();
        assert!((pooled - 5.0 / 6.0).abs() < 1e-12);
        let up = vec![(1.0, 1.0), (2.0, 2.0), (3.0, 3.0)];
        let down = vec![(1.0, 3.0), (2.0, 2.0), (3.0, 1.0), (4.0, 0.0)];
        // (3 * 1 + 4 * -1) / 7.
        assert!((spearman_within(&[up, down]).unwrap() + 1.0 / 7.0).abs() < 1e-12);
    }

    #[test]
    fn ties_share_their_mean_rank() {
        assert_eq!(ranks(&[3.0, 1.0, 3.0, 2.0]), vec![3.5, 1.0, 3.5, 2.0]);
    }

    #[test]
    fn auroc_counts_pairs_ordered_the_better_way() {
        assert_eq!(auroc_lower_is_positive(&[1.0, 2.0], &[3.0, 4.0]), Some(1.0));
        assert_eq!(auroc_lower_is_positive(&[3.0, 4.0], &[1.0, 2.0]), Some(0.0));
        // 1 < 2, 1 < 3, 2 = 2 (half), 2 < 3: 3.5 of 4.
        assert_eq!(
            auroc_lower_is_positive(&[1.0, 2.0], &[2.0, 3.0]),
            Some(0.875)
        );
        assert_eq!(auroc_lower_is_positive(&[], &[1.0]), None);
    }
}
