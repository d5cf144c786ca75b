//! Audit by deterministic re-run: every stage output in a recording (grounded targets, body
//! states, anatomy states, probe initializations, and the stage errors) is computed again
//! from the recorded inputs, with the functions the agents use ([`cloud_agent::ground`] for
//! CSG, [`EdgeStages::run`] for body fit, ARI and ATI), and compared with the recording by
//! content, never by envelope ([`same_recordings::compare`]).
//!
//! - **Inputs.** CSG re-runs from the recorded complaint its target names; the edge stages
//!   re-run from the recorded observation and the *recorded* target their outputs name as
//!   parents, so each stage is audited on its own inputs.
//! - **Assets.** The asset hashes in the recorded envelopes are compared with the assets
//!   available now. A semantic database whose hash differs is looked up by hash in a
//!   content-addressed asset directory (`<dir>/<sha256>`); a body model or prior that
//!   differs cannot be loaded by this build (it carries only the committed ones). An output
//!   whose asset is not available is *not reproducible*: the audit fails and says which asset,
//!   and says whether the re-run with the asset available now happens to match.
//! - **Tolerance.** Bit for bit ([`Tolerance::Exact`]) when the recording was made by this
//!   version on this platform; otherwise the float tolerance [`CROSS_PLATFORM`]. The report
//!   says which applied and why.
//! - **Threads.** The report says how many threads the re-run had and which stages use
//!   more than one.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use same_recordings::{Difference, RecordedMessage, RecordingReader, Tolerance, compare_values};
use same_schemas::{
    AnyMessage, AssetKind, AssetRef, BodyObservation, Complaint, ErrorCause, GroundedTarget,
    MessageId, MessageKind, Producer, codec,
};
use serde::Serialize;

use crate::cli::ground::{LoadedGrounder, Method, load_grounder};
use crate::cloud_agent;
use crate::edge_stages::{BedConfig, EdgeStages, StageError};

/// The float tolerance across builds and platforms: 1e-6 absolute (a micrometre where the
/// unit is metres, a microradian for angles, 1e-6 of a score) or 1e-6 relative, whichever is
/// looser. Integers (ids, counts, times) are always compared exactly. f32 mesh vertices carry
/// about 6e-8 relative precision, well inside it.
pub const CROSS_PLATFORM: Tolerance = Tolerance::Float {
    abs: 1e-6,
    rel: 1e-6,
};

/// The platform a recording was made on: `<arch>-<os>` (metadata `build.platform`).
pub fn platform() -> String {
    format!("{}-{}", std::env::consts::ARCH, std::env::consts::OS)
}

/// How the audit compares numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ToleranceChoice {
    /// Exact when the recording's version and platform are this build's, else the float
    /// tolerance.
    #[default]
    Auto,
    /// Bit for bit.
    Exact,
    /// The documented cross-platform float tolerance.
    Float,
}

/// What the audit needs besides the recording.
#[derive(Debug, Clone, Default)]
pub struct AuditOptions {
    /// The CSG method; by default the one the recorded assets name (a MiniLM model asset
    /// means dense), else dense, the cloud agent's default.
    pub method: Option<Method>,
    pub tolerance: ToleranceChoice,
    /// A content-addressed asset directory: files named by their SHA-256.
    pub assets_dir: Option<PathBuf>,
    /// Models directory for the dense method.
    pub models_dir: Option<PathBuf>,
    /// The bed configuration the edge agent ran with (camera extrinsic, TCP offset), which
    /// the recording does not carry; without it the edge stages re-run with none.
    pub bed_config: Option<PathBuf>,
}

/// The outcome for one recorded output.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "verdict", rename_all = "snake_case")]
pub enum Verdict {
    /// The re-run gives the same content.
    Match,
    /// The content differs; the first difference.
    Mismatch {
        path: String,
        recorded: Option<serde_json::Value>,
        rerun: Option<serde_json::Value>,
    },
    /// The recorded output cannot be reproduced: an input or an asset is missing.
    NotReproducible {
        reason: String,
        /// Whether a re-run with what is available now matches anyway (`None`: no re-run).
        rerun_with_current_matches: Option<bool>,
    },
    /// Not a deterministic stage output (for example a target re-grounded by a command).
    Skipped { reason: String },
}

