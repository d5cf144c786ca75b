//! The organ-wise linear regressors `f(x) = W x + b` for `Δc` and `ℓ` (paper, Supplementary
//! Methods): ordinary least squares (the default) or ridge, `min Σ‖y − (W x + b)‖² + λ‖W‖_F²`,
//! with every sample pooled (the paper's) or the slope learned within each real subject
//! ([`Pooling`]).
//!
//! Both fit on centred data, so the intercept is never penalised: `W` solves the centred
//! problem and `b = ȳ − W x̄` (for [`Pooling::WithinSubject`], the centring and `(x̄, ȳ)` are
//! per real subject). OLS uses the SVD pseudo-inverse, which gives the minimum-norm
//! `W` when there are fewer samples than features or the features are collinear (singular
//! values below `max(n, p) · 1e-12 · σ_max` count as zero); ridge solves the normal equations
//! `(XᵀX + λI) Wᵀ = XᵀY` by Cholesky.

use nalgebra::{DMatrix, DVector, SMatrix, SVector, Vector3};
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

    /// Fits `y ≈ W x + b` on paired samples (at least one); `groups[i]` names the real
    /// subject behind sample `i` (see [`Pooling`]).
    pub fn fit(
        x: &[Features],
        y: &[Vector3<f64>],
        groups: &[&str],
        method: Method,
        pooling: Pooling,
    ) -> Result<Self, AriError> {
        let m = DynLinearModel::fit_with(&dynamic(x), &dynamic(y), groups, method, pooling)?;
        if m.weights.ncols() != FEATURE_DIM || m.weights.nrows() != 3 {
            return Err(AriError::Training {
                organ: String::new(),
                message: format!(
                    "features of {} values, not {FEATURE_DIM}",
                    m.weights.ncols()
                ),
            });
        }
        Ok(LinearModel {
            weights: SMatrix::from_fn(|i, j| m.weights[(i, j)]),
            bias: Vector3::new(m.bias[0], m.bias[1], m.bias[2]),
        })
    }
}

/// Fixed-size vectors as dynamic ones.
fn dynamic<const D: usize>(v: &[SVector<f64, D>]) -> Vec<DVector<f64>> {
    v.iter()
        .map(|v| DVector::from_column_slice(v.as_slice()))
        .collect()
}

/// How the samples of one real subject (a real subject and the synthetic subjects made
/// from it) enter the fit.
///
/// The virtual population copies each real subject's anatomy onto sampled bodies, so a
/// training set of `G` real subjects holds `G` independent anatomies however many samples
/// it has. Pooled, the differences between those `G` anatomies are read as effects of the
/// features: with `G` = 2 or 3 the slope along the line that joins their features is fitted
/// to two or three points, and extrapolates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pooling {
    /// Every sample counts alike: `W` and `b` from the data centred on its overall mean
    /// (the paper's regression).
    #[default]
    Pooled,
    /// The fixed-effects (within-subject) estimator: `W` from the data centred on each real
    /// subject's own mean, so it learns only how a subject's organs move with its body
    /// across the synthetic variation of that subject; `b = mean_g(ȳ_g) − W mean_g(x̄_g)`
    /// weighs every real subject alike. The prediction is each real subject's mean anatomy
    /// carried along `W` to the new features, averaged over the subjects. With a single real
    /// subject it is [`Pooling::Pooled`]; with real subjects only (no synthetic ones) `W` is
    /// zero and the prediction their mean.
    WithinSubject,
}

/// A fitted `f(x) = W x + b` of any input and output size. [`LinearModel`] is the 10-d
/// feature case; the ARI evaluation's baselines use it on their own features. With no input
/// features it is the mean of `y`.
#[derive(Debug, Clone, PartialEq)]
pub struct DynLinearModel {
    /// `W`, outputs × inputs.
    pub weights: DMatrix<f64>,
    pub bias: DVector<f64>,
}

/// The means that centre the data: per sample, the mean of its group it is centred on, and
/// the point `(x̄, ȳ)` the intercept passes through, the mean of the group means.
/// [`Pooling::Pooled`] is one group of every sample.
struct Centring {
    x: Vec<DVector<f64>>,
    y: Vec<DVector<f64>>,
    x_mean: DVector<f64>,
    y_mean: DVector<f64>,
}

fn mean<'a>(v: impl Iterator<Item = &'a DVector<f64>>, len: usize) -> DVector<f64> {
    let (sum, n) = v.fold((DVector::zeros(len), 0usize), |(a, n), b| (a + b, n + 1));
    sum / n.max(1) as f64
}

