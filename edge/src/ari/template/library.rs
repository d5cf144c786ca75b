//! The committed canonical organ templates (`edge/assets/ari_templates_v1.bin`) and their
//! build (`same train templates`).
//!
//! Each mesh template is a closed, manifold remesh ([`remesh`]) of an open organ mesh,
//! simplified to [`TEMPLATE_FACES`] faces: the HuBMAP Visible Human male organs (CC BY 4.0,
//! attribution in the asset's manifest and `NOTICE`) and, for the great vessels HuBMAP
//! lacks, the TotalSegmentator example (Apache-2.0), imported by the cohort import
//! ([`nifti_subject`]). Templates are in their source's cohort frame (metres, +x left,
//! +y superior, +z anterior); training places them on the reference subject.
//! Organs only the ICRP phantoms have ([`PARAMETRIC_ORGANS`]) have no committed mesh: their
//! template is the moment-matched ellipsoid of the reference subject (statistics; see
//! [`Template::ellipsoid_of`]), and the manifest says so. No mesh made from ICRP voxels is
//! committed.
//!
//! File format, version [`LIBRARY_VERSION`]: zstd of `b"SAMETPL\0"`, `u32` version, `u32`
//! count, then per organ: `u8` key length, key (UTF-8), `u32` vertex count `n` (< 65 536),
//! `u32` face count, `f32 × 3` bounding-box minimum and maximum (metres), `n × u16 × 3`
//! vertices quantised over the box, faces `u16 × 3`; all little-endian.

use std::io::{Read, Write};
use std::path::Path;

use byteorder::{LittleEndian, ReadBytesExt, WriteBytesExt};
use nalgebra::Point3;
use same_schemas::vocab::OrganKey;
use serde::{Deserialize, Serialize};

use super::Template;
use super::remesh::remesh;
use crate::ari::error::AriError;
use crate::ari::import::labels::TableKind;
use crate::ari::import::{ImportConfig, mesh_subject, nifti_subject};
use same_schemas::digest::sha256_hex;

/// The committed library and its manifest.
pub const TEMPLATES_V1: &[u8] = include_bytes!("../../../assets/ari_templates_v1.bin");
pub const TEMPLATES_V1_MANIFEST: &str =
    include_str!("../../../assets/ari_templates_v1.manifest.json");
/// The committed library's file name.
pub const TEMPLATES_FILE: &str = "ari_templates_v1.bin";
/// The format version this code reads and writes.
pub const LIBRARY_VERSION: u32 = 1;
const MAGIC: &[u8; 8] = b"SAMETPL\0";
/// The face budget of a mesh template (the issue asks for 7-10k).
pub const TEMPLATE_FACES: usize = 8000;
/// Organs with a parametric template (ellipsoid of the reference subject).
pub const PARAMETRIC_ORGANS: [&str; 3] = ["lung_left", "lung_right", "thyroid"];
/// The zstd level of the file.
const ZSTD_LEVEL: i32 = 19;

/// Where a mesh template comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TemplateSource {
    /// A file of `data/anatomy/hubmap_vh_male`.
    Hubmap(&'static str),
    /// The TotalSegmentator example's label map (its organ of the same key).
    TotalSegmentator,
}

/// The mesh templates: organ key and source.
pub const SOURCES: [(&str, TemplateSource); 9] = [
    ("liver", TemplateSource::Hubmap("VH_M_Liver.glb")),
    ("kidney_left", TemplateSource::Hubmap("VH_M_Kidney_L.glb")),
    ("kidney_right", TemplateSource::Hubmap("VH_M_Kidney_R.glb")),
    ("spleen", TemplateSource::Hubmap("VH_M_Spleen.glb")),
    (
        "urinary_bladder",
        TemplateSource::Hubmap("VH_M_Urinary_Bladder.glb"),
    ),
    ("heart", TemplateSource::Hubmap("VH_M_Heart.glb")),
    ("pancreas", TemplateSource::Hubmap("3d-vh-m-pancreas.glb")),
    ("aorta", TemplateSource::TotalSegmentator),
    ("inferior_vena_cava", TemplateSource::TotalSegmentator),
];

/// One organ's mesh template, in its source's cohort frame, metres.
#[derive(Debug, Clone, PartialEq)]
pub struct OrganMesh {
    pub organ: OrganKey,
    pub template: Template,
}

