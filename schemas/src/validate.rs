//! The `Validate` trait and the checks that messages are built from.

use crate::error::{ValidationError, Violation};
use crate::limits;

/// A value that can check the rules of its schema beyond its JSON shape.
pub trait Validate {
    /// Checks every rule; the error names the first failing field.
    fn validate(&self) -> Result<(), ValidationError>;
}

impl<T: Validate> Validate for Option<T> {
    fn validate(&self) -> Result<(), ValidationError> {
        self.as_ref().map_or(Ok(()), Validate::validate)
    }
}

/// Validates every element of a slice, with the element's index in the error path, and
/// enforces a maximum count.
pub fn each<T: Validate>(items: &[T], max: usize) -> Result<(), ValidationError> {
    count(items.len(), max)?;
    for (i, item) in items.iter().enumerate() {
        item.validate().map_err(|e| e.in_index(i))?;
    }
    Ok(())
}

/// Fails when `len` exceeds `max`.
pub fn count(len: usize, max: usize) -> Result<(), ValidationError> {
    if len > max {
        return Err(ValidationError::new(Violation::TooMany { len, max }));
    }
    Ok(())
}

/// A finite number.
pub fn finite(x: f64) -> Result<(), ValidationError> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(ValidationError::new(Violation::NonFinite))
    }
}

/// A finite number within `[min, max]`.
pub fn in_range(x: f64, min: f64, max: f64) -> Result<(), ValidationError> {
    finite(x)?;
    if x < min || x > max {
        return Err(ValidationError::new(Violation::OutOfRange {
            value: x,
            min,
            max,
        }));
    }
    Ok(())
}

/// Every component finite.
pub fn finite_all(xs: &[f64]) -> Result<(), ValidationError> {
    for (i, x) in xs.iter().enumerate() {
        finite(*x).map_err(|e| e.in_index(i))?;
    }
    Ok(())
}

/// A point with every coordinate finite and within the geometric limit (metres).
pub fn point(p: &[f64; 3]) -> Result<(), ValidationError> {
    for (i, x) in p.iter().enumerate() {
        in_range(*x, -limits::MAX_COORD_M, limits::MAX_COORD_M).map_err(|e| e.in_index(i))?;
    }
    Ok(())
}

/// A unit vector, within [`limits::UNIT_TOL`].
pub fn unit(v: &[f64; 3]) -> Result<(), ValidationError> {
    finite_all(v)?;
    let norm = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if (norm - 1.0).abs() > limits::UNIT_TOL {
        return Err(ValidationError::new(Violation::NotUnit { norm }));
    }
    Ok(())
}

/// A text of at most `max` bytes.
pub fn text(s: &str, max: usize) -> Result<(), ValidationError> {
    if s.len() > max {
        return Err(ValidationError::new(Violation::TooLong {
            len: s.len(),
            max,
        }));
    }
    Ok(())
}

/// A non-empty text of at most `max` bytes.
pub fn non_empty_text(s: &str, max: usize) -> Result<(), ValidationError> {
    if s.trim().is_empty() {
        return Err(ValidationError::new(Violation::Empty));
    }
    text(s, max)
}

/// A symmetric positive semi-definite 3x3 matrix, row-major (a covariance).
pub fn covariance(m: &[[f64; 3]; 3]) -> Result<(), ValidationError> {
    for (i, row) in m.iter().enumerate() {
        finite_all(row).map_err(|e| e.in_index(i))?;
    }
    let scale = m
        .iter()
        .flatten()
        .fold(0.0_f64, |a, x| a.max(x.abs()))
        .max(1e-30);
    let tol = 1e-9 * scale;
    let sym = (0..3).all(|i| (0..3).all(|j| (m[i][j] - m[j][i]).abs() <= tol));
    // Sylvester's criterion on the leading minors, relaxed for semi-definiteness.
    let d1 = m[0][0];
    let d2 = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    let d3 = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    let diag_ok = (0..3).all(|i| m[i][i] >= -tol);
    if !sym || !diag_ok || d1 < -tol || d2 < -tol * scale || d3 < -tol * scale * scale {
        return Err(ValidationError::new(Violation::NotCovariance));
    }
    Ok(())
}