impl Verdict {
    fn of(difference: Option<Difference>) -> Self {
        match difference {
            None => Verdict::Match,
            Some(d) => Verdict::Mismatch {
                path: d.path,
                recorded: d.left,
                rerun: d.right,
            },
        }
    }
}

/// One recorded output and its verdict.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    /// The topic (Zenoh key) it was recorded on.
    pub topic: String,
    pub kind: MessageKind,
    /// Its message id, when the payload could be read.
    pub message_id: Option<String>,
    /// The stage re-run: `csg`, `edge` (body fit, ARI, ATI), or `decode`.
    pub stage: &'static str,
    #[serde(flatten)]
    pub verdict: Verdict,
}

/// A recorded asset against the asset available now.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AssetCheck {
    pub kind: AssetKind,
    pub name: String,
    pub recorded_sha256: String,
    /// The hash of the asset this audit uses for it; `None` when none is available.
    pub available_sha256: Option<String>,
    /// Where the available asset comes from (`committed`, or a path in the asset directory).
    pub source: Option<String>,
}

impl AssetCheck {
    /// Whether the recorded version is the one the audit re-runs with.
    pub fn available(&self) -> bool {
        self.available_sha256.as_deref() == Some(self.recorded_sha256.as_str())
    }
}

/// Which comparison applied, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ToleranceReport {
    /// `exact`, or `float`.
    pub mode: &'static str,
    /// Absolute and relative tolerance of the float mode.
    pub abs: Option<f64>,
    pub rel: Option<f64>,
    pub reason: String,
}

/// The threads the re-run had.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ThreadReport {
    /// `RAYON_NUM_THREADS`, if set (candle's CPU kernels use that many).
    pub rayon_num_threads: Option<String>,
    /// The cores available to this process.
    pub available_parallelism: usize,
    pub note: String,
}

/// The audit of one recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AuditReport {
    pub file: PathBuf,
    /// Earlier files of the session whose messages were read as inputs (a session that
    /// spans files), oldest first.
    pub earlier_files: Vec<PathBuf>,
    /// Recorded input messages (observations, complaints, outcomes, ...), not re-run.
    pub inputs: usize,
    /// Recorded outputs checked.
    pub checked: usize,
    pub matches: usize,
    pub mismatches: usize,
    pub not_reproducible: usize,
    pub skipped: usize,
    pub method: String,
    pub tolerance: ToleranceReport,
    pub threads: ThreadReport,
    pub assets: Vec<AssetCheck>,
    pub checks: Vec<Check>,
}

impl AuditReport {
    /// Whether every output was reproduced.
    pub fn passed(&self) -> bool {
        self.mismatches == 0 && self.not_reproducible == 0
    }

    /// The report as text: totals, assets, tolerance, threads, then every output that did
    /// not match with its first difference.
    pub fn to_text(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let _ = writeln!(s, "audit of {}", self.file.display());
        let _ = writeln!(
            s,
            "  {} outputs checked: {} match, {} mismatch, {} not reproducible, {} skipped ({} inputs)",
            self.checked,
            self.matches,
            self.mismatches,
            self.not_reproducible,
            self.skipped,
            self.inputs
        );
        for f in &self.earlier_files {
            let _ = writeln!(
                s,
                "  inputs also from the session's earlier file {}",
                f.display()
            );
        }
        let _ = writeln!(s, "  CSG method: {}", self.method);
        let _ = writeln!(
            s,
            "  comparison: {}{}; {}",
            self.tolerance.mode,
            match (self.tolerance.abs, self.tolerance.rel) {
                (Some(a), Some(r)) => format!(" (abs {a:e}, rel {r:e})"),
                _ => String::new(),
            },
            self.tolerance.reason
        );
        let _ = writeln!(
            s,
            "  threads: {} available, RAYON_NUM_THREADS {}; {}",
            self.threads.available_parallelism,
            self.threads.rayon_num_threads.as_deref().unwrap_or("unset"),
            self.threads.note
        );
        for a in &self.assets {
            let state = match (&a.available_sha256, a.available()) {
                (_, true) => format!("available ({})", a.source.as_deref().unwrap_or("committed")),
                (Some(now), false) => format!(
                    "NOT AVAILABLE: this build has {now}; put the recorded version in the asset directory"
                ),
                (None, false) => "NOT AVAILABLE".to_owned(),
            };
            let _ = writeln!(
                s,
                "  asset {:?} {} sha256 {}: {state}",
                a.kind, a.name, a.recorded_sha256
            );
        }
        for c in &self.checks {
            let id = c.message_id.as_deref().unwrap_or("?");
            match &c.verdict {
                Verdict::Match => {}
                Verdict::Mismatch {
                    path,
                    recorded,
                    rerun,
                } => {
                    let show = |v: &Option<serde_json::Value>| {
                        v.as_ref().map_or_else(|| "(absent)".to_owned(), short_json)
                    };
                    let _ = writeln!(
                        s,
                        "  MISMATCH {} {id} on {} ({}): first difference at {path}: recorded {}, re-run {}",
                        c.kind,
                        c.topic,
                        c.stage,
                        show(recorded),
                        show(rerun)
                    );
                }
                Verdict::NotReproducible {
                    reason,
                    rerun_with_current_matches,
                } => {
                    let _ = writeln!(
                        s,
                        "  NOT REPRODUCIBLE {} {id} on {}: {reason}{}",
                        c.kind,
                        c.topic,
                        match rerun_with_current_matches {
                            Some(true) =>
                                "; the re-run with the assets available now gives the same content",
                            Some(false) => "; the re-run with the assets available now differs",
                            None => "",
                        }
                    );
                }
                Verdict::Skipped { reason } => {
                    let _ = writeln!(s, "  skipped {} {id} on {}: {reason}", c.kind, c.topic);
                }
            }
        }
        let _ = writeln!(
            s,
            "  {}",
            if self.passed() {
                "PASS: every output reproduced"
            } else {
                "FAIL"
            }
        );
        s
    }
}