/// A parsed template library.
#[derive(Debug, Clone, PartialEq)]
pub struct TemplateLibrary {
    meshes: Vec<OrganMesh>,
    sha256: String,
}

fn asset_err(message: impl Into<String>) -> AriError {
    AriError::Asset(format!("template library: {}", message.into()))
}

impl TemplateLibrary {
    /// The committed library ([`TEMPLATES_V1`]).
    pub fn committed() -> Result<Self, AriError> {
        Self::from_bytes(TEMPLATES_V1)
    }

    /// Parses and validates a library file.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, AriError> {
        let raw = zstd::decode_all(bytes).map_err(|e| asset_err(format!("zstd: {e}")))?;
        let mut r = raw.as_slice();
        let io = |e: std::io::Error| asset_err(format!("truncated: {e}"));
        let mut magic = [0u8; 8];
        r.read_exact(&mut magic).map_err(io)?;
        let version = r.read_u32::<LittleEndian>().map_err(io)?;
        if &magic != MAGIC || version != LIBRARY_VERSION {
            return Err(asset_err(format!(
                "not a template library of version {LIBRARY_VERSION} (version {version})"
            )));
        }
        let count = r.read_u32::<LittleEndian>().map_err(io)?;
        let mut meshes: Vec<OrganMesh> = Vec::new();
        for _ in 0..count {
            let len = r.read_u8().map_err(io)?;
            let mut key = vec![0u8; usize::from(len)];
            r.read_exact(&mut key).map_err(io)?;
            let key = String::from_utf8(key).map_err(|e| asset_err(e.to_string()))?;
            let organ =
                OrganKey::new(&key).ok_or_else(|| asset_err(format!("unknown organ `{key}`")))?;
            if meshes.iter().any(|m| m.organ == organ) {
                return Err(asset_err(format!("`{key}` appears twice")));
            }
            let nv = r.read_u32::<LittleEndian>().map_err(io)? as usize;
            let nf = r.read_u32::<LittleEndian>().map_err(io)? as usize;
            if nv == 0 || nv > usize::from(u16::MAX) + 1 || nf == 0 || nf > 4 * nv {
                return Err(asset_err(format!("`{key}`: {nv} vertices, {nf} faces")));
            }
            let mut bounds = [0f32; 6];
            for b in &mut bounds {
                *b = r.read_f32::<LittleEndian>().map_err(io)?;
            }
            if bounds.iter().any(|b| !b.is_finite()) {
                return Err(asset_err(format!("`{key}`: non-finite bounds")));
            }
            let mut vertices = Vec::with_capacity(nv);
            for _ in 0..nv {
                let mut p = [0f64; 3];
                for (a, c) in p.iter_mut().enumerate() {
                    let q = r.read_u16::<LittleEndian>().map_err(io)?;
                    let (lo, hi) = (f64::from(bounds[a]), f64::from(bounds[a + 3]));
                    *c = lo + (hi - lo) * f64::from(q) / f64::from(u16::MAX);
                }
                vertices.push(Point3::from(p));
            }
            let mut triangles = Vec::with_capacity(nf);
            for _ in 0..nf {
                let mut t = [0u32; 3];
                for i in &mut t {
                    *i = u32::from(r.read_u16::<LittleEndian>().map_err(io)?);
                    if *i as usize >= nv {
                        return Err(asset_err(format!("`{key}`: face index out of range")));
                    }
                }
                triangles.push(t);
            }
            meshes.push(OrganMesh {
                organ,
                template: Template {
                    vertices,
                    triangles,
                },
            });
        }
        if !r.is_empty() {
            return Err(asset_err("trailing bytes"));
        }
        Ok(TemplateLibrary {
            meshes,
            sha256: sha256_hex(bytes),
        })
    }

    /// Serialises `meshes` (quantised as described in the module documentation).
    pub fn to_bytes(meshes: &[OrganMesh]) -> Result<Vec<u8>, AriError> {
        let mut raw = Vec::new();
        let io = |e: std::io::Error| asset_err(e.to_string());
        raw.write_all(MAGIC).map_err(io)?;
        raw.write_u32::<LittleEndian>(LIBRARY_VERSION).map_err(io)?;
        raw.write_u32::<LittleEndian>(meshes.len() as u32)
            .map_err(io)?;
        for m in meshes {
            let key = m.organ.as_str().as_bytes();
            let (v, f) = (&m.template.vertices, &m.template.triangles);
            if v.is_empty() || v.len() > usize::from(u16::MAX) + 1 {
                return Err(asset_err(format!(
                    "{}: {} vertices",
                    m.organ.as_str(),
                    v.len()
                )));
            }
            raw.write_u8(key.len() as u8).map_err(io)?;
            raw.write_all(key).map_err(io)?;
            raw.write_u32::<LittleEndian>(v.len() as u32).map_err(io)?;
            raw.write_u32::<LittleEndian>(f.len() as u32).map_err(io)?;
            let (lo, hi) = v.iter().fold(
                (
                    Point3::from([f64::INFINITY; 3]),
                    Point3::from([f64::NEG_INFINITY; 3]),
                ),
                |(lo, hi), p| (lo.inf(p), hi.sup(p)),
            );
            let (lo, hi) = (lo.map(|x| x as f32), hi.map(|x| x as f32));
            for b in lo.iter().chain(hi.iter()) {
                raw.write_f32::<LittleEndian>(*b).map_err(io)?;
            }
            for p in v {
                for a in 0..3 {
                    let (l, h) = (f64::from(lo[a]), f64::from(hi[a]));
                    let t = if h > l { (p[a] - l) / (h - l) } else { 0.0 };
                    let q = (t.clamp(0.0, 1.0) * f64::from(u16::MAX)).round() as u16;
                    raw.write_u16::<LittleEndian>(q).map_err(io)?;
                }
            }
            for t in f {
                for &i in t {
                    raw.write_u16::<LittleEndian>(i as u16).map_err(io)?;
                }
            }
        }
        zstd::encode_all(raw.as_slice(), ZSTD_LEVEL).map_err(io)
    }

    /// Hex sha256 of the file.
    pub fn sha256(&self) -> &str {
        &self.sha256
    }

    /// The mesh template of `organ`, if the library has one.
    pub fn get(&self, organ: OrganKey) -> Option<&Template> {
        self.meshes
            .iter()
            .find(|m| m.organ == organ)
            .map(|m| &m.template)
    }

    pub fn meshes(&self) -> &[OrganMesh] {
        &self.meshes
    }
}