fn centring(x: &[DVector<f64>], y: &[DVector<f64>], groups: &[&str], pooling: Pooling) -> Centring {
    let (p, q) = (x[0].len(), y[0].len());
    let group = |i: usize| match pooling {
        Pooling::Pooled => "",
        Pooling::WithinSubject => groups[i],
    };
    let mut names: Vec<&str> = (0..x.len()).map(group).collect();
    names.sort_unstable();
    names.dedup();
    let means: Vec<(DVector<f64>, DVector<f64>)> = names
        .iter()
        .map(|&g| {
            let members = || (0..x.len()).filter(move |&i| group(i) == g);
            (
                mean(members().map(|i| &x[i]), p),
                mean(members().map(|i| &y[i]), q),
            )
        })
        .collect();
    let of = |i: usize| &means[names.binary_search(&group(i)).unwrap_or(0)];
    Centring {
        x: (0..x.len()).map(|i| of(i).0.clone()).collect(),
        y: (0..y.len()).map(|i| of(i).1.clone()).collect(),
        x_mean: mean(means.iter().map(|m| &m.0), p),
        y_mean: mean(means.iter().map(|m| &m.1), q),
    }
}

impl DynLinearModel {
    /// Fits `y ≈ W x + b` with ridge penalty `lambda` (> 0) on paired samples of equal
    /// sizes (at least one), every sample counting alike.
    pub fn fit(x: &[DVector<f64>], y: &[DVector<f64>], lambda: f64) -> Result<Self, AriError> {
        let groups = vec![""; x.len()];
        Self::fit_with(x, y, &groups, Method::Ridge { lambda }, Pooling::Pooled)
    }

