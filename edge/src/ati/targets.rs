//! Target resolution: the ROI `r` of a grounded target to the internal point `p_tar`.

use nalgebra::Point3;
use same_schemas::LocationKey;

use super::error::AtiError;
use super::input::OrganView;

/// The longest ROI text echoed back in `TargetInit::requested`, bytes.
pub const MAX_ROI_BYTES: usize = 128;

/// A resolved target.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// The location actually targeted (`whole` after a fallback).
    pub location: LocationKey,
    /// The ROI as requested, when its text differs from `location`.
    pub requested: Option<String>,
    /// `p_tar`, `world`, metres.
    pub p_tar: Point3<f64>,
    /// The ROI is not a landmark ARI carried for this organ: the centroid is used.
    pub fallback_to_centroid: bool,
}

/// Resolves `roi` for `organ`: `whole` (or its alias `centroid`) is the organ centroid, a
/// location key ARI carried as a landmark is that landmark, anything else falls back to the
/// centroid with `fallback_to_centroid` set.
pub fn resolve(organ: &OrganView, roi: &str) -> Result<Target, AtiError> {
    if roi.len() > MAX_ROI_BYTES {
        return Err(AtiError::RoiTooLong {
            roi: roi.chars().take(32).collect(),
            max: MAX_ROI_BYTES,
        });
    }
    let key = LocationKey::new(roi);
    let landmark = key
        .as_ref()
        .filter(|k| !k.is_whole())
        .and_then(|k| organ.landmark(k).map(|p| (k.clone(), *p)));
    let is_whole = key.as_ref().is_some_and(LocationKey::is_whole);
    let (location, p_tar) = landmark.unwrap_or((LocationKey::WHOLE, *organ.centroid()));
    Ok(Target {
        requested: (roi != location.as_str()).then(|| roi.to_owned()),
        fallback_to_centroid: location.is_whole() && !is_whole,
        location,
        p_tar,
    })
}
