//! The organ-wise linear regressors `f(x) = W x + b` for `Δc` and `ℓ` (paper, Supplementary
//! Methods): ordinary least squares (the default) or ridge, `min Σ‖y − (W x + b)‖² + λ‖W‖_F²`.
//!
//! Both fit on centred data, so the intercept is never penalised: `W` solves the centred
//! problem and `b = ȳ − W x̄`. OLS uses the SVD pseudo-inverse, which gives the minimum-norm
//! `W` when there are fewer samples than features or the features are collinear (singular
//! values below `max(n, p) · 1e-12 · σ_max` count as zero); ridge solves the normal equations
//! `(XᵀX + λI) Wᵀ = XᵀY` by Cholesky.

use nalgebra::{DMatrix, DVector, SMatrix, Vector3};
use serde::{Deserialize, Serialize};

use super::error::AriError;
use super::features::{FEATURE_DIM, Features};

/// How to fit a regressor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "method", rename_all = "snake_case")]
pub enum Method {
    Ols,
    /// Ridge with penalty `lambda` (> 0) on `‖W‖_F²`, in the squared units of `x·y`.
    Ridge {
        lambda: f64,
    },
}

/// A fitted `f(x) = W x + b` from the 10-d feature to a 3-vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearModel {
    /// `W`, 3 rows of [`FEATURE_DIM`].
    pub weights: SMatrix<f64, 3, FEATURE_DIM>,
    pub bias: Vector3<f64>,
}

/// A [`LinearModel`] as stored in the prior asset: `W` row by row, then `b`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LinearModelRows {
    pub weights: [[f64; FEATURE_DIM]; 3],
    pub bias: [f64; 3],
}

impl From<&LinearModel> for LinearModelRows {
    fn from(m: &LinearModel) -> Self {
        LinearModelRows {
            weights: std::array::from_fn(|i| std::array::from_fn(|j| m.weights[(i, j)])),
            bias: m.bias.into(),
        }
    }
}

impl From<&LinearModelRows> for LinearModel {
    fn from(r: &LinearModelRows) -> Self {
        LinearModel {
            weights: SMatrix::from_fn(|i, j| r.weights[i][j]),
            bias: Vector3::from(r.bias),
        }
    }
}

impl LinearModel {
    /// `W x + b`.
    pub fn predict(&self, x: &Features) -> Vector3<f64> {
        self.weights * x + self.bias
    }

    /// Fits `y ≈ W x + b` on paired samples (at least one).
    pub fn fit(x: &[Features], y: &[Vector3<f64>], method: Method) -> Result<Self, AriError> {
        let n = x.len();
        if n == 0 || n != y.len() {
            return Err(AriError::Training {
                organ: String::new(),
                message: format!("regression needs paired samples, got {n} and {}", y.len()),
            });
        }
        let x_mean = x.iter().sum::<Features>() / n as f64;
        let y_mean = y.iter().sum::<Vector3<f64>>() / n as f64;
        let xc = DMatrix::from_fn(n, FEATURE_DIM, |i, j| x[i][j] - x_mean[j]);
        let yc = DMatrix::from_fn(n, 3, |i, j| y[i][j] - y_mean[j]);
        let w_t: DMatrix<f64> = match method {
            Method::Ols => {
                // The SVD is taken of the tall orientation (pinv(X) = pinv(Xᵀ)ᵀ), which
                // nalgebra handles accurately for either shape of the data.
                let err = |e: &str| AriError::Training {
                    organ: String::new(),
                    message: format!("OLS: {e}"),
                };
                let tol = xc.singular_values().max() * 1e-12 * n.max(FEATURE_DIM) as f64;
                let pinv = if n >= FEATURE_DIM {
                    xc.pseudo_inverse(tol).map_err(err)?
                } else {
                    xc.transpose().pseudo_inverse(tol).map_err(err)?.transpose()
                };
                pinv * yc
            }
            Method::Ridge { lambda } => {
                if !(lambda.is_finite() && lambda > 0.0) {
                    return Err(AriError::Training {
                        organ: String::new(),
                        message: format!("ridge lambda must be > 0, got {lambda}"),
                    });
                }
                let xt = xc.transpose();
                let gram = &xt * &xc + DMatrix::identity(FEATURE_DIM, FEATURE_DIM) * lambda;
                let chol = gram.cholesky().ok_or_else(|| AriError::Training {
                    organ: String::new(),
                    message: "ridge normal equations are not positive definite".into(),
                })?;
                chol.solve(&(xt * yc))
            }
        };
        let weights = SMatrix::<f64, 3, FEATURE_DIM>::from_fn(|i, j| w_t[(j, i)]);
        Ok(LinearModel {
            weights,
            bias: y_mean - weights * x_mean,
        })
    }
}

/// A fitted `f(x) = W x + b` of any input and output size, ridge-fitted on centred data
/// exactly as [`LinearModel::fit`]'s ridge (the intercept is not penalised). Used by the
/// ARI evaluation's baselines, whose features are not `φ`. With no input features it is
/// the mean of `y`.
#[derive(Debug, Clone, PartialEq)]
pub struct DynLinearModel {
    /// `W`, outputs × inputs.
    pub weights: DMatrix<f64>,
    pub bias: DVector<f64>,
}

