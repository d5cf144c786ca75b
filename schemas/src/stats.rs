//! Order statistics: the one median and quantile of the workspace (evaluation tables,
//! benchmark percentiles, robust depth samples, trained bone ranges).

/// The `p`-quantile of `values` (`p` clamped to `[0, 1]`), linearly interpolated between the
/// closest ranks (R's and NumPy's default, "type 7"): `v[h⌊⌋] + (h − ⌊h⌋)(v[⌈h⌉] − v[⌊h⌋])`
/// with `h = p (n − 1)` over the sorted values. NaNs are left out; `None` when nothing is left.
pub fn quantile(values: &[f64], p: f64) -> Option<f64> {
    let mut sorted: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
    sorted.sort_by(f64::total_cmp);
    quantile_sorted(&sorted, p)
}

/// [`quantile`] of values already sorted ascending, without NaNs.
pub fn quantile_sorted(sorted: &[f64], p: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    let h = p.clamp(0.0, 1.0) * last as f64;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    Some(sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo]))
}

/// The median of `values`: [`quantile`] at one half (the mean of the two middle values when
/// there is an even number of them). `None` when empty.
pub fn median(values: impl IntoIterator<Item = f64>) -> Option<f64> {
    let values: Vec<f64> = values.into_iter().collect();
    quantile(&values, 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_between_ranks() {
        assert_eq!(median([3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median([4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median([]), None);
        assert_eq!(median([f64::NAN]), None);
        let v = [10.0, 0.0, 20.0, f64::NAN, 30.0, 40.0];
        assert_eq!(quantile(&v, 0.0), Some(0.0));
        assert_eq!(quantile(&v, 1.0), Some(40.0));
        assert_eq!(quantile(&v, 0.9), Some(36.0));
        assert_eq!(quantile(&v, 7.0), Some(40.0));
        assert_eq!(quantile_sorted(&[5.0], 0.3), Some(5.0));
    }
}
