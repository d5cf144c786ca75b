//! A small box-constrained Levenberg–Marquardt solver with forward-difference Jacobians.

use nalgebra::{DMatrix, DVector};

use super::FitError;

/// Initial damping, relative to the diagonal of `JᵀJ`.
const INITIAL_DAMPING: f64 = 1e-3;
/// Relative decrease of the cost below which the solve has converged.
const COST_TOLERANCE: f64 = 1e-7;
/// Rejected steps tried per iteration before giving up.
const MAX_REJECTIONS: usize = 8;

/// A least-squares problem `min ½‖r(x)‖²`.
pub(super) trait Residuals {
    /// `r(x)`.
    fn residuals(&mut self, x: &DVector<f64>) -> Result<DVector<f64>, FitError>;
}

/// What a solve did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Report {
    pub iterations: u32,
    pub converged: bool,
    /// `½‖r‖²` at the solution.
    pub cost: f64,
}

fn cost(r: &DVector<f64>) -> Result<f64, FitError> {
    let c = 0.5 * r.norm_squared();
    if c.is_finite() {
        Ok(c)
    } else {
        Err(FitError::Diverged)
    }
}

/// Runs at most `max_iterations` Levenberg–Marquardt iterations from `x` (updated in
/// place), keeping every parameter within `bounds` by projection; a parameter at a bound
/// whose descent direction points outward is held there for the iteration. The Jacobian is taken by
/// forward differences of `steps`, stepping backward at an upper bound. Deterministic.
pub(super) fn minimise(
    problem: &mut impl Residuals,
    x: &mut DVector<f64>,
    steps: &DVector<f64>,
    bounds: &[(f64, f64)],
    max_iterations: u32,
) -> Result<Report, FitError> {
    let clamp = |x: &mut DVector<f64>| {
        for (v, (lo, hi)) in x.iter_mut().zip(bounds) {
            *v = v.clamp(*lo, *hi);
        }
    };
    clamp(x);
    let mut r = problem.residuals(x)?;
    let mut c = cost(&r)?;
    let mut damping = INITIAL_DAMPING;
    let mut report = Report {
        iterations: 0,
        converged: false,
        cost: c,
    };
    let n = x.len();
    while report.iterations < max_iterations {
        report.iterations += 1;
        let mut jac = DMatrix::zeros(r.len(), n);
        for k in 0..n {
            let h = if x[k] + steps[k] > bounds[k].1 {
                -steps[k]
            } else {
                steps[k]
            };
            let mut xk = x.clone();
            xk[k] += h;
            let rk = problem.residuals(&xk)?;
            jac.set_column(k, &((rk - &r) / h));
        }
        let mut jtj = jac.transpose() * &jac;
        let mut g = jac.transpose() * &r;
        // Active set: a parameter at a bound whose descent direction points out stays put.
        for i in 0..n {
            let (lo, hi) = bounds[i];
            if (x[i] >= hi && g[i] < 0.0) || (x[i] <= lo && g[i] > 0.0) {
                jtj.row_mut(i).fill(0.0);
                jtj.column_mut(i).fill(0.0);
                jtj[(i, i)] = 1.0;
                g[i] = 0.0;
            }
        }
        let mut accepted = false;
        for _ in 0..MAX_REJECTIONS {
            let mut a = jtj.clone();
            for i in 0..n {
                a[(i, i)] += damping * jtj[(i, i)].max(1e-9);
            }
            let Some(chol) = a.cholesky() else {
                damping *= 10.0;
                continue;
            };
            let mut trial = &*x - chol.solve(&g);
            clamp(&mut trial);
            let rt = problem.residuals(&trial)?;
            let ct = cost(&rt)?;
            if ct < c {
                let decrease = (c - ct) / c.max(f64::MIN_POSITIVE);
                *x = trial;
                r = rt;
                c = ct;
                damping = (damping / 3.0).max(1e-9);
                accepted = true;
                if decrease < COST_TOLERANCE {
                    report.converged = true;
                }
                break;
            }
            damping *= 4.0;
        }
        report.cost = c;
        if !accepted {
            // No step lowers the cost: a (local) minimum within the damping's reach.
            report.converged = true;
        }
        if report.converged {
            break;
        }
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rosenbrock as residuals `(1 − x, 10 (y − x²))`.
    struct Rosenbrock;

    impl Residuals for Rosenbrock {
        fn residuals(&mut self, x: &DVector<f64>) -> Result<DVector<f64>, FitError> {
            Ok(DVector::from_vec(vec![
                1.0 - x[0],
                10.0 * (x[1] - x[0] * x[0]),
            ]))
        }
    }

    #[test]
    fn solves_rosenbrock_and_respects_bounds() {
        let steps = DVector::from_element(2, 1e-7);
        let free = [(f64::NEG_INFINITY, f64::INFINITY); 2];
        let mut x = DVector::from_vec(vec![-1.2, 1.0]);
        let report = minimise(&mut Rosenbrock, &mut x, &steps, &free, 200).unwrap();
        assert!(report.converged);
        assert!(
            (x[0] - 1.0).abs() < 1e-4 && (x[1] - 1.0).abs() < 1e-4,
            "{x}"
        );
        let boxed = [(-2.0, 0.5), (f64::NEG_INFINITY, f64::INFINITY)];
        let mut x = DVector::from_vec(vec![-1.2, 1.0]);
        minimise(&mut Rosenbrock, &mut x, &steps, &boxed, 200).unwrap();
        assert!(
            (x[0] - 0.5).abs() < 1e-6 && (x[1] - 0.25).abs() < 1e-4,
            "{x}"
        );
    }
}
