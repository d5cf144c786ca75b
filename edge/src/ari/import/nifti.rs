//! NIfTI-1 label maps, read with the `nifti` crate, as a [`LabelVolume`] in the cohort frame.
//!
//! The voxel-to-world map is the file's own affine: the sform when `sform_code > 0`, else the
//! qform quaternion (NIfTI-1 method 2), else the scaled grid of method 1. The NIfTI world is
//! RAS+ in the unit of `xyzt_units` (millimetres when unset). It is converted to the cohort
//! frame: metres, +x the subject's left, +y superior, +z anterior (`x = −R, y = S, z = A`).
//! No orientation is ever assumed from the voxel order. A CT volume (Hounsfield units) is read
//! as the mask of its voxels above a threshold ([`read_ct_above`]), for the body of a CT.
//!
//! Hostile files are refused before decompression: the header's voxel count is checked
//! against [`MAX_VOXELS`] and its affine must be finite and invertible before a voxel is
//! read, and the voxels are decompressed a slice at a time (never the whole file at once).

use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use nifti::{Endianness, NiftiHeader, NiftiType, Unit};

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

/// Most voxels of a volume read (512 x 512 x 2048), checked on the header before any voxel
/// is decompressed.
pub const MAX_VOXELS: u64 = 1 << 29;

/// Most bytes between the header and the first voxel (`vox_offset`: the extensions, which
/// are skipped unread).
pub const MAX_VOX_OFFSET: u64 = 64 << 20;

/// Bytes of a NIfTI-1 header.
const HEADER_BYTES: u64 = 348;

/// Reads an integer label map (`.nii` or `.nii.gz`, any voxel offset and extensions).
pub fn read_labels(path: &Path) -> Result<LabelVolume, AriError> {
    read_labels_from(path, open(path)?)
}

/// [`read_labels`] of the bytes of a `.nii` or `.nii.gz` file (gzip is recognised by its
/// magic); `path` only names the file in errors.
pub fn read_labels_from(path: &Path, source: impl BufRead) -> Result<LabelVolume, AriError> {
    let mut source = maybe_gz(source).map_err(|e| nifti_err(path, e.to_string()))?;
    let volume = Volume::read_header(path, &mut source)?;
    let h = &volume.header;
    if h.scl_slope != 0.0 && (h.scl_slope != 1.0 || h.scl_inter != 0.0) {
        return Err(nifti_err(path, "scaled voxel values are not labels"));
    }
    let labels = volume.read_voxels(path, &mut source, |x| x.clamp(0, 65535) as u16)?;
    LabelVolume::new(volume.dims, labels, volume.affine).map_err(|m| nifti_err(path, m))
}

/// Reads an integer CT volume in Hounsfield units (the header's `scl_slope`/`scl_inter`
/// applied) as the mask of the voxels above `threshold_hu`: label 1 inside, 0 outside.
pub fn read_ct_above(path: &Path, threshold_hu: f64) -> Result<LabelVolume, AriError> {
    let mut source = maybe_gz(open(path)?).map_err(|e| nifti_err(path, e.to_string()))?;
    let volume = Volume::read_header(path, &mut source)?;
    let h = &volume.header;
    let (slope, inter) = if h.scl_slope == 0.0 {
        (1.0, 0.0)
    } else {
        (f64::from(h.scl_slope), f64::from(h.scl_inter))
    };
    if !(slope.is_finite() && inter.is_finite()) {
        return Err(nifti_err(path, "non-finite scl_slope or scl_inter"));
    }
    let mask = volume.read_voxels(path, &mut source, |v| {
        u16::from(slope * f64::from(v) + inter > threshold_hu)
    })?;
    LabelVolume::new(volume.dims, mask, volume.affine).map_err(|m| nifti_err(path, m))
}

fn open(path: &Path) -> Result<BufReader<File>, AriError> {
    File::open(path)
        .map(BufReader::new)
        .map_err(|e| nifti_err(path, e.to_string()))
}

/// `source`, gunzipped as it is read when it starts with the gzip magic.
fn maybe_gz<'a>(mut source: impl BufRead + 'a) -> std::io::Result<Box<dyn Read + 'a>> {
    let gz = source.fill_buf()?.starts_with(&[0x1f, 0x8b]);
    Ok(if gz {
        Box::new(flate2::bufread::MultiGzDecoder::new(source))
    } else {
        Box::new(source)
    })
}

/// A volume's header, checked: 3-d, within [`MAX_VOXELS`], an integer voxel type and a
/// finite, invertible affine.
struct Volume {
    header: NiftiHeader,
    dims: [usize; 3],
    datatype: NiftiType,
    affine: Affine,
}

