//! Comparison of message content (never the envelope: see `same_schemas::codec::content`),
//! reporting the first difference as a JSON path with both values.
//!
//! Two modes:
//! - [`Tolerance::Exact`]: bit for bit. Numbers are equal when they are the same JSON
//!   number: integers by value, floats by their bits (so `0.0` differs from `-0.0`, and `1`
//!   from `1.0`).
//! - [`Tolerance::Float`]: two numbers of which at least one is a float are equal when
//!   `|a - b| <= abs` or `|a - b| <= rel * max(|a|, |b|)`. Two integers (ids, counts,
//!   nanosecond times) are still compared exactly.
//!
//! Object members are visited in sorted key order, array elements in order, so "first" is
//! well defined.

use serde::Serialize;
use serde_json::Value;

/// How numbers are compared.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tolerance {
    /// Bit-for-bit equality.
    Exact,
    /// Absolute and relative float tolerance (see the module doc).
    Float {
        /// Absolute tolerance, in the unit of the field (metres, radians, ...).
        abs: f64,
        /// Relative tolerance, dimensionless.
        rel: f64,
    },
}

/// A tolerance that is negative or not finite.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("tolerances must be finite and non-negative (abs {abs}, rel {rel})")]
pub struct BadTolerance {
    pub abs: f64,
    pub rel: f64,
}

impl Tolerance {
    /// A float tolerance; both parts finite and non-negative.
    pub fn float(abs: f64, rel: f64) -> Result<Self, BadTolerance> {
        let ok = |x: f64| x.is_finite() && x >= 0.0;
        if ok(abs) && ok(rel) {
            Ok(Tolerance::Float { abs, rel })
        } else {
            Err(BadTolerance { abs, rel })
        }
    }

    fn numbers_equal(self, a: &serde_json::Number, b: &serde_json::Number) -> bool {
        if let (Some(x), Some(y)) = (a.as_i64(), b.as_i64()) {
            return x == y;
        }
        if let (Some(x), Some(y)) = (a.as_u64(), b.as_u64()) {
            return x == y;
        }
        let is_int = |n: &serde_json::Number| n.is_i64() || n.is_u64();
        match self {
            Tolerance::Exact => {
                !is_int(a)
                    && !is_int(b)
                    && a.as_f64().map(f64::to_bits) == b.as_f64().map(f64::to_bits)
            }
            Tolerance::Float { abs, rel } => {
                if is_int(a) && is_int(b) {
                    return false; // different integers (one beyond i64, one negative)
                }
                match (a.as_f64(), b.as_f64()) {
                    (Some(x), Some(y)) => {
                        let d = (x - y).abs();
                        x == y || d <= abs || d <= rel * x.abs().max(y.abs())
                    }
                    _ => false,
                }
            }
        }
    }
}

/// The first place two values differ.
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    /// JSON path from the content's root, for example `$.targets[0].p_tar[2]`.
    pub path: String,
    /// The left value there; `None` when the left side lacks the member or element.
    pub left: Option<Value>,
    /// The right value there; `None` when the right side lacks it.
    pub right: Option<Value>,
}

/// The result of a comparison, naming the mode that applied.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    pub mode: Tolerance,
    /// `None` when the two are equal under `mode`.
    pub difference: Option<Difference>,
}

impl Comparison {
    /// Whether the two are equal under the mode.
    pub fn is_equal(&self) -> bool {
        self.difference.is_none()
    }
}

/// Compares the content (the JSON without the envelope) of two messages.
pub fn compare_content<A: Serialize, B: Serialize>(
    left: &A,
    right: &B,
    mode: Tolerance,
) -> Comparison {
    compare_values(
        &same_schemas::codec::content(left),
        &same_schemas::codec::content(right),
        mode,
    )
}

/// Compares two JSON values.
pub fn compare_values(left: &Value, right: &Value, mode: Tolerance) -> Comparison {
    let mut path = String::from("$");
    Comparison {
        mode,
        difference: first_difference(left, right, mode, &mut path),
    }
}