/// A JSON value for a one-line report, cut at 120 characters.
fn short_json(v: &serde_json::Value) -> String {
    let s = v.to_string();
    if s.chars().count() > 120 {
        format!("{}...", s.chars().take(117).collect::<String>())
    } else {
        s
    }
}

/// Why an audit could not run at all.
#[derive(Debug, thiserror::Error)]
pub enum AuditError {
    #[error(transparent)]
    Read(#[from] same_recordings::ReadError),
    #[error("loading the stages to re-run: {0:#}")]
    Stages(anyhow::Error),
}

/// A recorded message that decoded, with where it was recorded.
struct Decoded<'a> {
    recorded: &'a RecordedMessage,
    message: AnyMessage,
    /// From the audited file (else from an earlier file of its session).
    own: bool,
}

/// How many earlier files of a session the audit reads for inputs, at most.
pub const MAX_EARLIER_FILES: usize = 16;

/// Audits one recording file. `producer` stamps the envelopes of the re-run outputs (which
/// are never published and never compared).
pub fn audit(
    file: &Path,
    producer: &Producer,
    options: &AuditOptions,
) -> Result<AuditReport, AuditError> {
    let reader = RecordingReader::open(file)?;
    // A session that spans files: the earlier files' messages are inputs for this file's
    // outputs (only this file's outputs are checked).
    let earlier_files =
        same_recordings::session_chain::session_predecessors(file, MAX_EARLIER_FILES);
    let mut recorded = Vec::new();
    for f in &earlier_files {
        recorded.extend(RecordingReader::open(f)?.messages()?);
    }
    let earlier = recorded.len();
    recorded.extend(reader.messages()?);
    let metadata = reader.metadata()?;

    let mut checks = Vec::new();
    let mut decoded = Vec::new();
    let mut inputs = 0;
    for (i, m) in recorded.iter().enumerate() {
        let Some(kind) = m.kind() else { continue };
        let own = i >= earlier;
        match m.decode() {
            Ok(message) => decoded.push(Decoded {
                recorded: m,
                message,
                own,
            }),
            Err(_) if !own => {}
            Err(e) if is_output(kind) => checks.push(Check {
                topic: m.topic.clone(),
                kind,
                message_id: peek_message_id(&m.payload),
                stage: "decode",
                verdict: Verdict::Mismatch {
                    path: "$".into(),
                    recorded: Some(serde_json::Value::String(format!(
                        "a payload that does not decode: {e}"
                    ))),
                    rerun: None,
                },
            }),
            Err(_) => inputs += 1,
        }
    }
    inputs += decoded
        .iter()
        .filter(|d| d.own && !is_output(d.message.kind()))
        .count();

    let by_id: BTreeMap<&MessageId, &Decoded<'_>> = decoded
        .iter()
        .map(|d| (&d.message.envelope().message_id, d))
        .collect();
    let outputs: Vec<&Decoded<'_>> = decoded
        .iter()
        .filter(|d| d.own && is_output(d.message.kind()))
        .collect();

    // The assets: recorded against available now.
    let (method, method_source) = match options.method {
        Some(m) => (m, "given"),
        None => inferred_method(&outputs),
    };
    let recorded_db = recorded_assets(&outputs, AssetKind::SemanticDb);
    let (grounder, db_check) = load_csg(method, recorded_db.first(), options)?;
    let mut stages = EdgeStages::committed().map_err(AuditError::Stages)?;
    if let Some(path) = &options.bed_config {
        let bed = BedConfig::load(path).map_err(AuditError::Stages)?;
        stages = stages.with_bed(&bed).map_err(AuditError::Stages)?;
    }
    let mut assets: Vec<AssetCheck> = db_check.into_iter().collect();
    for recorded in recorded_assets(&outputs, AssetKind::BodyModel)
        .into_iter()
        .chain(recorded_assets(&outputs, AssetKind::Prior))
    {
        let now = stages
            .assets()
            .iter()
            .find(|a| a.kind == recorded.kind && a.name == recorded.name);
        assets.push(AssetCheck {
            kind: recorded.kind,
            name: recorded.name.clone(),
            recorded_sha256: recorded.sha256.clone(),
            available_sha256: now.map(|a| a.sha256.clone()),
            source: now.map(|_| "committed".to_owned()),
        });
    }
    let unavailable: BTreeSet<(AssetKind, String, String)> = assets
        .iter()
        .filter(|a| !a.available())
        .map(|a| (a.kind, a.name.clone(), a.recorded_sha256.clone()))
        .collect();

    let tolerance = tolerance(options.tolerance, &metadata, &outputs);
    let mode = match tolerance.mode {
        "exact" => Tolerance::Exact,
        _ => CROSS_PLATFORM,
    };
    let compare = |recorded: &serde_json::Value, rerun: &serde_json::Value| {
        compare_values(recorded, rerun, mode).difference
    };

    // CSG: every grounded target, and every CSG stage error, from its complaint.
    let csg_assets: Vec<AssetRef> = grounder.assets.clone();
    let mut edge_runs: BTreeMap<
        (MessageId, MessageId),
        Result<crate::edge_stages::EdgeOutputs, StageError>,
    > = BTreeMap::new();
    for d in &outputs {
        let envelope = d.message.envelope();
        let missing_assets: Vec<String> = envelope
            .assets
            .iter()
            .filter(|a| unavailable.contains(&(a.kind, a.name.clone(), a.sha256.clone())))
            .map(|a| format!("{:?} `{}` sha256 {}", a.kind, a.name, a.sha256))
            .collect();
        let check = |stage: &'static str, verdict: Verdict| Check {
            topic: d.recorded.topic.clone(),
            kind: d.message.kind(),
            message_id: Some(envelope.message_id.to_string()),
            stage,
            verdict,
        };
        let not_reproducible = |rerun_matches: Option<bool>| Verdict::NotReproducible {
            reason: format!(
                "the recorded asset version is not available: {}",
                missing_assets.join(", ")
            ),
            rerun_with_current_matches: rerun_matches,
        };
        let verdict_for = |diff: Option<Difference>| {
            if missing_assets.is_empty() {
                Verdict::of(diff)
            } else {
                not_reproducible(Some(diff.is_none()))
            }
        };
        match &d.message {
            AnyMessage::Target(t) => {
                if let Some(reason) = regrounded(envelope, &by_id) {
                    checks.push(check("csg", Verdict::Skipped { reason }));
                    continue;
                }
                let Some(complaint) = complaint_of(&t.complaint_message, &by_id) else {
                    checks.push(check(
                        "csg",
                        input_missing("complaint", &t.complaint_message),
                    ));
                    continue;
                };
                let rerun =
                    match cloud_agent::ground(producer, &grounder.grounder, &csg_assets, complaint)
                    {
                        Ok(target) => codec::content(&target),
                        Err(report) => codec::content(report.as_ref()),
                    };
                checks.push(check(
                    "csg",
                    verdict_for(compare(&codec::content(t), &rerun)),
                ));
            }
            AnyMessage::Error(e) if e.cause == ErrorCause::Stage => {
                let stage = e.stage.as_deref().unwrap_or_default();
                let Some(input) = e.message_id.as_ref() else {
                    checks.push(check(
                        "edge",
                        Verdict::Skipped {
                            reason: "the error names no input message".into(),
                        },
                    ));
                    continue;
                };
                if stage == "csg" {
                    let Some(complaint) = complaint_of(input, &by_id) else {
                        checks.push(check("csg", input_missing("complaint", input)));
                        continue;
                    };
                    let rerun = match cloud_agent::ground(
                        producer,
                        &grounder.grounder,
                        &csg_assets,
                        complaint,
                    ) {
                        Ok(target) => codec::content(&target),
                        Err(report) => codec::content(report.as_ref()),
                    };
                    checks.push(check(
                        "csg",
                        verdict_for(compare(&codec::content(e), &rerun)),
                    ));
                    continue;
                }
                let Some(target) = target_of(input, &by_id) else {
                    checks.push(check("edge", input_missing("target", input)));
                    continue;
                };
                let Some(observation) =
                    observation_before(d.recorded, &envelope.route.session, &decoded)
                else {
                    checks.push(check(
                        "edge",
                        Verdict::NotReproducible {
                            reason: "no observation of the session was recorded before the error"
                                .into(),
                            rerun_with_current_matches: None,
                        },
                    ));
                    continue;
                };
                let rerun = match stages.run(producer, observation, target) {
                    Ok(_) => serde_json::json!({ "stage": null, "text": "the stages succeed" }),
                    Err(err) => {
                        serde_json::json!({ "stage": err.stage(), "text": err.to_string() })
                    }
                };
                let recorded = serde_json::json!({ "stage": stage, "text": e.text });
                checks.push(check("edge", verdict_for(compare(&recorded, &rerun))));
            }
            AnyMessage::Error(_) => {}
            AnyMessage::Body(_) | AnyMessage::Anatomy(_) | AnyMessage::ProbeInit(_) => {
                let (Some(obs_id), Some(target_id)) =
                    (envelope.parents.first(), envelope.parents.get(1))
                else {
                    checks.push(check(
                        "edge",
                        Verdict::NotReproducible {
                            reason: "the envelope does not name its observation and target".into(),
                            rerun_with_current_matches: None,
                        },
                    ));
                    continue;
                };
                let (Some(observation), Some(target)) =
                    (observation_of(obs_id, &by_id), target_of(target_id, &by_id))
                else {
                    let missing = if observation_of(obs_id, &by_id).is_none() {
                        ("observation", obs_id)
                    } else {
                        ("target", target_id)
                    };
                    checks.push(check("edge", input_missing(missing.0, missing.1)));
                    continue;
                };
                let run = edge_runs
                    .entry((obs_id.clone(), target_id.clone()))
                    .or_insert_with(|| stages.run(producer, observation, target));
                let rerun = match (run, &d.message) {
                    (Ok(o), AnyMessage::Body(_)) => codec::content(&o.body),
                    (Ok(o), AnyMessage::Anatomy(_)) => codec::content(&o.anatomy),
                    (Ok(o), _) => codec::content(&o.probe),
                    (Err(e), _) => {
                        serde_json::json!({ "stage": e.stage(), "error": e.to_string() })
                    }
                };
                checks.push(check(
                    "edge",
                    verdict_for(compare(&content_of(&d.message), &rerun)),
                ));
            }
            _ => {}
        }
    }

    let count = |f: fn(&Verdict) -> bool| checks.iter().filter(|c| f(&c.verdict)).count();
    Ok(AuditReport {
        file: file.to_path_buf(),
        earlier_files,
        inputs,
        checked: checks.len(),
        matches: count(|v| matches!(v, Verdict::Match)),
        mismatches: count(|v| matches!(v, Verdict::Mismatch { .. })),
        not_reproducible: count(|v| matches!(v, Verdict::NotReproducible { .. })),
        skipped: count(|v| matches!(v, Verdict::Skipped { .. })),
        method: format!(
            "{} ({})",
            match method {
                Method::Dense => "dense",
                Method::Lexical => "lexical",
            },
            method_source
        ),
        threads: threads(method),
        tolerance,
        assets,
        checks,
    })
}

