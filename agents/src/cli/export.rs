//! `same export FILES... --out DIR`: the dataset the posterior update learns from, as JSONL
//! (`DIR/poses.jsonl`): one row per executed pose (each recorded `Outcome`), with the
//! observation's keypoints, the anatomy state (organ centroids, scales, rotations and
//! uncertainties; meshes left out), the pose, the outcome `y` (1 when the organ was seen),
//! and hashes back to the recording: the file's SHA-256 and the content digest of every
//! message the row was built from. A corrupt input (exit 3) or one whose signature does not
//! hold (exit 4) stops the export before anything is written.

use std::fs::File;
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use same_recordings::RecordingReader;
use same_recordings::chain::{ProbeChain, chains};
use same_schemas::{AnyMessage, codec};
use serde_json::{Value, json};

/// Options of `same export`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The MCAP recordings.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Output directory; the dataset is `poses.jsonl` in it.
    #[arg(long)]
    pub out: PathBuf,
}

/// The name of the dataset file in the output directory.
pub const DATASET: &str = "poses.jsonl";

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    // Every input's structure, CRCs and signature first (exit 3 or 4, see `same audit`).
    for file in &args.files {
        if let Err(code) = super::audit::check_before_reading(file)? {
            return Ok(code);
        }
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let path = args.out.join(DATASET);
    let mut out = BufWriter::new(
        File::create(&path).with_context(|| format!("creating {}", path.display()))?,
    );
    let mut rows = 0;
    for file in &args.files {
        for row in rows_of(file)? {
            serde_json::to_writer(&mut out, &row)?;
            out.write_all(b"\n")?;
            rows += 1;
        }
    }
    out.flush()?;
    println!("{rows} rows to {}", path.display());
    Ok(ExitCode::SUCCESS)
}

/// The rows of one recording, in the order of its complaints.
pub fn rows_of(file: &Path) -> anyhow::Result<Vec<Value>> {
    let bytes = std::fs::read(file).with_context(|| format!("reading {}", file.display()))?;
    let sha256 = same_schemas::digest::sha256_hex(&bytes);
    let reader = RecordingReader::from_bytes(bytes)
        .with_context(|| format!("reading {}", file.display()))?;
    let messages: Vec<AnyMessage> = reader
        .messages()?
        .iter()
        .filter_map(|m| m.decode().ok())
        .collect();
    let recording = json!({ "file": file.display().to_string(), "sha256": sha256 });
    let mut rows = Vec::new();
    for (session, complaints) in chains(&messages) {
        for c in complaints {
            for t in &c.targets {
                for p in &t.probes {
                    for outcome in &p.outcomes {
                        rows.push(json!({
                            "recording": recording,
                            "session": session.to_string(),
                            "complaint": { "message_id": c.complaint.envelope.message_id, "digest": codec::content_digest(c.complaint), "complaint_id": c.complaint.complaint_id },
                            "target": { "message_id": t.target.envelope.message_id, "digest": codec::content_digest(t.target), "primary": t.target.primary },
                            "observation": observation(p),
                            "anatomy": anatomy(p),
                            "probe_init": { "message_id": p.probe.envelope.message_id, "digest": codec::content_digest(p.probe) },
                            "pose": {
                                "frame": outcome.executed_pose.frame,
                                "pose": outcome.executed_pose.pose,
                                "organ": outcome.organ,
                                "location": outcome.location,
                                "candidate_rank": outcome.candidate_rank,
                            },
                            "outcome": { "message_id": outcome.envelope.message_id, "digest": codec::content_digest(*outcome), "verdict": outcome.verdict, "verdict_source": outcome.verdict_source },
                            "y": u8::from(outcome.verdict.organ_seen),
                            "synthetic": p.probe.synthetic,
                        }));
                    }
                }
            }
        }
    }
    Ok(rows)
}

/// The observation's keypoints and source, without its skin mesh.
fn observation(p: &ProbeChain<'_>) -> Value {
    match p.observation {
        Some(o) => json!({
            "message_id": o.envelope.message_id,
            "digest": codec::content_digest(o),
            "source": o.source,
            "frame": o.frame,
            "keypoints_3d": o.keypoints_3d,
            "synthetic": o.synthetic,
        }),
        None => Value::Null,
    }
}

/// The anatomy state without meshes: per organ its centroid, scales, rotation and
/// uncertainty.
fn anatomy(p: &ProbeChain<'_>) -> Value {
    let Some(a) = p.anatomy else {
        return Value::Null;
    };
    let mut organs = codec::content(a)
        .get("organs")
        .cloned()
        .unwrap_or(Value::Null);
    if let Some(list) = organs.as_array_mut() {
        for organ in list.iter_mut().filter_map(Value::as_object_mut) {
            organ.remove("mesh");
        }
    }
    json!({
        "message_id": a.envelope.message_id,
        "digest": codec::content_digest(a),
        "acs": a.acs,
        "organs": organs,
    })
}
