//! Cohort import: subjects from NIfTI label maps and from organ meshes.
//!
//! NIfTI recipe (paper, Supplementary Methods "CT surface reconstruction"), per structure:
//! resample the label map to cubic voxels ([`ImportConfig::voxel_m`], the skin at twice that,
//! the paper's skin step size 2), take its binary mask, drop 6-connected components below
//! [`ImportConfig::min_component_ml`] (the skin keeps only its largest component), skip the
//! structure below [`ImportConfig::min_structure_ml`], smooth with a Gaussian of σ = 1.0 voxel
//! (organs, bones) or 1.2 (skin), and extract the isosurface at 0.5 (organs, bones) or 0.45
//! (skin) with [`marching_cubes`]. Keypoints come from the bone labels ([`keypoints`]).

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

/// Imports a subject from a label volume (in the cohort frame, any voxel size) and its table:
/// the recipe of [`nifti_subject`] after reading.
pub fn volume_subject(
    id: &str,
    raw: &LabelVolume,
    table: &LabelTable,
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
    for (organ, ids) in &table.organs {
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
        if let Some(s) = mesh_structure(&volume, ids, &organ_meshing) {
            bones.insert((*bone).to_owned(), s);
        }
    }
    let skin = if table.labels_body {
        let coarse = raw.resample_isotropic(2.0 * config.voxel_m);
        let body: Vec<u16> = (1..=u16::MAX).collect();
        let skin = mesh_structure(
            &coarse,
            &body,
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
        Some(skin)
    } else {
        notes.push("skin: the label table does not label the whole body".into());
        None
    };
    let skeleton = keypoints::from_labels(&volume, table);
    Ok(Subject {
        id: id.to_owned(),
        derived_from: None,
        organs,
        bones,
        skin,
        skeleton,
        notes,
    })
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