impl Volume {
    /// Reads and checks the header, and skips to the first voxel.
    fn read_header(path: &Path, source: &mut dyn Read) -> Result<Self, AriError> {
        let h =
            NiftiHeader::from_reader(&mut *source).map_err(|e| nifti_err(path, e.to_string()))?;
        if &h.magic != b"n+1\0" {
            return Err(nifti_err(
                path,
                "not a single-file NIfTI-1 volume (magic `n+1`)",
            ));
        }
        let dim = h.dim().map_err(|e| nifti_err(path, e.to_string()))?;
        if dim.len() < 3 || dim[3..].iter().any(|&d| d > 1) {
            return Err(nifti_err(
                path,
                format!("expected a 3-d volume, dim {dim:?}"),
            ));
        }
        let dims = [dim[0], dim[1], dim[2]].map(usize::from);
        let voxels: u64 = dims.iter().map(|&d| d as u64).product();
        if voxels > MAX_VOXELS {
            return Err(AriError::NiftiTooLarge {
                path: path.to_owned(),
                dims,
                max_voxels: MAX_VOXELS,
            });
        }
        let datatype = h.data_type().map_err(|e| nifti_err(path, e.to_string()))?;
        if !matches!(
            datatype,
            NiftiType::Uint8 | NiftiType::Uint16 | NiftiType::Int16 | NiftiType::Int32
        ) {
            return Err(nifti_err(
                path,
                format!("voxel type {datatype:?} is not an integer type"),
            ));
        }
        let affine = cohort_affine(path, &h)?;
        let offset = f64::from(h.vox_offset);
        if !(offset.is_finite()
            && offset >= HEADER_BYTES as f64
            && offset <= MAX_VOX_OFFSET as f64
            && offset.fract() == 0.0)
        {
            return Err(nifti_err(
                path,
                format!(
                    "vox_offset {offset} is not a whole byte count in {HEADER_BYTES}..={MAX_VOX_OFFSET}"
                ),
            ));
        }
        let skip = offset as u64 - HEADER_BYTES;
        let skipped = std::io::copy(&mut source.take(skip), &mut std::io::sink())
            .map_err(|e| nifti_err(path, e.to_string()))?;
        if skipped != skip {
            return Err(nifti_err(path, "the file ends before its first voxel"));
        }
        Ok(Volume {
            header: h,
            dims,
            datatype,
            affine,
        })
    }

    /// Reads the voxels (`i` fastest) 64 KiB at a time, each value through `f`; the output
    /// grows only as data arrives, so a truncated stream allocates no more than it holds.
    fn read_voxels(
        &self,
        path: &Path,
        source: &mut dyn Read,
        f: impl Fn(i32) -> u16,
    ) -> Result<Vec<u16>, AriError> {
        let size = match self.datatype {
            NiftiType::Uint8 => 1,
            NiftiType::Int32 => 4,
            _ => 2,
        };
        let big = self.header.endianness == Endianness::Big;
        let mut remaining = self.dims.iter().product::<usize>() * size;
        let mut out = Vec::new();
        // 64 KiB of whole voxels at a time.
        let mut buf = vec![0u8; (64 << 10) / 4 * size];
        while remaining > 0 {
            let block = &mut buf[..remaining.min((64 << 10) / 4 * size)];
            source.read_exact(block).map_err(|e| {
                nifti_err(path, format!("voxel data: {e} after {} voxels", out.len()))
            })?;
            remaining -= block.len();
            out.extend(block.chunks_exact(size).map(|b| {
                let v = match (self.datatype, big) {
                    (NiftiType::Uint8, _) => i32::from(b[0]),
                    (NiftiType::Uint16, false) => i32::from(u16::from_le_bytes([b[0], b[1]])),
                    (NiftiType::Uint16, true) => i32::from(u16::from_be_bytes([b[0], b[1]])),
                    (NiftiType::Int16, false) => i32::from(i16::from_le_bytes([b[0], b[1]])),
                    (NiftiType::Int16, true) => i32::from(i16::from_be_bytes([b[0], b[1]])),
                    (_, false) => i32::from_le_bytes([b[0], b[1], b[2], b[3]]),
                    (_, true) => i32::from_be_bytes([b[0], b[1], b[2], b[3]]),
                };
                f(v)
            }));
        }
        Ok(out)
    }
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
    if !affine
        .linear
        .iter()
        .chain(affine.offset.iter())
        .all(|x| x.is_finite())
    {
        return Err(AriError::NiftiAffine {
            path: path.to_owned(),
        });
    }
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

    /// The streamed reader gives the `nifti` crate's in-memory volume, voxel for voxel, on
    /// the shared ICRP 110 phantom (gzipped u8 labels) and the TotalSegmentator example CT
    /// (i16 Hounsfield units, scaled).
    #[test]
    fn streamed_voxels_equal_the_nifti_crates() {
        use nifti::{NiftiObject as _, ReaderOptions};
        let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/anatomy");
        let shared = if shared.exists() {
            shared
        } else {
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/anatomy")
        };
        let phantom = shared.join("icrp110/AM.nii.gz");
        let ct = shared.join("totalsegmentator_example/ct.nii.gz");
        if !phantom.is_file() {
            assert!(std::env::var_os("CI").is_none(), "CI has shared/");
            eprintln!("SKIPPED: no {}", phantom.display());
            return;
        }
        // The integer voxels as the `nifti` crate reads them in memory (the former reader).
        let crate_values = |path: &Path| -> (NiftiHeader, Vec<i32>) {
            let obj = ReaderOptions::new().read_file(path).expect("nifti crate");
            let h = obj.header().clone();
            let volume = obj.into_volume();
            let values = match h.data_type().expect("datatype") {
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
                other => panic!("{other:?}"),
            }
            .expect("typed");
            (h, values)
        };
        let ours = read_labels(&phantom).expect("streamed");
        let (_, theirs) = crate_values(&phantom);
        assert_eq!(ours.labels().len(), theirs.len());
        assert!(
            ours.labels()
                .iter()
                .zip(&theirs)
                .all(|(&a, &b)| a == b.clamp(0, 65535) as u16)
        );
        if ct.is_file() {
            let threshold = -200.0;
            let ours = read_ct_above(&ct, threshold).expect("streamed CT");
            let (h, theirs) = crate_values(&ct);
            let (slope, inter) = if h.scl_slope == 0.0 {
                (1.0, 0.0)
            } else {
                (f64::from(h.scl_slope), f64::from(h.scl_inter))
            };
            assert_eq!(ours.labels().len(), theirs.len());
            let inside = |v: i32| u16::from(slope * f64::from(v) + inter > threshold);
            assert!(
                ours.labels()
                    .iter()
                    .zip(&theirs)
                    .all(|(&a, &b)| a == inside(b))
            );
        }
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