/// One row of the library's manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestEntry {
    pub organ: String,
    /// `mesh` or `parametric`.
    pub kind: String,
    pub source: String,
    pub licence: String,
    pub attribution: String,
    pub vertices: usize,
    pub faces: usize,
    /// Voxel side of the remesh, millimetres (0 for a parametric template).
    pub voxel_mm: f64,
}

/// The manifest of a library file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LibraryManifest {
    pub name: String,
    pub format_version: u32,
    pub file: String,
    pub bytes: usize,
    pub sha256: String,
    pub method: String,
    pub templates: Vec<ManifestEntry>,
}

/// What [`build`] produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Built {
    pub bytes: Vec<u8>,
    pub manifest: LibraryManifest,
}

const HUBMAP_LIBRARY: &str = "HuBMAP CCF 3D Reference Object Library (Kristen Browne, Heidi Schlehlein, Bruce W. Herr II, Ellen Quardokus, Andreas Bueckle, Katy Börner, 2022), https://humanatlas.io/3d-reference-library; created using data from the Visible Human Male, provided by the National Library of Medicine; modified: remeshed closed and simplified";
const TOTALSEG_CITATION: &str = "TotalSegmentator example segmentation (J. Wasserthal et al., TotalSegmentator: Robust Segmentation of 104 Anatomic Structures in CT Images, Radiology: Artificial Intelligence 2023, https://doi.org/10.1148/ryai.230024); modified: meshed, remeshed and simplified";

/// The HuBMAP manifest row of `file`: (title, DOI, licence, creators).
fn hubmap_row(manifest: &str, file: &str) -> Option<(String, String, String, String)> {
    let mut lines = manifest.lines();
    let header: Vec<&str> = lines.next()?.split('\t').collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let (t, d, l, c) = (
        col("reference_organ_title")?,
        col("doi")?,
        col("license")?,
        col("creators")?,
    );
    lines
        .map(|l| l.split('\t').collect::<Vec<_>>())
        .find_map(|f| {
            (f.first() == Some(&file)).then(|| {
                let get = |i: usize| f.get(i).map(|s| (*s).to_owned()).unwrap_or_default();
                (get(t), get(d), get(l), get(c))
            })
        })
}

