//! What `same eval ari` and `same eval ati` share: the ICRP phantoms they import, and the
//! provenance that their reports carry.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context as _;
use same_edge::ari::cohort::Subject;
use same_edge::ari::import::labels::TableKind;
use same_edge::ari::instantiate::PRIOR_MANIFEST;
use same_edge::ati::eval::cohort::{self, RealSubject};
use same_edge::ati::eval::report::DocumentMeta;
use same_schemas::digest::sha256_hex;

/// The imported ICRP 110 phantoms (scored), the HuBMAP male and the TotalSegmentator
/// example (training only), with their files' hashes and the import time.
pub struct Phantoms {
    pub subjects: Vec<RealSubject>,
    /// Real subjects that train every prior but are not scored: the HuBMAP male (no
    /// labelled volume) and the TotalSegmentator example (a partial field of view: its
    /// skeleton above T11 is extrapolated by the body model, so scoring on it would measure
    /// the body fit, not the prior; its aorta and inferior vena cava are the only ones).
    pub training_only: Vec<Subject>,
    /// `(file, sha256)` of every input file, relative to the anatomy data folder.
    pub files: Vec<(String, String)>,
    /// The training-only subjects left out ([`Phantoms::leave_out`]).
    pub left_out: Vec<String>,
    /// Seconds.
    pub import_s: f64,
}

/// Imports the phantoms of `data/icrp110` (AM, AF and the label table), the HuBMAP male
/// meshes of `data/hubmap_vh_male` and the TotalSegmentator example of
/// `data/totalsegmentator_example` (segmentation, classes and CT), each with its
/// conditioning skeleton (the body model fitted to its skin).
pub fn import(data: &Path) -> anyhow::Result<Phantoms> {
    let icrp = data.join("icrp110");
    let hubmap = data.join("hubmap_vh_male");
    let totalseg = data.join("totalsegmentator_example");
    eprintln!(
        "importing {} (ICRP AM, AF), {} and {} (training only)",
        icrp.display(),
        hubmap.display(),
        totalseg.display()
    );
    let t = Instant::now();
    let subjects = cohort::load_icrp(&icrp)?;
    let training_only = vec![
        cohort::load_meshes("hubmap_vh_male", &hubmap)?,
        cohort::load_segmented_ct(
            "totalseg_example",
            &totalseg.join("seg.nii.gz"),
            &totalseg.join("classes.tsv"),
            TableKind::TotalSegmentator,
            &totalseg.join("ct.nii.gz"),
        )?,
    ];
    let import_s = t.elapsed().as_secs_f64();
    let digest = |p: &Path| -> anyhow::Result<String> {
        let bytes = std::fs::read(p).with_context(|| format!("{}", p.display()))?;
        Ok(sha256_hex(&bytes))
    };
    let mut files = Vec::new();
    for name in ["AM.nii.gz", "AF.nii.gz", "labels.tsv"] {
        files.push((format!("icrp110/{name}"), digest(&icrp.join(name))?));
    }
    for name in ["seg.nii.gz", "classes.tsv", "ct.nii.gz"] {
        files.push((
            format!("totalsegmentator_example/{name}"),
            digest(&totalseg.join(name))?,
        ));
    }
    // The mesh folder as one line: sha256 over its sorted `name sha256` lines.
    let mut meshes: Vec<PathBuf> = std::fs::read_dir(&hubmap)
        .with_context(|| format!("{}", hubmap.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "glb"))
        .collect();
    meshes.sort();
    let mut listing = String::new();
    for m in &meshes {
        let name = m
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        listing += &format!("{name} {}\n", digest(m)?);
    }
    files.push((
        format!(
            "hubmap_vh_male/*.glb ({} files, sha256 of their `name sha256` lines)",
            meshes.len()
        ),
        sha256_hex(listing.as_bytes()),
    ));
    Ok(Phantoms {
        subjects,
        training_only,
        files,
        left_out: Vec::new(),
        import_s,
    })
}

/// A cohort ablation of the evaluations: training-only subjects left out of every prior.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct Ablation {
    /// Leave this training-only subject (`hubmap_vh_male`, `totalseg_example`) out of every
    /// prior; repeatable.
    #[arg(long = "without", value_name = "SUBJECT")]
    pub without: Vec<String>,
}

impl Phantoms {
    /// Drops the training-only subjects that `ablation` names (an error for an id that is not
    /// one of them).
    pub fn leave_out(&mut self, ablation: &Ablation) -> anyhow::Result<()> {
        for id in &ablation.without {
            let before = self.training_only.len();
            self.training_only.retain(|s| &s.id != id);
            anyhow::ensure!(
                self.training_only.len() < before,
                "--without {id}: not a training-only subject (those are {:?})",
                self.training_only.iter().map(|s| &s.id).collect::<Vec<_>>()
            );
            self.left_out.push(id.clone());
        }
        Ok(())
    }

    /// The report's provenance: `command` (to which ` --without SUBJECT` for each subject
    /// left out and ` --report FILE` are appended), the input hashes, the committed prior's
    /// hash, and the timings since `start`.
    pub fn meta(
        self,
        command: String,
        report: Option<&PathBuf>,
        start: Instant,
    ) -> anyhow::Result<DocumentMeta> {
        let manifest: serde_json::Value = serde_json::from_str(PRIOR_MANIFEST)?;
        let report = report
            .map(|p| format!(" --report {}", p.display()))
            .unwrap_or_default();
        let without: String = self
            .left_out
            .iter()
            .map(|id| format!(" --without {id}"))
            .collect();
        Ok(DocumentMeta {
            command: format!("{command}{without}{report}"),
            data: self.files,
            committed_prior_sha256: manifest["sha256"].as_str().unwrap_or("?").to_owned(),
            import_s: self.import_s,
            total_s: start.elapsed().as_secs_f64(),
        })
    }
}

/// Prints an evaluation report and, when `report` is given, writes it there too.
pub fn publish(md: &str, report: Option<&Path>) -> anyhow::Result<()> {
    print!("{md}");
    if let Some(path) = report {
        std::fs::write(path, md).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use same_edge::ari::skeleton::PartialSkeleton;

    fn training_only(id: &str) -> Subject {
        Subject {
            id: id.into(),
            derived_from: None,
            organs: Default::default(),
            bones: Default::default(),
            skin: None,
            imaged: None,
            skeleton: PartialSkeleton::default(),
            notes: Vec::new(),
        }
    }

    #[test]
    fn an_ablation_leaves_out_named_training_only_subjects_and_says_so() {
        let mut p = Phantoms {
            subjects: Vec::new(),
            training_only: vec![training_only("hubmap_vh_male"), training_only("totalseg")],
            files: Vec::new(),
            left_out: Vec::new(),
            import_s: 0.0,
        };
        let ablation = |ids: &[&str]| Ablation {
            without: ids.iter().map(|s| s.to_string()).collect(),
        };
        let err = p.leave_out(&ablation(&["icrp_am"])).unwrap_err();
        assert!(
            err.to_string().contains("not a training-only subject"),
            "{err}"
        );
        p.leave_out(&ablation(&["totalseg"])).unwrap();
        let ids: Vec<&str> = p.training_only.iter().map(|s| s.id.as_str()).collect();
        assert_eq!(ids, ["hubmap_vh_male"]);
        let meta = p
            .meta("same eval ari".into(), None, Instant::now())
            .unwrap();
        assert_eq!(meta.command, "same eval ari --without totalseg");
    }
}