    /// Fits `y ≈ W x + b` on paired samples of equal sizes (at least one) by `method`;
    /// `groups[i]` names the real subject behind sample `i` (see [`Pooling`]).
    pub fn fit_with(
        x: &[DVector<f64>],
        y: &[DVector<f64>],
        groups: &[&str],
        method: Method,
        pooling: Pooling,
    ) -> Result<Self, AriError> {
        let err = |message: String| AriError::Training {
            organ: String::new(),
            message,
        };
        let n = x.len();
        if n == 0 || n != y.len() || n != groups.len() {
            return Err(err(format!(
                "regression needs paired samples, got {n}, {} and {} groups",
                y.len(),
                groups.len()
            )));
        }
        let (p, q) = (x[0].len(), y[0].len());
        if x.iter().any(|v| v.len() != p) || y.iter().any(|v| v.len() != q) {
            return Err(err("samples of different sizes".into()));
        }
        let c = centring(x, y, groups, pooling);
        if p == 0 {
            return Ok(DynLinearModel {
                weights: DMatrix::zeros(q, 0),
                bias: c.y_mean,
            });
        }
        let xc = DMatrix::from_fn(n, p, |i, j| x[i][j] - c.x[i][j]);
        let yc = DMatrix::from_fn(n, q, |i, j| y[i][j] - c.y[i][j]);
        let w_t: DMatrix<f64> = match method {
            Method::Ols => {
                // The SVD is taken of the tall orientation (pinv(X) = pinv(Xᵀ)ᵀ), which
                // nalgebra handles accurately for either shape of the data.
                let svd_err = |e: &str| err(format!("OLS: {e}"));
                let largest = xc.singular_values().max();
                if largest == 0.0 {
                    DMatrix::zeros(p, q)
                } else {
                    let tol = largest * 1e-12 * n.max(p) as f64;
                    let pinv = if n >= p {
                        xc.pseudo_inverse(tol).map_err(svd_err)?
                    } else {
                        xc.transpose()
                            .pseudo_inverse(tol)
                            .map_err(svd_err)?
                            .transpose()
                    };
                    pinv * yc
                }
            }
            Method::Ridge { lambda } => {
                if !(lambda.is_finite() && lambda > 0.0) {
                    return Err(err(format!("ridge lambda must be > 0, got {lambda}")));
                }
                let xt = xc.transpose();
                let gram = &xt * &xc + DMatrix::identity(p, p) * lambda;
                let chol = gram.cholesky().ok_or_else(|| {
                    err("ridge normal equations are not positive definite".into())
                })?;
                chol.solve(&(xt * yc))
            }
        };
        let weights = w_t.transpose();
        let bias = &c.y_mean - &weights * &c.x_mean;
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

    fn ungrouped(n: usize) -> Vec<&'static str> {
        vec![""; n]
    }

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
        let fit =
            LinearModel::fit(&x, &y, &ungrouped(x.len()), Method::Ols, Pooling::Pooled).unwrap();
        assert!((fit.weights - truth.weights).norm() < 1e-9);
        assert!((fit.bias - truth.bias).norm() < 1e-9);
    }

    #[test]
    fn ridge_shrinks_and_tends_to_ols() {
        let (x, y, truth) = exact_linear_data(30);
        let small = LinearModel::fit(
            &x,
            &y,
            &ungrouped(x.len()),
            Method::Ridge { lambda: 1e-10 },
            Pooling::Pooled,
        )
        .unwrap();
        assert!((small.weights - truth.weights).norm() < 1e-6);
        let big = LinearModel::fit(
            &x,
            &y,
            &ungrouped(x.len()),
            Method::Ridge { lambda: 1e6 },
            Pooling::Pooled,
        )
        .unwrap();
        assert!(big.weights.norm() < 1e-3 * truth.weights.norm());
        // A huge penalty leaves the mean: b → ȳ.
        let y_mean = y.iter().sum::<Vector3<f64>>() / y.len() as f64;
        let x_mean = x.iter().sum::<Features>() / x.len() as f64;
        assert!((big.predict(&x_mean) - y_mean).norm() < 1e-9);
        assert!(
            LinearModel::fit(
                &x,
                &y,
                &ungrouped(x.len()),
                Method::Ridge { lambda: 0.0 },
                Pooling::Pooled,
            )
            .is_err()
        );
    }

    #[test]
    fn dynamic_ridge_matches_the_fixed_ridge_and_reduces_to_the_mean() {
        let (x, y, _) = exact_linear_data(30);
        let fixed = LinearModel::fit(
            &x,
            &y,
            &ungrouped(x.len()),
            Method::Ridge { lambda: 1e-3 },
            Pooling::Pooled,
        )
        .unwrap();
        let (dx, dy) = (super::dynamic(&x), super::dynamic(&y));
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
        let fit =
            LinearModel::fit(&x, &y, &ungrouped(x.len()), Method::Ols, Pooling::Pooled).unwrap();
        for (xi, yi) in x.iter().zip(&y) {
            let err = (fit.predict(xi) - yi).norm();
            assert!(err < 1e-9, "{err}");
        }
        let one = LinearModel::fit(&x[..1], &y[..1], &[""], Method::Ols, Pooling::Pooled).unwrap();
        assert_eq!(one.weights, SMatrix::<f64, 3, FEATURE_DIM>::zeros());
        assert!((one.bias - y[0]).norm() < 1e-15);
    }

    #[test]
    fn within_subject_pooling_learns_the_slope_inside_each_subject() {
        // Two "real subjects", each with its synthetic copies on one exact line of slope
        // `truth.weights`, offset from each other by an anatomy difference that no feature
        // explains.
        let (x, y_line, truth) = exact_linear_data(20);
        let offset = Vector3::new(0.05, -0.03, 0.02);
        let groups: Vec<&str> = (0..20).map(|i| if i < 10 { "a" } else { "b" }).collect();
        let y: Vec<Vector3<f64>> = y_line
            .iter()
            .enumerate()
            .map(|(i, v)| if i < 10 { v + offset } else { *v })
            .collect();
        let within =
            LinearModel::fit(&x, &y, &groups, Method::Ols, Pooling::WithinSubject).unwrap();
        assert!((within.weights - truth.weights).norm() < 1e-9);
        // b weighs both subjects alike: the truth's bias plus half the offset.
        assert!((within.bias - (truth.bias + offset / 2.0)).norm() < 1e-9);
        // Pooled, the offset between the subjects leaks into the slope.
        let pooled = LinearModel::fit(&x, &y, &groups, Method::Ols, Pooling::Pooled).unwrap();
        assert!((pooled.weights - truth.weights).norm() > 1e-3);
        // One subject: within-subject is the pooled fit.
        let one = vec!["a"; 20];
        let a = LinearModel::fit(&x, &y, &one, Method::Ols, Pooling::WithinSubject).unwrap();
        let b = LinearModel::fit(&x, &y, &one, Method::Ols, Pooling::Pooled).unwrap();
        assert!((a.weights - b.weights).norm() < 1e-12 && (a.bias - b.bias).norm() < 1e-12);
        // Real subjects only (one sample each): no slope, the mean of the subjects.
        let singles: Vec<String> = (0..20).map(|i| i.to_string()).collect();
        let singles: Vec<&str> = singles.iter().map(String::as_str).collect();
        let m = LinearModel::fit(&x, &y, &singles, Method::Ols, Pooling::WithinSubject).unwrap();
        assert_eq!(m.weights, SMatrix::<f64, 3, FEATURE_DIM>::zeros());
        let mean = y.iter().sum::<Vector3<f64>>() / 20.0;
        assert!((m.bias - mean).norm() < 1e-12);
        assert!(LinearModel::fit(&x, &y, &groups[..3], Method::Ols, Pooling::Pooled).is_err());
    }
}