/// The voxel side of an organ's remesh: about a hundredth of its bounding box's cube root,
/// within 0.5-2 mm.
fn voxel_for(template: &Template) -> f64 {
    let (lo, hi) = template.vertices.iter().fold(
        (
            Point3::from([f64::INFINITY; 3]),
            Point3::from([f64::NEG_INFINITY; 3]),
        ),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    );
    ((hi - lo).product().cbrt() / 100.0).clamp(0.0005, 0.002)
}

/// Builds the library from `anatomy_dir` (`data/anatomy`): the organs of [`SOURCES`],
/// remeshed to [`TEMPLATE_FACES`] faces (a finer voxel when the first pass yields fewer than
/// 7 000). `progress` is told each organ before it is built.
pub fn build(anatomy_dir: &Path, mut progress: impl FnMut(&str)) -> Result<Built, AriError> {
    let hubmap_dir = anatomy_dir.join("hubmap_vh_male");
    let hubmap = mesh_subject("hubmap_vh_male", &hubmap_dir)?;
    let manifest_path = hubmap_dir.join("manifest.tsv");
    let hubmap_manifest =
        std::fs::read_to_string(&manifest_path).map_err(|e| AriError::io(&manifest_path, e))?;
    let ts_dir = anatomy_dir.join("totalsegmentator_example");
    let totalseg = nifti_subject(
        "totalseg_example",
        &ts_dir.join("seg.nii.gz"),
        &ts_dir.join("classes.tsv"),
        TableKind::TotalSegmentator,
        &ImportConfig::default(),
    )?;
    let mut meshes = Vec::new();
    let mut entries = Vec::new();
    for (key, source) in SOURCES {
        progress(key);
        let organ = OrganKey::new(key).ok_or_else(|| asset_err(format!("unknown `{key}`")))?;
        let missing = |what: &str| AriError::Training {
            organ: key.to_owned(),
            message: format!("{what} has no such organ"),
        };
        let (surface, source_text, licence, attribution) = match source {
            TemplateSource::Hubmap(file) => {
                let s = hubmap.organs.get(&organ).ok_or_else(|| missing(file))?;
                let (title, doi, licence, creators) = hubmap_row(&hubmap_manifest, file)
                    .ok_or_else(|| missing("hubmap_vh_male/manifest.tsv"))?;
                (
                    s,
                    format!("data/anatomy/hubmap_vh_male/{file}"),
                    licence,
                    format!("{creators}. {title}. {doi}. {HUBMAP_LIBRARY}"),
                )
            }
            TemplateSource::TotalSegmentator => (
                totalseg
                    .organs
                    .get(&organ)
                    .ok_or_else(|| missing("the TotalSegmentator example"))?,
                format!("data/anatomy/totalsegmentator_example/seg.nii.gz ({key})"),
                "Apache License 2.0".to_owned(),
                TOTALSEG_CITATION.to_owned(),
            ),
        };
        let input = Template {
            vertices: surface.vertices().to_vec(),
            triangles: surface.triangles().to_vec(),
        };
        let mut voxel = voxel_for(&input);
        let mut out = None;
        for _ in 0..4 {
            let r = remesh(&input.vertices, &input.triangles, voxel, TEMPLATE_FACES);
            let enough = r.as_ref().is_some_and(|t| t.triangles.len() >= 7000);
            out = r;
            if enough {
                break;
            }
            voxel *= 0.7;
        }
        let remeshed =
            out.filter(|t| t.triangles.len() >= 7000)
                .ok_or_else(|| AriError::Training {
                    organ: key.to_owned(),
                    message: "the remesh did not reach 7000 faces".into(),
                })?;
        entries.push(ManifestEntry {
            organ: key.to_owned(),
            kind: "mesh".into(),
            source: source_text,
            licence,
            attribution,
            vertices: remeshed.vertices.len(),
            faces: remeshed.triangles.len(),
            voxel_mm: (voxel * 1e4).round() / 10.0,
        });
        meshes.push(OrganMesh {
            organ,
            template: remeshed,
        });
    }
    for key in PARAMETRIC_ORGANS {
        entries.push(ManifestEntry {
            organ: key.to_owned(),
            kind: "parametric".into(),
            source: "none committed: the moment-matched ellipsoid of the reference subject's organ (statistics of the ICRP 110 phantoms), an octahedral sphere of 8192 faces, refined by the registration at training time".into(),
            licence: "-".into(),
            attribution: crate::ari::prior::ICRP_CITATION.into(),
            vertices: super::ellipsoid_vertex_count(),
            faces: super::ellipsoid_face_count(),
            voxel_mm: 0.0,
        });
    }
    let bytes = TemplateLibrary::to_bytes(&meshes)?;
    // Round-trip: what is written is what the library reads.
    let library = TemplateLibrary::from_bytes(&bytes)?;
    Ok(Built {
        manifest: LibraryManifest {
            name: "ari_templates".into(),
            format_version: LIBRARY_VERSION,
            file: TEMPLATES_FILE.into(),
            bytes: bytes.len(),
            sha256: library.sha256().to_owned(),
            method: format!(
                "closed remesh (voxel shell, closing {} voxels, flood fill, Gaussian σ {} voxel, marching tetrahedra at 0.5) and quadric edge collapse to {TEMPLATE_FACES} faces; vertices quantised to 16 bits over each organ's box",
                super::remesh::CLOSING_VOXELS,
                super::remesh::SMOOTHING_VOXELS
            ),
            templates: entries,
        },
        bytes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ari::template::icosphere;

    #[test]
    fn a_library_round_trips_within_the_quantisation() {
        let (unit, f) = icosphere(2);
        let template = Template {
            vertices: unit.iter().map(|u| Point3::from(*u * 0.04)).collect(),
            triangles: f,
        };
        let meshes = vec![OrganMesh {
            organ: OrganKey::new("spleen").unwrap(),
            template: template.clone(),
        }];
        let bytes = TemplateLibrary::to_bytes(&meshes).unwrap();
        let lib = TemplateLibrary::from_bytes(&bytes).unwrap();
        let got = lib.get(OrganKey::new("spleen").unwrap()).unwrap();
        assert_eq!(got.triangles, template.triangles);
        for (a, b) in got.vertices.iter().zip(&template.vertices) {
            assert!((a - b).norm() < 0.08 / 65535.0 * 2.0);
        }
        assert!(lib.get(OrganKey::new("liver").unwrap()).is_none());
        assert!(TemplateLibrary::from_bytes(&bytes[..bytes.len() / 2]).is_err());
        assert!(TemplateLibrary::from_bytes(b"not zstd").is_err());
    }

    #[test]
    fn the_committed_library_has_every_source_within_the_face_budget() {
        let lib = TemplateLibrary::committed().unwrap();
        let manifest: LibraryManifest = serde_json::from_str(TEMPLATES_V1_MANIFEST).unwrap();
        assert_eq!(manifest.sha256, lib.sha256());
        assert_eq!(manifest.bytes, TEMPLATES_V1.len());
        for (key, _) in SOURCES {
            let t = lib.get(OrganKey::new(key).unwrap()).unwrap();
            assert!((7000..=10_000).contains(&t.triangles.len()), "{key}");
            // Closed and consistently oriented: every directed edge once, its reverse present.
            let mut edges: Vec<(u32, u32)> = t
                .triangles
                .iter()
                .flat_map(|f| [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])])
                .collect();
            edges.sort_unstable();
            assert!(edges.windows(2).all(|w| w[0] != w[1]), "{key}");
            assert!(
                edges
                    .iter()
                    .all(|&(a, b)| edges.binary_search(&(b, a)).is_ok()),
                "{key}"
            );
            // Outward: a positive enclosed volume (mL-sized organs).
            let volume: f64 = t
                .triangles
                .iter()
                .map(|f| {
                    let [a, b, c] = f.map(|i| t.vertices[i as usize].coords);
                    a.dot(&b.cross(&c)) / 6.0
                })
                .sum();
            assert!(volume > 5e-6, "{key}: {volume} m³");
            let entry = manifest.templates.iter().find(|e| e.organ == key).unwrap();
            assert_eq!(entry.faces, t.triangles.len());
            assert!(!entry.attribution.is_empty() && !entry.licence.is_empty());
        }
        for key in PARAMETRIC_ORGANS {
            assert!(lib.get(OrganKey::new(key).unwrap()).is_none());
            let entry = manifest.templates.iter().find(|e| e.organ == key).unwrap();
            assert_eq!(entry.kind, "parametric");
        }
    }
}
