//! What `same eval ari` and `same eval ati` share: the ICRP phantoms they import, and the
//! provenance that their reports carry.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context as _;
use same_edge::ari::instantiate::PRIOR_MANIFEST;
use same_edge::ari::prior::sha256_hex;
use same_edge::ati::eval::cohort::{self, RealSubject};
use same_edge::ati::eval::report::DocumentMeta;

/// The imported ICRP 110 phantoms, with their files' hashes and the import time.
pub struct Phantoms {
    pub subjects: Vec<RealSubject>,
    /// `(file, sha256)` of every input file, relative to the anatomy data folder.
    pub files: Vec<(String, String)>,
    /// Seconds.
    pub import_s: f64,
}

/// Imports the phantoms of `data/icrp110` (AM, AF and the label table).
pub fn import(data: &Path) -> anyhow::Result<Phantoms> {
    let icrp = data.join("icrp110");
    eprintln!("importing {} (ICRP AM, AF)", icrp.display());
    let t = Instant::now();
    let subjects = cohort::load_icrp(&icrp)?;
    let import_s = t.elapsed().as_secs_f64();
    let mut files = Vec::new();
    for name in ["AM.nii.gz", "AF.nii.gz", "labels.tsv"] {
        let p = icrp.join(name);
        let bytes = std::fs::read(&p).with_context(|| format!("{}", p.display()))?;
        files.push((format!("icrp110/{name}"), sha256_hex(&bytes)));
    }
    Ok(Phantoms {
        subjects,
        files,
        import_s,
    })
}

impl Phantoms {
    /// The report's provenance: `command` (to which ` --report FILE` is appended when
    /// given), the input hashes, the committed prior's hash, and the timings since `start`.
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
        Ok(DocumentMeta {
            command: format!("{command}{report}"),
            data: self.files,
            committed_prior_sha256: manifest["sha256"].as_str().unwrap_or("?").to_owned(),
            import_s: self.import_s,
            total_s: start.elapsed().as_secs_f64(),
        })
    }
}