impl DynLinearModel {
    /// Fits `y ≈ W x + b` with ridge penalty `lambda` (> 0) on paired samples of equal
    /// sizes (at least one).
    pub fn fit(x: &[DVector<f64>], y: &[DVector<f64>], lambda: f64) -> Result<Self, AriError> {
        let err = |message: String| AriError::Training {
            organ: String::new(),
            message,
        };
        let n = x.len();
        if n == 0 || n != y.len() {
            return Err(err(format!(
                "regression needs paired samples, got {n} and {}",
                y.len()
            )));
        }
        let (p, q) = (x[0].len(), y[0].len());
        if x.iter().any(|v| v.len() != p) || y.iter().any(|v| v.len() != q) {
            return Err(err("samples of different sizes".into()));
        }
        if !(lambda.is_finite() && lambda > 0.0) {
            return Err(err(format!("ridge lambda must be > 0, got {lambda}")));
        }
        let x_mean = x.iter().fold(DVector::zeros(p), |a, v| a + v) / n as f64;
        let y_mean = y.iter().fold(DVector::zeros(q), |a, v| a + v) / n as f64;
        if p == 0 {
            return Ok(DynLinearModel {
                weights: DMatrix::zeros(q, 0),
                bias: y_mean,
            });
        }
        let xc = DMatrix::from_fn(n, p, |i, j| x[i][j] - x_mean[j]);
        let yc = DMatrix::from_fn(n, q, |i, j| y[i][j] - y_mean[j]);
        let xt = xc.transpose();
        let gram = &xt * &xc + DMatrix::identity(p, p) * lambda;
        let chol = gram
            .cholesky()
            .ok_or_else(|| err("ridge normal equations are not positive definite".into()))?;
        let weights = chol.solve(&(xt * yc)).transpose();
        let bias = &y_mean - &weights * &x_mean;
        Ok(DynLinearModel { weights, bias })
    }

    /// `W x + b`.
    pub fn predict(&self, x: &DVector<f64>) -> DVector<f64> {
        &self.weights * x + &self.bias
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exact_linear_data(n: usize) -> (Vec<Features>, Vec<Vector3<f64>>, LinearModel) {
        let truth = LinearModel {
            weights: SMatrix::from_fn(|i, j| ((i * 7 + j * 3) % 5) as f64 * 0.1 - 0.2),
            bias: Vector3::new(0.01, -0.02, 0.03),
        };
        let x: Vec<Features> = (0..n)
            .map(|k| Features::from_fn(|j, _| (((k + 1) * (j + 2)) as f64 * 0.37).sin()))
            .collect();
        let y = x.iter().map(|xi| truth.predict(xi)).collect();
        (x, y, truth)
    }

    #[test]
    fn ols_recovers_exact_linear_data() {
        let (x, y, truth) = exact_linear_data(30);
        let fit = LinearModel::fit(&x, &y, Method::Ols).unwrap();
        assert!((fit.weights - truth.weights).norm() < 1e-9);
        assert!((fit.bias - truth.bias).norm() < 1e-9);
    }

    #[test]
    fn ridge_shrinks_and_tends_to_ols() {
        let (x, y, truth) = exact_linear_data(30);
        let small = LinearModel::fit(&x, &y, Method::Ridge { lambda: 1e-10 }).unwrap();
        assert!((small.weights - truth.weights).norm() < 1e-6);
        let big = LinearModel::fit(&x, &y, Method::Ridge { lambda: 1e6 }).unwrap();
        assert!(big.weights.norm() < 1e-3 * truth.weights.norm());
        // A huge penalty leaves the mean: b → ȳ.
        let y_mean = y.iter().sum::<Vector3<f64>>() / y.len() as f64;
        let x_mean = x.iter().sum::<Features>() / x.len() as f64;
        assert!((big.predict(&x_mean) - y_mean).norm() < 1e-9);
        assert!(LinearModel::fit(&x, &y, Method::Ridge { lambda: 0.0 }).is_err());
    }

    #[test]
    fn dynamic_ridge_matches_the_fixed_ridge_and_reduces_to_the_mean() {
        let (x, y, _) = exact_linear_data(30);
        let fixed = LinearModel::fit(&x, &y, Method::Ridge { lambda: 1e-3 }).unwrap();
        let dx: Vec<DVector<f64>> = x
            .iter()
            .map(|v| DVector::from_column_slice(v.as_slice()))
            .collect();
        let dy: Vec<DVector<f64>> = y
            .iter()
            .map(|v| DVector::from_column_slice(v.as_slice()))
            .collect();
        let dynamic = DynLinearModel::fit(&dx, &dy, 1e-3).unwrap();
        for (xi, yi) in dx.iter().zip(&x) {
            let a = dynamic.predict(xi);
            let b = fixed.predict(yi);
            assert!((a - DVector::from_column_slice(b.as_slice())).norm() < 1e-9);
        }
        let none: Vec<DVector<f64>> = (0..3).map(|_| DVector::zeros(0)).collect();
        let mean = DynLinearModel::fit(&none, &dy[..3], 1e-3).unwrap();
        let want = (&dy[0] + &dy[1] + &dy[2]) / 3.0;
        assert!((mean.predict(&DVector::zeros(0)) - want).norm() < 1e-15);
        assert!(DynLinearModel::fit(&dx, &dy, 0.0).is_err());
    }

    #[test]
    fn ols_with_fewer_samples_than_features_interpolates() {
        let (x, y, _) = exact_linear_data(4);
        let fit = LinearModel::fit(&x, &y, Method::Ols).unwrap();
        for (xi, yi) in x.iter().zip(&y) {
            let err = (fit.predict(xi) - yi).norm();
            assert!(err < 1e-9, "{err}");
        }
        let one = LinearModel::fit(&x[..1], &y[..1], Method::Ols).unwrap();
        assert_eq!(one.weights, SMatrix::<f64, 3, FEATURE_DIM>::zeros());
        assert!((one.bias - y[0]).norm() < 1e-15);
    }
}
