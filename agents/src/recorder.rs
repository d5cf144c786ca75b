//! The recorder agent: every message under a key expression, as received, into MCAP files,
//! one open file per session (interleaved sessions each go to their own file), finished when
//! the session goes idle and rotated past a size limit. For each `BodyState`, `AnatomyState`
//! and `ProbeInitialization` it also writes Foxglove scene messages (`foxglove.SceneUpdate`,
//! `foxglove.FrameTransform`) into the session's file, so that the 3D panel shows the patient.
//! It declares a liveliness token so other agents can tell sessions are recorded.
//!
//! The agent is thin: decoding, channels, rotation, scenes and crash safety are
//! `same-recordings`'.

use std::path::PathBuf;
use std::time::Duration;

use same_recordings::scene::{SCENE_TOPIC, TRANSFORM_TOPIC};
use same_recordings::{
    Received, RecorderKey, RecordingMetadata, RotatingWriter, RotationPolicy, SceneMessage,
    SceneOptions, SceneRecorder, WriterOptions,
};
use same_schemas::{AgentId, AgentRole, AnyMessage, MessageKey, now_ns};

use crate::runtime::{Bus, liveliness};

mod intake;
pub use intake::BACKLOG_BYTES;
use intake::Intake;

/// How often the chunk in progress of every open file is closed and flushed: a crash loses
/// at most this much.
pub const FLUSH_EVERY: Duration = Duration::from_secs(1);

/// How long a session may stay quiet before its file is finished (by default).
pub const IDLE_CLOSE: Duration = Duration::from_secs(60);

/// Scene budgets of recordings: meshes decimated so that a scene message stays small (the
/// prior's 12 organs and 5 bone groups at 300 triangles and the skin at 3,000: about 0.95 MB
/// of JSON).
pub const SCENE_OPTIONS: SceneOptions = SceneOptions {
    max_triangles_per_organ: 300,
    max_skin_triangles: 3_000,
    arrow_length_m: 0.08,
    marker_diameter_m: 0.012,
    region_thickness_m: 0.002,
};

/// What the recorder records, and where.
#[derive(Debug, Clone)]
pub struct RecorderConfig {
    /// Key expression to record, for example `same/v1/**`.
    pub keyexpr: String,
    /// Output directory.
    pub out_dir: PathBuf,
    /// File name prefix.
    pub prefix: String,
    /// A file is rotated at the first chunk boundary past this size, bytes.
    pub max_file_bytes: u64,
    /// A session's file is finished once the session has been quiet this long.
    pub idle_close: Duration,
    /// Whether to write Foxglove scene messages.
    pub scenes: bool,
    pub agent: AgentId,
    /// The key every file is signed with; `None`: unsigned files (said once in the log and
    /// in each file's `same.signing` record).
    pub signing_key: Option<RecorderKey>,
}

/// What a recording run wrote.
#[derive(Debug, Default)]
pub struct RecorderReport {
    /// Every file written, in the order started.
    pub files: Vec<PathBuf>,
    pub messages: u64,
    pub undecoded: u64,
    /// Foxglove scene and transform messages written.
    pub scene_messages: u64,
    /// Second copies dropped (the live and the history subscriber both deliver a sample;
    /// a restarted recorder receives the publishers' history again).
    pub duplicates: u64,
    /// Samples that advanced publishers' sequence numbers say were sent and that neither
    /// subscriber received, even after recovery.
    pub missed: u64,
    /// Samples dropped because the intake's backlog was past [`BACKLOG_BYTES`].
    pub overloaded: u64,
}

/// The metadata every file of a recording run carries: this build, its platform (which the
/// audit uses to choose bit-exact or float-tolerant comparison) and the recorder's config.
pub fn metadata(config: &RecorderConfig) -> RecordingMetadata {
    RecordingMetadata {
        same_version: env!("CARGO_PKG_VERSION").into(),
        host: config.agent.to_string(),
        assets: Vec::new(),
        config: [
            ("recorder.keyexpr".to_owned(), config.keyexpr.clone()),
            (
                "recorder.max_file_bytes".to_owned(),
                config.max_file_bytes.to_string(),
            ),
            (
                "recorder.idle_close_s".to_owned(),
                config.idle_close.as_secs().to_string(),
            ),
            ("build.platform".to_owned(), crate::audit::platform()),
        ]
        .into(),
    }
}

