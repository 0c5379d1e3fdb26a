//! L-BFGS as `torch.optim.LBFGS` runs it without a line search (G-HOP's field -> pose
//! fit: lr 0.1, 20 iterations): the two-loop recursion over the last `history` curvature
//! pairs, a first step of `min(1, 1/|g|_1) lr` and `lr` after, and torch's stopping
//! tests. On a flat parameter vector with a closure giving the loss and its gradient.

/// Settings, with torch's defaults but for `lr` and `max_iter`.
#[derive(Clone, Copy, Debug)]
pub struct Lbfgs {
    pub lr: f64,
    pub max_iter: usize,
    pub history: usize,
    pub tolerance_grad: f64,
    pub tolerance_change: f64,
}

impl Default for Lbfgs {
    fn default() -> Self {
        Lbfgs {
            lr: 1.0,
            max_iter: 20,
            history: 100,
            tolerance_grad: 1e-7,
            tolerance_change: 1e-9,
        }
    }
}

/// What a run did.
#[derive(Clone, Debug)]
pub struct LbfgsReport {
    /// Loss at the start and at the last evaluation.
    pub first_loss: f64,
    pub last_loss: f64,
    /// Closure evaluations.
    pub evaluations: usize,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl Lbfgs {
    /// One `optimizer.step(closure)` of torch: up to `max_iter` iterations on `x`.
    pub fn minimise<E>(
        &self,
        x: &mut [f64],
        mut f: impl FnMut(&[f64]) -> Result<(f64, Vec<f64>), E>,
    ) -> Result<LbfgsReport, E> {
        let max_abs = |v: &[f64]| v.iter().fold(0.0f64, |m, a| m.max(a.abs()));
        let (mut loss, mut g) = f(x)?;
        let mut report = LbfgsReport {
            first_loss: loss,
            last_loss: loss,
            evaluations: 1,
        };
        if max_abs(&g) <= self.tolerance_grad {
            return Ok(report);
        }
        let n = x.len();
        let mut s_hist: Vec<Vec<f64>> = Vec::new();
        let mut y_hist: Vec<Vec<f64>> = Vec::new();
        let mut d = vec![0.0; n];
        let mut t = 0.0;
        let mut prev_g: Vec<f64> = Vec::new();
        for it in 1..=self.max_iter {
            if it == 1 {
                d = g.iter().map(|v| -v).collect();
            } else {
                let y: Vec<f64> = g.iter().zip(&prev_g).map(|(a, b)| a - b).collect();
                let s: Vec<f64> = d.iter().map(|v| v * t).collect();
                let ys = dot(&y, &s);
                if ys > 1e-10 {
                    if s_hist.len() == self.history {
                        s_hist.remove(0);
                        y_hist.remove(0);
                    }
                    s_hist.push(s);
                    y_hist.push(y);
                }
                let h_diag = match y_hist.last() {
                    Some(y) => dot(s_hist.last().unwrap(), y) / dot(y, y),
                    None => 1.0,
                };
                let mut q: Vec<f64> = g.iter().map(|v| -v).collect();
                let mut al = vec![0.0; s_hist.len()];
                for i in (0..s_hist.len()).rev() {
                    let ro = 1.0 / dot(&y_hist[i], &s_hist[i]);
                    al[i] = ro * dot(&s_hist[i], &q);
                    for (qk, yk) in q.iter_mut().zip(&y_hist[i]) {
                        *qk -= al[i] * yk;
                    }
                }
                let mut r: Vec<f64> = q.iter().map(|v| v * h_diag).collect();
                for i in 0..s_hist.len() {
                    let ro = 1.0 / dot(&y_hist[i], &s_hist[i]);
                    let be = ro * dot(&y_hist[i], &r);
                    for (rk, sk) in r.iter_mut().zip(&s_hist[i]) {
                        *rk += sk * (al[i] - be);
                    }
                }
                d = r;
            }
            prev_g = g.clone();
            let prev_loss = loss;
            t = if it == 1 {
                let l1: f64 = g.iter().map(|v| v.abs()).sum();
                (1.0f64).min(1.0 / l1) * self.lr
            } else {
                self.lr
            };
            if dot(&g, &d) > -self.tolerance_change {
                break;
            }
            for (xk, dk) in x.iter_mut().zip(&d) {
                *xk += t * dk;
            }
            if it == self.max_iter {
                break;
            }
            (loss, g) = f(x)?;
            report.evaluations += 1;
            report.last_loss = loss;
            if max_abs(&g) <= self.tolerance_grad
                || max_abs(&d) * t <= self.tolerance_change
                || (loss - prev_loss).abs() < self.tolerance_change
            {
                break;
            }
        }
        Ok(report)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a convex quadratic with lr 1, L-BFGS reaches the minimum (to rounding) within
    /// a few more iterations than the dimension (torch's change tolerance
    /// would stop it at ~1e-5: turned off here).
    #[test]
    fn solves_a_quadratic() {
        // f = 0.5 x^T A x - b^T x, A = diag(1, 4, 9) + off-diagonals (SPD).
        let a = [[2.0, 0.5, 0.0], [0.5, 4.0, 1.0], [0.0, 1.0, 9.0]];
        let b = [1.0, -2.0, 3.0];
        let f = |x: &[f64]| -> Result<(f64, Vec<f64>), ()> {
            let ax: Vec<f64> = (0..3).map(|i| dot(&a[i], x)).collect();
            Ok((
                0.5 * dot(x, &ax) - dot(&b, x),
                (0..3).map(|i| ax[i] - b[i]).collect(),
            ))
        };
        let mut x = vec![0.0; 3];
        let opt = Lbfgs {
            max_iter: 30,
            tolerance_change: 1e-20,
            ..Default::default()
        };
        opt.minimise(&mut x, f).unwrap();
        // Solution of A x = b by Cramer's rule.
        let det = |m: [[f64; 3]; 3]| {
            m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
        };
        let d = det(a);
        for k in 0..3 {
            let mut m = a;
            for i in 0..3 {
                m[i][k] = b[i];
            }
            assert!((x[k] - det(m) / d).abs() < 1e-6, "{x:?}");
        }
    }

    /// The first step is `min(1, 1/|g|_1) lr` along -g, as torch's.
    #[test]
    fn first_step_is_torchs() {
        let f = |x: &[f64]| -> Result<(f64, Vec<f64>), ()> {
            Ok((x[0] * x[0] + x[1] * x[1], vec![2.0 * x[0], 2.0 * x[1]]))
        };
        let mut x = vec![3.0, -1.0];
        let opt = Lbfgs {
            lr: 0.1,
            max_iter: 1,
            ..Default::default()
        };
        opt.minimise(&mut x, f).unwrap();
        // g = (6, -2), |g|_1 = 8, t = 0.1 / 8.
        assert!((x[0] - (3.0 - 6.0 * 0.0125)).abs() < 1e-15);
        assert!((x[1] - (-1.0 + 2.0 * 0.0125)).abs() < 1e-15);
    }
}
