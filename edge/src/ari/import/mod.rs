//! Cohort import: subjects from NIfTI label maps and from organ meshes.
//!
//! NIfTI recipe (paper, Supplementary Methods "CT surface reconstruction"), per structure:
//! resample the label map to cubic voxels ([`ImportConfig::voxel_m`], the skin at twice that,
//! the paper's skin step size 2), take its binary mask, drop 6-connected components below
//! [`ImportConfig::min_component_ml`] (the skin keeps only its largest component), skip the
//! structure below [`ImportConfig::min_structure_ml`], smooth with a Gaussian of σ = 1.0 voxel
//! (organs, bones) or 1.2 (skin), and extract the isosurface at 0.5 (organs, bones) or 0.45
//! (skin) with [`marching_cubes`]. Keypoints come from the bone labels ([`keypoints`]).
//!
//! An organ or bone whose label reaches an edge slice of the volume (any of its six faces) is
//! cut off by the field of view and is not imported, with a note: its centroid, size and shape would
//! be those of the visible part ([`truncated_faces`]). The aorta and the inferior vena cava
//! ([`OPEN_ENDED`]) leave every field of view and are kept: they are the segment inside it.
//! A label table without a body (TotalSegmentator) can take its skin from the CT itself
//! ([`segmented_ct_subject`], [`ct_body`]).

pub mod ct_body;
pub mod keypoints;
pub mod labels;
pub mod marching_cubes;
pub mod nifti;
pub mod volume;

use std::collections::BTreeMap;
use std::path::Path;

use same_schemas::vocab::{LabelSource, organ_for_label};

use self::labels::{LabelTable, TableKind};
use self::volume::LabelVolume;
use super::cohort::{Subject, Surface};
use super::error::AriError;
use super::skeleton::PartialSkeleton;
use crate::mesh_io::{self, SKIN_EXTENT_M, Units};

/// Meshing parameters; the defaults are the paper's recipe with thresholds in mL.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImportConfig {
    /// Side of the cubic voxels organs are meshed on, metres (the skin uses twice this).
    pub voxel_m: f64,
    /// Components smaller than this are dropped, mL.
    pub min_component_ml: f64,
    /// Organs and bones smaller than this (after the component filter) are skipped, mL.
    pub min_structure_ml: f64,
    /// The skin is skipped below this, mL.
    pub min_skin_ml: f64,
    pub sigma_organ_voxels: f64,
    pub sigma_skin_voxels: f64,
    pub iso_organ: f32,
    pub iso_skin: f32,
}

impl Default for ImportConfig {
    fn default() -> Self {
        ImportConfig {
            voxel_m: 0.002,
            min_component_ml: 0.5,
            min_structure_ml: 5.0,
            min_skin_ml: 10_000.0,
            sigma_organ_voxels: 1.0,
            sigma_skin_voxels: 1.2,
            iso_organ: 0.5,
            iso_skin: 0.45,
        }
    }
}

struct Meshing {
    sigma: f64,
    iso: f32,
    min_component_ml: f64,
    min_total_ml: f64,
    largest_only: bool,
}

/// Meshes the voxels with ids in `ids`; `None` (with a note) when too small.
fn mesh_structure(volume: &LabelVolume, ids: &[u16], m: &Meshing) -> Option<Surface> {
    let pad = (3.0 * m.sigma).ceil() as usize + 2;
    let mut mask = volume.mask(ids, pad)?;
    let ml = volume.voxel_ml();
    let min_voxels = (m.min_component_ml / ml).ceil() as usize;
    let kept = mask.filter_components(min_voxels.max(1), m.largest_only);
    if (kept as f64) * ml < m.min_total_ml {
        return None;
    }
    mask.smooth(m.sigma);
    let iso = marching_cubes::extract(&mask, m.iso);
    let affine = volume.affine();
    let vertices = iso
        .vertices
        .iter()
        .map(|p| affine.apply(&p.coords))
        .collect();
    let mut triangles = iso.triangles;
    if affine.linear.determinant() < 0.0 {
        // A mirroring voxel grid flips the winding; keep triangles facing outward.
        for t in &mut triangles {
            t.swap(1, 2);
        }
    }
    Surface::new(vertices, triangles).ok()
}