/// Records until `stop` resolves, then finishes every file.
pub async fn run(
    bus: &Bus,
    config: &RecorderConfig,
    stop: impl std::future::Future<Output = ()>,
) -> anyhow::Result<RecorderReport> {
    std::fs::create_dir_all(&config.out_dir)
        .map_err(|e| anyhow::anyhow!("creating {}: {e}", config.out_dir.display()))?;
    let policy = RotationPolicy {
        dir: config.out_dir.clone(),
        prefix: config.prefix.clone(),
        max_file_bytes: config.max_file_bytes,
        idle_close_ns: u64::try_from(config.idle_close.as_nanos()).unwrap_or(u64::MAX),
    };
    let mut writer = RotatingWriter::new(policy, metadata(config), WriterOptions::default(), None)?
        .with_signing_key(config.signing_key.clone());
    match &config.signing_key {
        Some(key) => tracing::info!(
            fingerprint = %key.public().fingerprint(),
            public_key = %key.public().to_hex(),
            "signing recordings"
        ),
        None => tracing::warn!(
            "no signing key (--signing-key): recording UNSIGNED; each file says so in its same.signing record"
        ),
    }
    let mut scenes = SceneRecorder::new(SCENE_OPTIONS);
    let mut intake = Intake::declare(bus, &config.keyexpr).await?;
    let _token = liveliness::declare(bus.session(), AgentRole::Recorder, &config.agent).await?;
    tracing::info!(keyexpr = %config.keyexpr, dir = %config.out_dir.display(), "recording");

    let mut report = RecorderReport::default();
    let mut flush = tokio::time::interval(FLUSH_EVERY);
    tokio::pin!(stop);
    loop {
        tokio::select! {
            () = &mut stop => break,
            _ = flush.tick() => {
                writer.flush()?;
                for file in writer.close_idle(now_ns())? {
                    tracing::info!(file = %file.display(), "session idle: file finished");
                }
            }
            sample = intake.next() => {
                let Some(sample) = sample else { break };
                record(&mut writer, &mut scenes, &mut report, &mut intake, config, &sample)?;
            }
        }
    }
    // Stopped: what was received is written before the files are finished.
    while let Some(sample) = intake.try_next() {
        record(
            &mut writer,
            &mut scenes,
            &mut report,
            &mut intake,
            config,
            &sample,
        )?;
    }
    report.missed = intake.missed();
    report.overloaded = intake.overloaded();
    if report.missed + report.overloaded > 0 {
        tracing::error!(
            missed = report.missed,
            overloaded = report.overloaded,
            "the recording has gaps: samples the publishers' sequence numbers say were sent \
             were never received (missed), or arrived past the intake's backlog (overloaded)"
        );
    }
    report.files = writer.finish()?;
    Ok(report)
}

/// Records one sample from the intake: once, in its session's file, with its scenes.
fn record(
    writer: &mut RotatingWriter,
    scenes: &mut SceneRecorder,
    report: &mut RecorderReport,
    intake: &mut Intake,
    config: &RecorderConfig,
    sample: &intake::Sample,
) -> anyhow::Result<()> {
    if !intake.first_copy(sample) {
        report.duplicates += 1;
        return Ok(());
    }
    let (key, log_time_ns) = (sample.key.as_str(), sample.log_time_ns);
    match writer.write_received(key, &sample.payload, log_time_ns)? {
        Received::Message(message) => {
            report.messages += 1;
            if config.scenes {
                report.scene_messages += write_scene(writer, scenes, key, &message, log_time_ns)?;
            }
        }
        Received::Undecoded(why) => {
            report.undecoded += 1;
            tracing::warn!(key, "recorded an undecoded payload: {why}");
        }
    }
    Ok(())
}

/// Writes the scene messages of `message`, received on `key_expr`, into the file of the
/// key's session; returns how many.
fn write_scene(
    writer: &mut RotatingWriter,
    scenes: &mut SceneRecorder,
    key_expr: &str,
    message: &AnyMessage,
    log_time_ns: u64,
) -> anyhow::Result<u64> {
    let Ok(key) = MessageKey::parse(key_expr) else {
        return Ok(0);
    };
    let session = &key.session;
    let Some(file) = writer.current_path(session).map(|p| p.to_path_buf()) else {
        return Ok(0);
    };
    let mut n = 0;
    for m in scenes.scene_of(&file, message) {
        match m {
            SceneMessage::Update(u) => writer.write_foxglove(session, SCENE_TOPIC, &u, log_time_ns),
            SceneMessage::Transform(t) => {
                writer.write_foxglove(session, TRANSFORM_TOPIC, &t, log_time_ns)
            }
        }?;
        n += 1;
    }
    Ok(n)
}