/// The kinds the stages produce.
fn is_output(kind: MessageKind) -> bool {
    matches!(
        kind,
        MessageKind::Target
            | MessageKind::Body
            | MessageKind::Anatomy
            | MessageKind::ProbeInit
            | MessageKind::Error
    )
}

fn content_of(message: &AnyMessage) -> serde_json::Value {
    match message {
        AnyMessage::Body(m) => codec::content(m),
        AnyMessage::Anatomy(m) => codec::content(m),
        AnyMessage::ProbeInit(m) => codec::content(m),
        AnyMessage::Target(m) => codec::content(m),
        AnyMessage::Error(m) => codec::content(m),
        _ => serde_json::Value::Null,
    }
}

fn input_missing(what: &str, id: &MessageId) -> Verdict {
    Verdict::NotReproducible {
        reason: format!("its {what} `{id}` is not in the recording"),
        rerun_with_current_matches: None,
    }
}

fn complaint_of<'a>(
    id: &MessageId,
    by_id: &BTreeMap<&MessageId, &'a Decoded<'_>>,
) -> Option<&'a Complaint> {
    let d: &'a Decoded<'_> = by_id.get(id).copied()?;
    match &d.message {
        AnyMessage::Complaint(c) => Some(c),
        _ => None,
    }
}

