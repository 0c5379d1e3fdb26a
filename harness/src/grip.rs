//! A squeeze sized by force: the normal forces a grasp's contacts can press with so that
//! they cancel on the object (no net force or torque), the fixed palm's share included.
//! A squeeze that pushes harder with one finger than the others can balance moves the
//! object before any load is applied; this chooses pushes that do not. The planner
//! (`baselines`' `heuristic`) chooses among its candidates by what these pushes leave
//! unbalanced; `strict_probe` tries a squeeze sized by them.

use crate::mesh::{add, cross, dot, norm, scale, sub, Vec3};

/// A point where the hand touches the object at the grasp, with the object's outward
/// surface normal there (grasp frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// The hand link that touches (0, the palm).
    pub link: usize,
    /// Where.
    pub point: Vec3,
    /// The object's outward unit normal.
    pub normal: Vec3,
}

/// How strongly the finger contacts' sum is held to its target against the wrench
/// residual: the sum is a constraint, the residual what is minimised.
const SUM_WEIGHT: f64 = 10.0;
/// A small cost on each force, so that the push is shared among the contacts that can
/// share it rather than put on one.
const SPREAD_WEIGHT: f64 = 1e-2;

/// Forces, one per contact, pushing into the object within a friction pyramid of
/// coefficient `mu` (0: along the normal only), whose normal parts sum to 1 over the
/// finger contacts (`link > 0`) and that leave the least net wrench on the object
/// (torques about `centre` divided by `length_m`, so that they weigh as forces at that
/// lever), and that residual (a share of the unit total; 0 when they balance exactly).
pub fn balanced_forces(
    contacts: &[Contact],
    centre: Vec3,
    length_m: f64,
    mu: f64,
) -> (Vec<Vec3>, f64) {
    // Each column: one edge of a contact's pyramid (its push into the object and that
    // push's torque), then its normal part's share of the finger sum.
    let mut owner = Vec::new();
    let mut columns: Vec<[f64; 7]> = Vec::new();
    for (k, c) in contacts.iter().enumerate() {
        let d = scale(c.normal, -1.0);
        let edges: Vec<Vec3> = if mu > 0.0 {
            let a = cross(d, any_axis_off(d));
            let t1 = scale(a, 1.0 / norm(a));
            let t2 = cross(d, t1);
            [t1, scale(t1, -1.0), t2, scale(t2, -1.0)]
                .map(|t| add(d, scale(t, mu)))
                .to_vec()
        } else {
            vec![d]
        };
        for e in edges {
            let t = scale(cross(sub(c.point, centre), e), 1.0 / length_m);
            let finger = if c.link > 0 { SUM_WEIGHT } else { 0.0 };
            columns.push([e[0], e[1], e[2], t[0], t[1], t[2], finger]);
            owner.push(k);
        }
    }
    let n = columns.len();
    let target = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, SUM_WEIGHT];
    let h: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| {
                    let a: f64 = (0..7).map(|r| columns[i][r] * columns[j][r]).sum();
                    a + if i == j { SPREAD_WEIGHT } else { 0.0 }
                })
                .collect()
        })
        .collect();
    let g: Vec<f64> = columns
        .iter()
        .map(|c| (0..7).map(|r| c[r] * target[r]).sum())
        .collect();
    let lambda = nonnegative_quadratic(&h, &g);
    let mut wrench = [0.0; 6];
    let mut forces = vec![[0.0; 3]; contacts.len()];
    for ((c, l), &k) in columns.iter().zip(&lambda).zip(&owner) {
        for r in 0..6 {
            wrench[r] += l * c[r];
        }
        for r in 0..3 {
            forces[k][r] += l * c[r];
        }
    }
    (forces, norm6(&wrench))
}

/// An axis not parallel to `d`.
fn any_axis_off(d: Vec3) -> Vec3 {
    if d[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    }
}

