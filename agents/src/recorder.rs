//! The recorder agent: every message under a key expression, as received, into rotating MCAP
//! files. It declares a liveliness token so other agents can tell sessions are recorded.
//!
//! The agent is thin: decoding, channels, rotation and crash safety are `same-recordings`'.

use std::path::PathBuf;
use std::time::Duration;

use same_recordings::{Received, RecordingMetadata, RotatingWriter, RotationPolicy, WriterOptions};
use same_schemas::{AgentId, AgentRole, now_ns};
use zenoh_ext::{AdvancedSubscriberBuilderExt, HistoryConfig, RecoveryConfig};

use crate::runtime::{Bus, liveliness};

/// How often the chunk in progress is closed and flushed: a crash loses at most this much.
pub const FLUSH_EVERY: Duration = Duration::from_secs(1);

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
    pub agent: AgentId,
}

/// What a recording run wrote.
#[derive(Debug, Default)]
pub struct RecorderReport {
    pub files: Vec<PathBuf>,
    pub messages: u64,
    pub undecoded: u64,
}

/// Records until `stop` resolves, then finishes every file.
pub async fn run(
    bus: &Bus,
    config: &RecorderConfig,
    stop: impl std::future::Future<Output = ()>,
) -> anyhow::Result<RecorderReport> {
    std::fs::create_dir_all(&config.out_dir)
        .map_err(|e| anyhow::anyhow!("creating {}: {e}", config.out_dir.display()))?;
    let metadata = RecordingMetadata {
        same_version: env!("CARGO_PKG_VERSION").into(),
        host: config.agent.to_string(),
        assets: Vec::new(),
        config: [
            ("recorder.keyexpr".to_owned(), config.keyexpr.clone()),
            (
                "recorder.max_file_bytes".to_owned(),
                config.max_file_bytes.to_string(),
            ),
        ]
        .into(),
    };
    let policy = RotationPolicy {
        dir: config.out_dir.clone(),
        prefix: config.prefix.clone(),
        max_file_bytes: config.max_file_bytes,
    };
    let mut writer = RotatingWriter::new(policy, metadata, WriterOptions::default(), None)?;
    let subscriber = bus
        .session()
        .declare_subscriber(config.keyexpr.clone())
        .history(HistoryConfig::default().detect_late_publishers())
        .recovery(RecoveryConfig::default().heartbeat())
        .await
        .map_err(|e| anyhow::anyhow!("subscribing to {}: {e}", config.keyexpr))?;
    let _token = liveliness::declare(bus.session(), AgentRole::Recorder, &config.agent).await?;
    tracing::info!(keyexpr = %config.keyexpr, dir = %config.out_dir.display(), "recording");

    let mut report = RecorderReport::default();
    let mut flush = tokio::time::interval(FLUSH_EVERY);
    tokio::pin!(stop);
    loop {
        tokio::select! {
            () = &mut stop => break,
            _ = flush.tick() => writer.flush()?,
            sample = subscriber.recv_async() => {
                let Ok(sample) = sample else { break };
                let log_time_ns = sample
                    .timestamp()
                    .map_or_else(now_ns, |t| u64::try_from(t.get_time().to_duration().as_nanos()).unwrap_or(u64::MAX));
                let payload = sample.payload().to_bytes();
                match writer.write_received(sample.key_expr().as_str(), &payload, log_time_ns)? {
                    Received::Message(_) => report.messages += 1,
                    Received::Undecoded(why) => {
                        report.undecoded += 1;
                        tracing::warn!(key = %sample.key_expr(), "recorded an undecoded payload: {why}");
                    }
                }
            }
        }
    }
    report.files = writer.finish()?;
    Ok(report)
}