fn check_skin(subject: &str, skin: &Surface) -> Result<(), AriError> {
    let (lo, hi) = skin.bounding_box();
    let extent_m = (hi - lo).max();
    if !SKIN_EXTENT_M.contains(&extent_m) {
        return Err(AriError::SkinScale {
            subject: subject.to_owned(),
            extent_m,
            min_m: *SKIN_EXTENT_M.start(),
            max_m: *SKIN_EXTENT_M.end(),
        });
    }
    Ok(())
}

/// Imports a subject from a label map and its table.
pub fn nifti_subject(
    id: &str,
    volume_path: &Path,
    table_path: &Path,
    kind: TableKind,
    config: &ImportConfig,
) -> Result<Subject, AriError> {
    let table = LabelTable::read(table_path, kind)?;
    let raw = nifti::read_labels(volume_path)?;
    volume_subject(id, &raw, &table, config)
}

/// Imports a subject from a segmentation that labels organs only and the CT it segments
/// (`ct_path`, integer Hounsfield units): [`nifti_subject`] with the skin of the CT's body
/// ([`ct_body`]: above [`ct_body::BODY_HU`], holes filled, the table opened away), meshed as
/// a labelled body is, and the CT's box as the imaged box.
pub fn segmented_ct_subject(
    id: &str,
    volume_path: &Path,
    table_path: &Path,
    kind: TableKind,
    ct_path: &Path,
    config: &ImportConfig,
) -> Result<Subject, AriError> {
    let table = LabelTable::read(table_path, kind)?;
    let raw = nifti::read_labels(volume_path)?;
    let body = ct_body::body_mask(&nifti::read_ct_above(ct_path, ct_body::BODY_HU)?);
    subject_of(id, &raw, &table, Some(&body), config)
}

/// Imports a subject from a label volume (in the cohort frame, any voxel size) and its table:
/// the recipe of [`nifti_subject`] after reading.
pub fn volume_subject(
    id: &str,
    raw: &LabelVolume,
    table: &LabelTable,
    config: &ImportConfig,
) -> Result<Subject, AriError> {
    subject_of(id, raw, table, None, config)
}

/// The import recipe; the skin is meshed from `body` (a CT's body mask) when given, else from
/// the labelled body, if the table labels one.
fn subject_of(
    id: &str,
    raw: &LabelVolume,
    table: &LabelTable,
    body: Option<&LabelVolume>,
    config: &ImportConfig,
) -> Result<Subject, AriError> {
    let volume = raw.resample_isotropic(config.voxel_m);
    let organ_meshing = Meshing {
        sigma: config.sigma_organ_voxels,
        iso: config.iso_organ,
        min_component_ml: config.min_component_ml,
        min_total_ml: config.min_structure_ml,
        largest_only: false,
    };
    let mut notes = Vec::new();
    let mut organs = BTreeMap::new();
    let cut_off = |name: &str, ids: &[u16]| {
        let cut = truncated_faces(raw, ids);
        (!cut.is_empty()).then(|| {
            format!(
                "{name}: cut off by the field of view (its label reaches the {} edge of the \
                 volume), not imported",
                cut.join(" and ")
            )
        })
    };
    for (organ, ids) in &table.organs {
        // A long vessel always leaves the field of view: its segment inside is kept.
        if !OPEN_ENDED.contains(&organ.as_str()) {
            if let Some(note) = cut_off(organ.as_str(), ids) {
                notes.push(note);
                continue;
            }
        }
        match mesh_structure(&volume, ids, &organ_meshing) {
            Some(s) => {
                organs.insert(*organ, s);
            }
            None => notes.push(format!(
                "{}: absent or below {} mL",
                organ.as_str(),
                config.min_structure_ml
            )),
        }
    }
    let mut bones = BTreeMap::new();
    for (bone, ids) in &table.bones {
        if let Some(note) = cut_off(bone, ids) {
            notes.push(note);
            continue;
        }
        if let Some(s) = mesh_structure(&volume, ids, &organ_meshing) {
            bones.insert((*bone).to_owned(), s);
        }
    }
    let (skin, imaged) = match body {
        Some(body) => {
            notes.push(format!(
                "skin: the body of the CT (above {} HU, holes filled per slice, the table \
                 opened away)",
                ct_body::BODY_HU
            ));
            (Some(mesh_skin(id, body, config)?), body.faces())
        }
        None if table.labels_body => (Some(mesh_skin(id, raw, config)?), raw.faces()),
        None => {
            notes.push("skin: the label table does not label the whole body".into());
            (None, raw.faces())
        }
    };
    let skeleton = keypoints::from_labels(&volume, table);
    Ok(Subject {
        id: id.to_owned(),
        derived_from: None,
        organs,
        bones,
        skin,
        imaged,
        skeleton,
        notes,
    })
}