fn norm6(w: &[f64; 6]) -> f64 {
    w.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// The torque (N m) about `axis` through `origin` that a joint must apply for its side of
/// the hand to press with `force` at `point`.
pub fn joint_torque(origin: Vec3, axis: Vec3, point: Vec3, force: Vec3) -> f64 {
    dot(cross(sub(point, origin), force), axis)
}

/// `argmin 1/2 x'Hx - g'x` over `x >= 0` for a positive definite `H` (Lawson and Hanson's
/// active set, on the normal equations): exact in finitely many steps.
fn nonnegative_quadratic(h: &[Vec<f64>], g: &[f64]) -> Vec<f64> {
    let n = g.len();
    let mut x = vec![0.0; n];
    let mut free = vec![false; n];
    let tol = 1e-12;
    for _ in 0..3 * n + 1 {
        let grad: Vec<f64> = (0..n)
            .map(|i| g[i] - (0..n).map(|j| h[i][j] * x[j]).sum::<f64>())
            .collect();
        let Some(j) = (0..n)
            .filter(|&i| !free[i] && grad[i] > tol)
            .max_by(|&a, &b| grad[a].total_cmp(&grad[b]))
        else {
            break;
        };
        free[j] = true;
        loop {
            let s = solve_free(h, g, &free);
            if (0..n).all(|i| !free[i] || s[i] > tol) {
                x = s;
                break;
            }
            let alpha = (0..n)
                .filter(|&i| free[i] && s[i] <= tol)
                .map(|i| x[i] / (x[i] - s[i]))
                .fold(f64::INFINITY, f64::min);
            for i in 0..n {
                x[i] += alpha * (s[i] - x[i]);
                if free[i] && x[i] <= tol {
                    free[i] = false;
                    x[i] = 0.0;
                }
            }
        }
    }
    x
}

/// The unconstrained minimiser over the free variables, the others at 0 (Gaussian
/// elimination with partial pivoting on the free block).
fn solve_free(h: &[Vec<f64>], g: &[f64], free: &[bool]) -> Vec<f64> {
    let idx: Vec<usize> = (0..g.len()).filter(|&i| free[i]).collect();
    let m = idx.len();
    let mut a: Vec<Vec<f64>> = idx
        .iter()
        .map(|&i| {
            let mut row: Vec<f64> = idx.iter().map(|&j| h[i][j]).collect();
            row.push(g[i]);
            row
        })
        .collect();
    for c in 0..m {
        let p = (c..m)
            .max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs()))
            .expect("a column");
        a.swap(c, p);
        let pivot = a[c].clone();
        for row in a.iter_mut().skip(c + 1) {
            let f = row[c] / pivot[c];
            for (x, p) in row[c..].iter_mut().zip(&pivot[c..]) {
                *x -= f * p;
            }
        }
    }
    let mut y = vec![0.0; m];
    for r in (0..m).rev() {
        let s: f64 = (r + 1..m).map(|k| a[r][k] * y[k]).sum();
        y[r] = (a[r][m] - s) / a[r][r];
    }
    let mut x = vec![0.0; g.len()];
    for (k, &i) in idx.iter().enumerate() {
        x[i] = y[k];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(link: usize, point: Vec3, normal: Vec3) -> Contact {
        Contact {
            link,
            point,
            normal,
        }
    }

    #[test]
    fn two_opposed_fingers_share_the_push_equally() {
        let (f, r) = balanced_forces(
            &[
                c(3, [0.02, 0.0, 0.0], [1.0, 0.0, 0.0]),
                c(15, [-0.02, 0.0, 0.0], [-1.0, 0.0, 0.0]),
            ],
            [0.0; 3],
            0.05,
            0.0,
        );
        assert!(
            (f[0][0] + 0.5).abs() < 1e-3 && (f[1][0] - 0.5).abs() < 1e-3,
            "{f:?}"
        );
        assert!(r < 1e-3, "{r}");
    }

    #[test]
    fn a_finger_pressing_toward_the_palm_is_balanced_by_the_palm() {
        // The palm below (normal -z at z = -0.02), one finger above.
        let (f, r) = balanced_forces(
            &[
                c(0, [0.0, 0.0, -0.02], [0.0, 0.0, -1.0]),
                c(6, [0.0, 0.0, 0.02], [0.0, 0.0, 1.0]),
            ],
            [0.0; 3],
            0.05,
            0.0,
        );
        // The spreading cost takes 1% off the palm's share.
        assert!(
            (f[1][2] + 1.0).abs() < 2e-2 && (f[0][2] + f[1][2]).abs() < 2e-2,
            "{f:?}"
        );
        assert!(r < 2e-2, "{r}");
    }

    #[test]
    fn a_lone_finger_cannot_balance_and_says_so() {
        // Nothing opposes it: pressing at all leaves a net force.
        let (f, r) = balanced_forces(
            &[c(3, [0.02, 0.0, 0.0], [1.0, 0.0, 0.0])],
            [0.0; 3],
            0.05,
            0.5,
        );
        assert!(f[0][0] < 0.0);
        assert!(r > -0.5 * f[0][0], "{f:?} {r}");
    }

    #[test]
    fn friction_lets_two_fingers_at_an_angle_balance() {
        // Two contacts whose normals are 30 deg off opposite: along the normals alone
        // their pushes leave a net force, within friction cones of 0.6 they cancel.
        let s = 0.5f64;
        let k = (1.0 - s * s).sqrt();
        let contacts = [
            c(3, [0.02, 0.0, 0.0], [k, s, 0.0]),
            c(15, [-0.02, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        ];
        let (_, without) = balanced_forces(&contacts, [0.0; 3], 0.05, 0.0);
        let (_, with) = balanced_forces(&contacts, [0.0; 3], 0.05, 0.6);
        assert!(without > 0.1 && with < 0.02, "{without} {with}");
    }

    #[test]
    fn the_torque_a_joint_needs_is_lever_cross_force_along_its_axis() {
        // A point 5 cm along x pushed by 2 N along -y, about z: -0.1 N m.
        let t = joint_torque(
            [0.0; 3],
            [0.0, 0.0, 1.0],
            [0.05, 0.0, 0.0],
            [0.0, -2.0, 0.0],
        );
        assert!((t + 0.1).abs() < 1e-12);
    }
}