fn target_of<'a>(
    id: &MessageId,
    by_id: &BTreeMap<&MessageId, &'a Decoded<'_>>,
) -> Option<&'a GroundedTarget> {
    let d: &'a Decoded<'_> = by_id.get(id).copied()?;
    match &d.message {
        AnyMessage::Target(t) => Some(t),
        _ => None,
    }
}

fn observation_of<'a>(
    id: &MessageId,
    by_id: &BTreeMap<&MessageId, &'a Decoded<'_>>,
) -> Option<&'a BodyObservation> {
    let d: &'a Decoded<'_> = by_id.get(id).copied()?;
    match &d.message {
        AnyMessage::Observation(o) => Some(o),
        _ => None,
    }
}

/// The latest observation of `session` logged before `at` (for edge errors, whose envelope
/// names the target only; the edge agent uses the session's latest observation).
fn observation_before<'a>(
    at: &RecordedMessage,
    session: &same_schemas::SessionId,
    decoded: &'a [Decoded<'_>],
) -> Option<&'a BodyObservation> {
    decoded
        .iter()
        .filter(|d| d.recorded.log_time_ns <= at.log_time_ns)
        .filter_map(|d| match &d.message {
            AnyMessage::Observation(o) if o.envelope.route.session == *session => Some(o.as_ref()),
            _ => None,
        })
        .next_back()
}