/// Organs whose label always leaves a field of view (long vessels): a cut end does not keep
/// them out of the prior, which then holds the segment inside the field of view (as does
/// their template, from the TotalSegmentator CT).
pub const OPEN_ENDED: [&str; 2] = ["aorta", "inferior_vena_cava"];

/// The faces of `volume` that the voxels with ids in `ids` reach, named by the body
/// direction nearest each face's outward normal (`superior`, `left`, ...).
pub fn truncated_faces(volume: &LabelVolume, ids: &[u16]) -> Vec<&'static str> {
    let Some(faces) = volume.faces() else {
        return Vec::new();
    };
    volume
        .border_faces(ids)
        .into_iter()
        .map(|f| {
            let out = -faces[f].inward();
            let a = out.iamax();
            match (a, out[a] > 0.0) {
                (0, true) => "left",
                (0, false) => "right",
                (1, true) => "superior",
                (1, false) => "inferior",
                (_, true) => "anterior",
                (_, false) => "posterior",
            }
        })
        .collect()
}

/// The skin of every non-zero voxel of `body` (the recipe's skin meshing: twice the organ
/// voxel, the largest component, at least [`ImportConfig::min_skin_ml`]).
fn mesh_skin(id: &str, body: &LabelVolume, config: &ImportConfig) -> Result<Surface, AriError> {
    let coarse = body.resample_isotropic(2.0 * config.voxel_m);
    let ids: Vec<u16> = (1..=u16::MAX).collect();
    let skin = mesh_structure(
        &coarse,
        &ids,
        &Meshing {
            sigma: config.sigma_skin_voxels,
            iso: config.iso_skin,
            min_component_ml: config.min_skin_ml,
            min_total_ml: config.min_skin_ml,
            largest_only: true,
        },
    )
    .ok_or_else(|| AriError::EmptySkin {
        subject: id.to_owned(),
    })?;
    check_skin(id, &skin)?;
    Ok(skin)
}

