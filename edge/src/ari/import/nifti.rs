//! NIfTI-1 label maps, read with the `nifti` crate, as a [`LabelVolume`] in the cohort frame.
//!
//! The voxel-to-world map is the file's own affine: the sform when `sform_code > 0`, else the
//! qform quaternion (NIfTI-1 method 2), else the scaled grid of method 1. The NIfTI world is
//! RAS+ in the unit of `xyzt_units` (millimetres when unset). It is converted to the cohort
//! frame: metres, +x the subject's left, +y superior, +z anterior (`x = −R, y = S, z = A`).
//! No orientation is ever assumed from the voxel order. A CT volume (Hounsfield units) is read
//! as the mask of its voxels above a threshold ([`read_ct_above`]), for the body of a CT.

use std::path::Path;

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use nifti::{NiftiHeader, NiftiObject, NiftiType, ReaderOptions, Unit};

use super::volume::{Affine, LabelVolume};
use crate::ari::error::AriError;

/// RAS+ to the cohort's body axes (x = L, y = S, z = A); a proper rotation.
pub fn ras_to_body() -> Matrix3<f64> {
    Matrix3::new(-1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0)
}

fn nifti_err(path: &Path, message: impl Into<String>) -> AriError {
    AriError::Nifti {
        path: path.to_owned(),
        message: message.into(),
    }
}

/// The voxel-to-RAS affine of a header, in the header's spatial unit.
pub fn voxel_to_ras(h: &NiftiHeader) -> (Matrix3<f64>, Vector3<f64>) {
    let f = |x: f32| f64::from(x);
    if h.sform_code > 0 {
        let rows = [h.srow_x, h.srow_y, h.srow_z];
        let m = Matrix3::from_fn(|i, j| f(rows[i][j]));
        return (
            m,
            Vector3::new(f(h.srow_x[3]), f(h.srow_y[3]), f(h.srow_z[3])),
        );
    }
    let spacing = Vector3::new(f(h.pixdim[1]), f(h.pixdim[2]), f(h.pixdim[3])).abs();
    if h.qform_code > 0 {
        let (b, c, d) = (f(h.quatern_b), f(h.quatern_c), f(h.quatern_d));
        let a = (1.0 - (b * b + c * c + d * d)).max(0.0).sqrt();
        let r = UnitQuaternion::from_quaternion(Quaternion::new(a, b, c, d));
        let qfac = if h.pixdim[0] < 0.0 { -1.0 } else { 1.0 };
        let scale = Matrix3::from_diagonal(&Vector3::new(spacing.x, spacing.y, qfac * spacing.z));
        let t = Vector3::new(f(h.quatern_x), f(h.quatern_y), f(h.quatern_z));
        return (r.to_rotation_matrix().matrix() * scale, t);
    }
    (Matrix3::from_diagonal(&spacing), Vector3::zeros())
}

fn metres_per_unit(path: &Path, h: &NiftiHeader) -> Result<f64, AriError> {
    Ok(match h.xyzt_to_space() {
        Ok(Unit::Meter) => 1.0,
        Ok(Unit::Mm) | Ok(Unit::Unknown) => 1e-3,
        Ok(Unit::Micron) => 1e-6,
        other => return Err(nifti_err(path, format!("spatial unit {other:?}"))),
    })
}

/// Reads an integer label map (`.nii` or `.nii.gz`, any voxel offset and extensions).
pub fn read_labels(path: &Path) -> Result<LabelVolume, AriError> {
    let (h, dims, values) = read_integers(path)?;
    if h.scl_slope != 0.0 && (h.scl_slope != 1.0 || h.scl_inter != 0.0) {
        return Err(nifti_err(path, "scaled voxel values are not labels"));
    }
    let labels = values
        .into_iter()
        .map(|x| x.clamp(0, 65535) as u16)
        .collect();
    LabelVolume::new(dims, labels, cohort_affine(path, &h)?).map_err(|m| nifti_err(path, m))
}

/// Reads an integer CT volume in Hounsfield units (the header's `scl_slope`/`scl_inter`
/// applied) as the mask of the voxels above `threshold_hu`: label 1 inside, 0 outside.
pub fn read_ct_above(path: &Path, threshold_hu: f64) -> Result<LabelVolume, AriError> {
    let (h, dims, values) = read_integers(path)?;
    let (slope, inter) = if h.scl_slope == 0.0 {
        (1.0, 0.0)
    } else {
        (f64::from(h.scl_slope), f64::from(h.scl_inter))
    };
    let mask = values
        .into_iter()
        .map(|v| u16::from(slope * f64::from(v) + inter > threshold_hu))
        .collect();
    LabelVolume::new(dims, mask, cohort_affine(path, &h)?).map_err(|m| nifti_err(path, m))
}