/// Why a target is not a re-run of its complaint alone: it was grounded again on a command.
fn regrounded(
    envelope: &same_schemas::Envelope,
    by_id: &BTreeMap<&MessageId, &Decoded<'_>>,
) -> Option<String> {
    envelope.parents.iter().find_map(|p| match by_id.get(p).map(|d| &d.message) {
        Some(AnyMessage::Command(_)) => Some(format!(
            "re-grounded on command `{p}`, whose amended text the recording does not tie to a stage input"
        )),
        _ => None,
    })
}

/// The distinct assets of `kind` the outputs name, sorted.
fn recorded_assets(outputs: &[&Decoded<'_>], kind: AssetKind) -> Vec<AssetRef> {
    let set: BTreeSet<AssetRef> = outputs
        .iter()
        .flat_map(|d| d.message.envelope().assets.iter())
        .filter(|a| a.kind == kind)
        .cloned()
        .collect();
    set.into_iter().collect()
}

/// The CSG method the recorded targets name, and how it was found: dense when a target
/// names a MiniLM model asset; otherwise dense, the cloud agent's default, as an assumption.
fn inferred_method(outputs: &[&Decoded<'_>]) -> (Method, &'static str) {
    let minilm = outputs.iter().any(|d| {
        d.message
            .envelope()
            .assets
            .iter()
            .any(|a| a.kind == AssetKind::Model && a.name.to_lowercase().contains("minilm"))
    });
    if minilm {
        (Method::Dense, "from the recorded MiniLM model asset")
    } else {
        (
            Method::Dense,
            "assumed: the recorded targets name no model asset; pass --method if the cloud agent ran another",
        )
    }
}

/// The grounder to re-run CSG with: over the committed database when the recorded one is it
/// (or none is recorded), else over the recorded version from the asset directory.
fn load_csg(
    method: Method,
    recorded: Option<&AssetRef>,
    options: &AuditOptions,
) -> Result<(LoadedGrounder, Option<AssetCheck>), AuditError> {
    let committed =
        load_grounder(method, None, options.models_dir.clone()).map_err(AuditError::Stages)?;
    let Some(recorded) = recorded else {
        return Ok((committed, None));
    };
    let committed_sha = committed
        .assets
        .iter()
        .find(|a| a.kind == AssetKind::SemanticDb)
        .map(|a| a.sha256.clone());
    let check = |available: Option<String>, source: Option<String>| AssetCheck {
        kind: recorded.kind,
        name: recorded.name.clone(),
        recorded_sha256: recorded.sha256.clone(),
        available_sha256: available,
        source,
    };
    if committed_sha.as_deref() == Some(recorded.sha256.as_str()) {
        let c = check(committed_sha, Some("committed".into()));
        return Ok((committed, Some(c)));
    }
    let stored = options
        .assets_dir
        .as_ref()
        .map(|dir| dir.join(&recorded.sha256))
        .filter(|p| p.is_file());
    match stored {
        Some(path) => {
            let loaded = load_grounder(method, Some(&path), options.models_dir.clone())
                .map_err(AuditError::Stages)?;
            let sha = loaded
                .assets
                .iter()
                .find(|a| a.kind == AssetKind::SemanticDb)
                .map(|a| a.sha256.clone());
            let c = check(sha, Some(path.display().to_string()));
            Ok((loaded, Some(c)))
        }
        None => Ok((committed, Some(check(committed_sha, None)))),
    }
}

/// Exact on the same version and platform, else the float tolerance, as chosen.
fn tolerance(
    choice: ToleranceChoice,
    metadata: &same_recordings::RecordingMetadata,
    outputs: &[&Decoded<'_>],
) -> ToleranceReport {
    let exact = |reason: String| ToleranceReport {
        mode: "exact",
        abs: None,
        rel: None,
        reason,
    };
    let float = |reason: String| ToleranceReport {
        mode: "float",
        abs: Some(1e-6),
        rel: Some(1e-6),
        reason,
    };
    let here = platform();
    let version = env!("CARGO_PKG_VERSION");
    match choice {
        ToleranceChoice::Exact => exact("bit for bit, as asked".into()),
        ToleranceChoice::Float => float("the cross-platform float tolerance, as asked".into()),
        ToleranceChoice::Auto => {
            let recorded_platform = metadata.config.get("build.platform");
            let versions: BTreeSet<&str> = outputs
                .iter()
                .map(|d| d.message.envelope().producer.version.as_str())
                .collect();
            let same_version = versions.iter().all(|v| *v == version);
            match recorded_platform {
                Some(p) if *p == here && same_version => exact(format!(
                    "bit for bit: recorded by SAMe {version} on {here}, audited by the same"
                )),
                Some(p) => float(format!(
                    "recorded on {p} by producers {versions:?}, audited on {here} by SAMe {version}: documented float tolerance"
                )),
                None => float(format!(
                    "the recording does not name its platform; audited on {here}: documented float tolerance"
                )),
            }
        }
    }
}

fn threads(method: Method) -> ThreadReport {
    let rayon_num_threads = std::env::var("RAYON_NUM_THREADS").ok();
    let available_parallelism = std::thread::available_parallelism().map_or(1, |n| n.get());
    let note = match method {
        Method::Lexical => "body fit, ARI, ATI and lexical CSG run on one thread each: the thread count does not enter their outputs".to_owned(),
        Method::Dense => format!(
            "body fit, ARI and ATI run on one thread; dense CSG embeds each complaint with candle's CPU kernels here (threads: {}). The recording does not say how many the cloud agent had: a match shows these outputs do not depend on it, a mismatch confined to CSG scores points at it",
            rayon_num_threads.clone().unwrap_or_else(|| available_parallelism.to_string())
        ),
    };
    ThreadReport {
        rayon_num_threads,
        available_parallelism,
        note,
    }
}

/// The `envelope.message_id` of a payload that may not decode.
fn peek_message_id(payload: &[u8]) -> Option<String> {
    let v: serde_json::Value = serde_json::from_slice(payload).ok()?;
    Some(v.get("envelope")?.get("message_id")?.as_str()?.to_owned())
}