/// Imports a subject from a folder of organ meshes named as in the HuBMAP library
/// (`VH_M_Liver.glb`, ...; organs through [`organ_for_label`]), in metres, with the body axes
/// of the cohort frame. `*_Skin.glb` is the skin, `*_Pelvis.glb` the pelvis. These libraries
/// carry no humeri or spine, so the subject has no keypoints and serves as a mesh source only.
pub fn mesh_subject(id: &str, dir: &Path) -> Result<Subject, AriError> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .map_err(|e| AriError::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case("glb")))
        .collect();
    files.sort();
    let read = |p: &Path| -> Result<Surface, AriError> {
        let m = mesh_io::read(p, Units::M).map_err(|source| AriError::Mesh {
            path: p.to_owned(),
            source,
        })?;
        Surface::new(m.vertices().to_vec(), m.triangles().to_vec()).map_err(|message| {
            AriError::Cohort {
                path: p.to_owned(),
                message,
            }
        })
    };
    let mut s = Subject {
        id: id.to_owned(),
        derived_from: None,
        organs: BTreeMap::new(),
        bones: BTreeMap::new(),
        skin: None,
        imaged: None,
        skeleton: PartialSkeleton::default(),
        notes: vec!["keypoints: the mesh library has no humeri or spine".into()],
    };
    for path in &files {
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default();
        let organs = organ_for_label(LabelSource::Hubmap, name);
        if name.ends_with("_Skin.glb") {
            let skin = read(path)?;
            check_skin(id, &skin)?;
            s.skin = Some(skin);
        } else if name.ends_with("_Pelvis.glb") {
            s.bones.insert("pelvis".into(), read(path)?);
        } else if let [organ] = organs.as_slice() {
            if !s.organs.contains_key(organ) {
                s.organs.insert(*organ, read(path)?);
            }
        }
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use nalgebra::{Matrix3, Vector3};
    use same_schemas::vocab::OrganKey;

    use super::volume::Affine;
    use super::*;

    /// Synthetic: a 36 x 36 x 30 voxel volume (3 mm; `k` superior) with a kidney inside, a
    /// liver block and an aortic column that both reach the top slice.
    #[test]
    fn organs_cut_off_by_the_field_of_view_are_left_out() {
        let dims = [36, 36, 30];
        let mut labels = vec![0u16; dims.iter().product()];
        for k in 0..30 {
            for j in 0..36 {
                for i in 0..36 {
                    let p = Vector3::new(i as f64, j as f64, k as f64);
                    let l = &mut labels[i + 36 * (j + 36 * k)];
                    if (p - Vector3::new(10.0, 10.0, 8.0)).norm() <= 5.0 {
                        *l = 1; // kidney_left
                    } else if (20..30).contains(&i) && (20..30).contains(&j) && k >= 18 {
                        *l = 2; // liver, to the top slice
                    } else if (p.xy() - nalgebra::Vector2::new(8.0, 28.0)).norm() <= 3.0 && k >= 10
                    {
                        *l = 3; // aorta, to the top slice
                    }
                }
            }
        }
        let affine = Affine {
            linear: Matrix3::from_columns(&[Vector3::x(), Vector3::z(), Vector3::y()]) * 0.003,
            offset: Vector3::zeros(),
        };
        let volume = LabelVolume::new(dims, labels, affine).unwrap();
        let table = LabelTable::parse(
            "id\tname\tgroup\n1\tkidney_left\tleft_kidney\n2\tliver\tliver\n3\taorta\taorta\n",
            TableKind::TotalSegmentator,
        )
        .unwrap();
        assert_eq!(
            truncated_faces(&volume, &table.organs[&OrganKey::new("liver").unwrap()]),
            ["superior"]
        );
        let s = volume_subject("s", &volume, &table, &ImportConfig::default()).unwrap();
        let keys: Vec<&str> = s.organs.keys().map(|k| k.as_str()).collect();
        assert_eq!(keys, ["aorta", "kidney_left"]);
        assert!(
            s.notes
                .iter()
                .any(|n| n.starts_with("liver: cut off by the field of view")
                    && n.contains("superior")),
            "{:?}",
            s.notes
        );
        let faces = s.imaged.expect("the imaged box");
        assert_eq!(faces.len(), 6);
        // The superior face lies half a voxel above the top slice's centres.
        let top = faces
            .iter()
            .find(|f| f.inward().y < -0.5)
            .expect("superior face");
        assert!((top.point().y - 0.003 * 29.5).abs() < 1e-12);
    }
}
