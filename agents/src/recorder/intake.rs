//! The recorder's intake: every sample on its key expression, once.
//!
//! - A plain subscriber takes the live samples and an advanced one the publishers' history
//!   and recovered samples. Both feed one queue, and the second copy of a sample is dropped
//!   by its digest, as for every subscription with history (see [`crate::runtime::intake`]).
//! - The Zenoh callbacks never wait: they append to an unbounded queue whose backlog is
//!   bounded by bytes ([`BACKLOG_BYTES`]), so that the router's queue towards the recorder
//!   drains at network speed while the files are written. A sample past the budget is
//!   counted as `overloaded`, never dropped silently.
//! - The advanced subscriber's miss listener counts the samples that publishers' sequence
//!   numbers say were sent and that were not recovered (`missed`).

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use tokio::sync::mpsc;
use zenoh::pubsub::Subscriber;
use zenoh_ext::{
    AdvancedSubscriber, AdvancedSubscriberBuilderExt, HistoryConfig, Miss, RecoveryConfig,
    SampleMissListener,
};

use crate::runtime::Bus;
use crate::runtime::intake::{Seen, sample_digest};

/// The most bytes of payload the intake holds for the writer before it counts a sample as
/// overloaded (and drops it). At the recorder's measured throughput this is seconds of
/// backlog, far more than any burst on loopback.
pub const BACKLOG_BYTES: u64 = 512 * 1024 * 1024;

/// A sample as the intake hands it to the writer.
#[derive(Debug)]
pub struct Sample {
    pub key: String,
    pub payload: Vec<u8>,
    /// The sample's Zenoh (HLC) timestamp, else the time of receipt; ns since the Unix epoch.
    pub log_time_ns: u64,
}

/// The counters the callbacks share with the recorder.
#[derive(Debug, Default)]
struct Counters {
    backlog_bytes: AtomicU64,
    overloaded: AtomicU64,
    missed: AtomicU64,
}

/// The two subscribers, the miss listener and the queue they feed.
#[derive(Debug)]
pub struct Intake {
    _live: Subscriber<()>,
    _history: AdvancedSubscriber<()>,
    _misses: SampleMissListener<()>,
    queue: mpsc::UnboundedReceiver<Sample>,
    counters: Arc<Counters>,
    seen: Seen,
}

impl Intake {
    /// Subscribes to `keyexpr` live and with history.
    pub async fn declare(bus: &Bus, keyexpr: &str) -> anyhow::Result<Self> {
        let (tx, queue) = mpsc::unbounded_channel();
        let counters = Arc::new(Counters::default());
        let enqueue = {
            let counters = counters.clone();
            move |sample: zenoh::sample::Sample| {
                let payload = sample.payload().to_bytes().into_owned();
                let len = payload.len() as u64;
                if counters.backlog_bytes.fetch_add(len, Ordering::AcqRel) + len > BACKLOG_BYTES {
                    counters.backlog_bytes.fetch_sub(len, Ordering::AcqRel);
                    counters.overloaded.fetch_add(1, Ordering::Relaxed);
                    tracing::error!(key = %sample.key_expr(), "recorder backlog full: sample dropped");
                    return;
                }
                let log_time_ns = sample.timestamp().map_or_else(same_schemas::now_ns, |t| {
                    u64::try_from(t.get_time().to_duration().as_nanos()).unwrap_or(u64::MAX)
                });
                let _ = tx.send(Sample {
                    key: sample.key_expr().as_str().to_owned(),
                    payload,
                    log_time_ns,
                });
            }
        };
        let live = bus
            .session()
            .declare_subscriber(keyexpr.to_owned())
            .callback(enqueue.clone())
            .await
            .map_err(|e| anyhow::anyhow!("subscribing to {keyexpr}: {e}"))?;
        let history = bus
            .session()
            .declare_subscriber(keyexpr.to_owned())
            .history(HistoryConfig::default().detect_late_publishers())
            .recovery(RecoveryConfig::default().heartbeat())
            .callback(enqueue)
            .await
            .map_err(|e| anyhow::anyhow!("subscribing to {keyexpr} with history: {e}"))?;
        let misses = {
            let counters = counters.clone();
            history
                .sample_miss_listener()
                .callback(move |miss: Miss| {
                    counters
                        .missed
                        .fetch_add(u64::from(miss.nb()), Ordering::Relaxed);
                    tracing::error!(
                        source = ?miss.source(),
                        missed = miss.nb(),
                        "samples a publisher sent were not received"
                    );
                })
                .await
                .map_err(|e| anyhow::anyhow!("listening for missed samples: {e}"))?
        };
        Ok(Self {
            _live: live,
            _history: history,
            _misses: misses,
            queue,
            counters,
            seen: Seen::default(),
        })
    }

    /// The next sample, in order of arrival; `None` once both subscribers are gone.
    pub async fn next(&mut self) -> Option<Sample> {
        let sample = self.queue.recv().await?;
        self.counters
            .backlog_bytes
            .fetch_sub(sample.payload.len() as u64, Ordering::AcqRel);
        Some(sample)
    }

    /// The next sample already queued, without waiting (to drain the queue at a stop).
    pub fn try_next(&mut self) -> Option<Sample> {
        let sample = self.queue.try_recv().ok()?;
        self.counters
            .backlog_bytes
            .fetch_sub(sample.payload.len() as u64, Ordering::AcqRel);
        Some(sample)
    }

    /// Whether `sample` is the first copy of its key and bytes.
    pub fn first_copy(&mut self, sample: &Sample) -> bool {
        self.seen
            .first(&sample_digest(&sample.key, &sample.payload))
    }

    /// Samples the publishers' sequence numbers say were sent and were never received.
    pub fn missed(&self) -> u64 {
        self.counters.missed.load(Ordering::Relaxed)
    }

    /// Samples dropped because the backlog was full.
    pub fn overloaded(&self) -> u64 {
        self.counters.overloaded.load(Ordering::Relaxed)
    }
}
