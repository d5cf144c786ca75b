//! Cohort subjects and the cohort directory format.
//!
//! A cohort directory holds `cohort.tsv`, tab-separated, one subject per row:
//!
//! | column | meaning |
//! |---|---|
//! | `subject` | id (`[A-Za-z0-9_.-]`, unique) |
//! | `kind` | `nifti` (a label map) or `meshes` (a folder of organ meshes) |
//! | `path` | the `.nii`/`.nii.gz` label map, or the mesh folder; relative to the directory |
//! | `labels` | `nifti`: the label table (`id`, `group`[, `name`] columns); `meshes`: `-` |
//! | `table` | `nifti`: `icrp` or `totalsegmentator` (how organ names are read); `meshes`: `-` |
//! | `ct` (optional column) | `nifti` without a labelled body: the CT the skin is taken from ([`import::segmented_ct_subject`]); else `-` |
//!
//! Lines starting with `#` are comments. Every subject is imported into the *cohort frame*:
//! metres, the scanner's (or library's) own origin, with body axes +x the subject's left,
//! +y superior, +z anterior (see [`import`](super::import)).

pub mod rig;
pub mod virtual_population;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::Point3;
use same_schemas::vocab::OrganKey;
use same_schemas::{Frame, Mesh};

use super::error::AriError;
use super::import::{self, ImportConfig, labels::TableKind};
use super::skeleton::PartialSkeleton;
use crate::body::fit::CutPlane;

/// A triangle surface in the cohort frame, metres; at least one triangle, indices in range.
///
/// The triangles are shared: a surface mapped to another subject ([`Surface::map`], the
/// virtual population) keeps its connectivity without copying it, which halves the memory of
/// a population of full-resolution skins and bones.
#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    vertices: Vec<Point3<f64>>,
    triangles: Arc<[[u32; 3]]>,
}

impl Surface {
    pub fn new(vertices: Vec<Point3<f64>>, triangles: Vec<[u32; 3]>) -> Result<Self, String> {
        if triangles.is_empty() {
            return Err("a surface needs at least one triangle".into());
        }
        if let Some(t) = triangles
            .iter()
            .find(|t| t.iter().any(|&i| i as usize >= vertices.len()))
        {
            return Err(format!(
                "triangle {t:?} indexes past {} vertices",
                vertices.len()
            ));
        }
        if vertices.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
            return Err("non-finite vertex".into());
        }
        Ok(Surface {
            vertices,
            triangles: triangles.into(),
        })
    }

    pub fn vertices(&self) -> &[Point3<f64>] {
        &self.vertices
    }

    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    pub fn bounding_box(&self) -> (Point3<f64>, Point3<f64>) {
        self.vertices.iter().fold(
            (
                Point3::from([f64::INFINITY; 3]),
                Point3::from([f64::NEG_INFINITY; 3]),
            ),
            |(lo, hi), p| (lo.inf(p), hi.sup(p)),
        )
    }

    /// The same surface with every vertex mapped by `f`.
    pub fn map(&self, f: impl Fn(&Point3<f64>) -> Point3<f64>) -> Surface {
        Surface {
            vertices: self.vertices.iter().map(f).collect(),
            triangles: Arc::clone(&self.triangles),
        }
    }

    /// The wire mesh in `frame` (vertices as `f32` metres).
    pub fn to_wire(&self, frame: Frame) -> Mesh {
        Mesh {
            frame,
            vertices: self
                .vertices
                .iter()
                .map(|p| [p.x as f32, p.y as f32, p.z as f32])
                .collect(),
            triangles: self.triangles.to_vec(),
            normals: None,
        }
    }
}

/// One imported (or virtual) subject, in the cohort frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Subject {
    pub id: String,
    /// For a virtual subject of the [`virtual_population`], the real subject it was made from.
    pub derived_from: Option<String>,
    pub organs: BTreeMap<OrganKey, Surface>,
    /// Bone key (`rib_cage`, `sternum`, `spine`, `pelvis`, `sacrum`) to surface.
    pub bones: BTreeMap<String, Surface>,
    pub skin: Option<Surface>,
    /// For a subject imported from a volume, the box the volume images: its six outer
    /// faces, inside towards the volume ([`LabelVolume::faces`](super::import::volume::LabelVolume::faces)).
    /// A skin that reaches one of them was cut there (a CT's partial field of view).
    pub imaged: Option<Vec<CutPlane>>,
    pub skeleton: PartialSkeleton,
    /// What the import skipped, and why.
    pub notes: Vec<String>,
}

impl Subject {
    /// Whether this is a virtual (synthetic) subject.
    pub fn is_synthetic(&self) -> bool {
        self.derived_from.is_some()
    }

    /// The id of the real subject behind this one (its own id for a real subject).
    pub fn real_id(&self) -> &str {
        self.derived_from.as_deref().unwrap_or(&self.id)
    }
}

/// One row of `cohort.tsv`.
#[derive(Debug, Clone, PartialEq)]
pub enum SubjectSource {
    Nifti {
        volume: PathBuf,
        labels: PathBuf,
        table: TableKind,
        /// The CT whose body gives the skin, for a segmentation that labels organs only.
        ct: Option<PathBuf>,
    },
    Meshes {
        dir: PathBuf,
    },
}

/// A parsed cohort directory.
#[derive(Debug, Clone, PartialEq)]
pub struct CohortManifest {
    pub subjects: Vec<(String, SubjectSource)>,
}