/// The header, dims and integer voxel values (`i` fastest) of a 3-d volume.
fn read_integers(path: &Path) -> Result<(NiftiHeader, [usize; 3], Vec<i32>), AriError> {
    let obj = ReaderOptions::new()
        .read_file(path)
        .map_err(|e| nifti_err(path, e.to_string()))?;
    let h = obj.header().clone();
    let dim = h.dim().map_err(|e| nifti_err(path, e.to_string()))?;
    if dim.len() < 3 || dim[3..].iter().any(|&d| d > 1) {
        return Err(nifti_err(
            path,
            format!("expected a 3-d volume, dim {dim:?}"),
        ));
    }
    let dims = [dim[0], dim[1], dim[2]].map(usize::from);
    let volume = obj.into_volume();
    let datatype = h.data_type().map_err(|e| nifti_err(path, e.to_string()))?;
    let values: Vec<i32> = match datatype {
        NiftiType::Uint8 => volume
            .into_nifti_typed_data::<u8>()
            .map(|v| v.into_iter().map(i32::from).collect()),
        NiftiType::Uint16 => volume
            .into_nifti_typed_data::<u16>()
            .map(|v| v.into_iter().map(i32::from).collect()),
        NiftiType::Int16 => volume
            .into_nifti_typed_data::<i16>()
            .map(|v| v.into_iter().map(i32::from).collect()),
        NiftiType::Int32 => volume.into_nifti_typed_data::<i32>(),
        other => {
            return Err(nifti_err(
                path,
                format!("voxel type {other:?} is not an integer type"),
            ));
        }
    }
    .map_err(|e| nifti_err(path, e.to_string()))?;
    if values.len() != dims.iter().product::<usize>() {
        return Err(nifti_err(path, "voxel count does not match dim"));
    }
    Ok((h, dims, values))
}

/// The header's voxel-to-cohort-frame affine (metres, body axes).
fn cohort_affine(path: &Path, h: &NiftiHeader) -> Result<Affine, AriError> {
    let (m, t) = voxel_to_ras(h);
    let unit = metres_per_unit(path, h)?;
    let to_body = ras_to_body();
    let affine = Affine {
        linear: to_body * m * unit,
        offset: to_body * t * unit,
    };
    if affine.linear.determinant().abs() < 1e-15 {
        return Err(nifti_err(path, "singular voxel-to-world affine"));
    }
    Ok(affine)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ras_to_body_is_a_proper_rotation() {
        let m = ras_to_body();
        assert!((m.determinant() - 1.0).abs() < 1e-15);
        // Subject's right (+R) is −x; superior (+S) is +y; anterior (+A) is +z.
        assert_eq!(m * Vector3::x(), -Vector3::x());
        assert_eq!(m * Vector3::z(), Vector3::y());
        assert_eq!(m * Vector3::y(), Vector3::z());
    }

    #[test]
    fn sform_wins_over_qform() {
        let mut h = NiftiHeader {
            sform_code: 2,
            qform_code: 0,
            srow_x: [3.0, 0.0, 0.0, -178.0],
            srow_y: [0.0, 3.0, 0.0, 11.3],
            srow_z: [0.0, 0.0, 3.0, 94.3],
            ..NiftiHeader::default()
        };
        let (m, t) = voxel_to_ras(&h);
        assert_eq!(m, Matrix3::from_diagonal_element(3.0));
        assert!((t - Vector3::new(-178.0, 11.3, 94.3)).norm() < 1e-4);
        h.sform_code = 0;
        h.qform_code = 1;
        h.pixdim = [1.0, 2.0, 2.0, 4.0, 0.0, 0.0, 0.0, 0.0];
        // quaternion (b, c, d) = (0, 0, 1): 180° about z, i.e. voxel axes i→L, j→P.
        h.quatern_d = 1.0;
        let (m, _) = voxel_to_ras(&h);
        assert!((m - Matrix3::from_diagonal(&Vector3::new(-2.0, -2.0, 4.0))).norm() < 1e-12);
    }
}