fn first_difference(
    a: &Value,
    b: &Value,
    mode: Tolerance,
    path: &mut String,
) -> Option<Difference> {
    let here = |path: &str, a: Option<&Value>, b: Option<&Value>| {
        Some(Difference {
            path: path.to_owned(),
            left: a.cloned(),
            right: b.cloned(),
        })
    };
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            for key in keys {
                let len = path.len();
                push_member(path, key);
                let found = match (x.get(key), y.get(key)) {
                    (Some(u), Some(v)) => first_difference(u, v, mode, path),
                    (u, v) => here(path, u, v),
                };
                path.truncate(len);
                if found.is_some() {
                    return found;
                }
            }
            None
        }
        (Value::Array(x), Value::Array(y)) => {
            for i in 0..x.len().max(y.len()) {
                let len = path.len();
                path.push_str(&format!("[{i}]"));
                let found = match (x.get(i), y.get(i)) {
                    (Some(u), Some(v)) => first_difference(u, v, mode, path),
                    (u, v) => here(path, u, v),
                };
                path.truncate(len);
                if found.is_some() {
                    return found;
                }
            }
            None
        }
        (Value::Number(x), Value::Number(y)) => {
            if mode.numbers_equal(x, y) {
                None
            } else {
                here(path, Some(a), Some(b))
            }
        }
        _ if a == b => None,
        _ => here(path, Some(a), Some(b)),
    }
}

/// Appends `.key`, or `["key"]` when the key is not an identifier.
fn push_member(path: &mut String, key: &str) {
    let ident = key
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && key.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if ident {
        path.push('.');
        path.push_str(key);
    } else {
        path.push('[');
        path.push_str(&Value::String(key.to_owned()).to_string());
        path.push(']');
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn reports_the_first_difference_with_its_path() {
        let a = json!({ "b": [1.0, 2.0, { "c": 3.0 }], "a": "x" });
        let b = json!({ "b": [1.0, 2.0, { "c": 3.5 }], "a": "x" });
        let c = compare_values(&a, &b, Tolerance::Exact);
        assert_eq!(c.mode, Tolerance::Exact);
        assert_eq!(
            c.difference,
            Some(Difference {
                path: "$.b[2].c".into(),
                left: Some(json!(3.0)),
                right: Some(json!(3.5))
            })
        );
    }

    #[test]
    fn missing_members_and_elements() {
        let c = compare_values(
            &json!({ "a": [1] }),
            &json!({ "a": [1, 2], "z": 0 }),
            Tolerance::Exact,
        );
        assert_eq!(
            c.difference,
            Some(Difference {
                path: "$.a[1]".into(),
                left: None,
                right: Some(json!(2))
            })
        );
        let c = compare_values(&json!({ "odd key": 1 }), &json!({}), Tolerance::Exact);
        assert_eq!(
            c.difference.map(|d| d.path),
            Some("$[\"odd key\"]".to_owned())
        );
    }

    #[test]
    fn exact_is_bit_for_bit() {
        let eq = |a: Value, b: Value| compare_values(&a, &b, Tolerance::Exact).is_equal();
        assert!(eq(json!(0.1), json!(0.1)));
        assert!(!eq(json!(0.0), json!(-0.0)));
        assert!(!eq(json!(1), json!(1.0)));
        assert!(!eq(json!(0.1), json!(f64::from_bits(0.1f64.to_bits() + 1))));
        assert!(eq(json!(u64::MAX), json!(u64::MAX)));
    }

    #[test]
    fn float_tolerance_applies_to_floats_only() {
        let t = Tolerance::float(1e-6, 1e-9).unwrap();
        let eq = |a: Value, b: Value| compare_values(&a, &b, t).is_equal();
        assert!(eq(json!(1.0), json!(1.0000005)));
        assert!(!eq(json!(1.0), json!(1.00001)));
        assert!(eq(json!(0.1), json!(f64::from_bits(0.1f64.to_bits() + 1))));
        assert!(eq(json!(2e9), json!(2e9 + 1.0))); // relative: 1 <= 1e-9 * 2e9
        assert!(!eq(
            json!(1_000_000_000_000u64),
            json!(1_000_000_000_001u64)
        ));
        assert!(eq(json!(1), json!(1.0)));
        assert!(Tolerance::float(-1.0, 0.0).is_err());
        assert!(Tolerance::float(0.0, f64::NAN).is_err());
    }
}