impl CohortManifest {
    /// Reads `DIR/cohort.tsv`.
    pub fn read(dir: &Path) -> Result<Self, AriError> {
        Self::read_file(&dir.join("cohort.tsv"), dir)
    }

    /// Reads the manifest `path`, whose relative paths are relative to `dir`.
    pub fn read_file(path: &Path, dir: &Path) -> Result<Self, AriError> {
        let text = std::fs::read_to_string(path).map_err(|e| AriError::io(path, e))?;
        Self::parse(&text, path, dir)
    }

    /// Parses manifest text (`path` names it in errors; relative paths are relative to `dir`).
    pub fn parse(text: &str, path: &Path, dir: &Path) -> Result<Self, AriError> {
        let path = path.to_owned();
        let err = |message: String| AriError::Cohort {
            path: path.clone(),
            message,
        };
        let mut subjects: Vec<(String, SubjectSource)> = Vec::new();
        let mut lines = text
            .lines()
            .filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
        let header: Vec<&str> = lines
            .next()
            .ok_or_else(|| err("empty".into()))?
            .split('\t')
            .collect();
        const COLUMNS: [&str; 6] = ["subject", "kind", "path", "labels", "table", "ct"];
        if header != COLUMNS[..5] && header != COLUMNS {
            return Err(err(format!("header {header:?}")));
        }
        for line in lines {
            let f: Vec<&str> = line.split('\t').map(str::trim).collect();
            let (fields, ct) = match f.as_slice() {
                [a, b, c, d, e] if header.len() == 5 => ([*a, *b, *c, *d, *e], None),
                [a, b, c, d, e, ct] if header.len() == 6 => {
                    ([*a, *b, *c, *d, *e], (*ct != "-").then(|| dir.join(ct)))
                }
                _ => {
                    return Err(err(format!(
                        "row `{line}` has {} columns, not {}",
                        f.len(),
                        header.len()
                    )));
                }
            };
            let [id, kind, p, labels, table] = fields;
            let valid_id = !id.is_empty()
                && id.len() <= 64
                && id
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "_.-".contains(c));
            if !valid_id || subjects.iter().any(|(s, _)| s == id) {
                return Err(err(format!("invalid or repeated subject id `{id}`")));
            }
            let source = match kind {
                "nifti" => SubjectSource::Nifti {
                    volume: dir.join(p),
                    labels: dir.join(labels),
                    table: TableKind::parse(table)
                        .ok_or_else(|| err(format!("{id}: unknown table `{table}`")))?,
                    ct,
                },
                "meshes" if ct.is_none() => SubjectSource::Meshes { dir: dir.join(p) },
                "meshes" => return Err(err(format!("{id}: a mesh folder takes no `ct`"))),
                other => return Err(err(format!("{id}: unknown kind `{other}`"))),
            };
            subjects.push(((*id).to_owned(), source));
        }
        Ok(CohortManifest { subjects })
    }

    /// Imports every subject, in manifest order.
    pub fn import(&self, config: &ImportConfig) -> Result<Vec<Subject>, AriError> {
        self.subjects
            .iter()
            .map(|(id, source)| match source {
                SubjectSource::Nifti {
                    volume,
                    labels,
                    table,
                    ct,
                } => match ct {
                    Some(ct) => {
                        import::segmented_ct_subject(id, volume, labels, *table, ct, config)
                    }
                    None => import::nifti_subject(id, volume, labels, *table, config),
                },
                SubjectSource::Meshes { dir } => import::mesh_subject(id, dir),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_manifest_may_name_the_ct_of_a_segmentation() {
        let dir = Path::new("/cohort");
        let five = "subject\tkind\tpath\tlabels\ttable\nam\tnifti\tAM.nii.gz\tl.tsv\ticrp\n";
        let m = CohortManifest::parse(five, Path::new("m.tsv"), dir).unwrap();
        assert!(matches!(
            &m.subjects[0].1,
            SubjectSource::Nifti { ct: None, .. }
        ));
        let six = "subject\tkind\tpath\tlabels\ttable\tct\n\
                   ts\tnifti\tseg.nii.gz\tc.tsv\ttotalsegmentator\tct.nii.gz\n\
                   am\tnifti\tAM.nii.gz\tl.tsv\ticrp\t-\n\
                   hm\tmeshes\thubmap\t-\t-\t-\n";
        let m = CohortManifest::parse(six, Path::new("m.tsv"), dir).unwrap();
        let SubjectSource::Nifti { ct, .. } = &m.subjects[0].1 else {
            panic!("{m:?}");
        };
        assert_eq!(ct.as_deref(), Some(Path::new("/cohort/ct.nii.gz")));
        assert!(matches!(
            &m.subjects[1].1,
            SubjectSource::Nifti { ct: None, .. }
        ));
        // A row of the wrong width, and a CT for a mesh folder, are errors.
        let short = "subject\tkind\tpath\tlabels\ttable\tct\nam\tnifti\tAM.nii.gz\tl.tsv\ticrp\n";
        assert!(CohortManifest::parse(short, Path::new("m.tsv"), dir).is_err());
        let meshes_ct =
            "subject\tkind\tpath\tlabels\ttable\tct\nhm\tmeshes\thubmap\t-\t-\tct.nii.gz\n";
        assert!(CohortManifest::parse(meshes_ct, Path::new("m.tsv"), dir).is_err());
    }
}
