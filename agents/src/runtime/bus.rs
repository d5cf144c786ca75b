//! Typed publish and subscribe over Zenoh.
//!
//! Publishing validates and encodes; subscribing decodes and validates. A payload longer than
//! its kind's limit (`same_schemas::limits::max_payload_bytes`, checked before any parse),
//! malformed or invalid never reaches the handler and never kills the subscriber: it becomes
//! an `ErrorReport` on the error key of the payload's session (or `same/v1/_/_/_/error` when
//! its key is not a SAMe key) and a log line.
//!
//! Every subscriber has a bounded queue of [`SUBSCRIBER_QUEUE`] messages between Zenoh and its
//! reader. Samples are size-checked and decoded in the Zenoh callback, before the queue, so
//! only valid messages are queued: a flood of invalid payloads never fills it, and a valid
//! message never waits behind one. A reader that falls behind never blocks the session (which
//! would stall every other subscriber and queryable on it, and back-pressure the router): a
//! message that finds the queue full is dropped, and the drop is published as a `busy`
//! `ErrorReport` about that message, on its session's error key, and counted
//! ([`Bus::overflowed`]). So nothing is lost silently, and memory stays bounded under any
//! flood. How samples travel to the queue is [`super::qos`]'s table. Decoding in the callback
//! runs on Zenoh's receive task: it is bounded by the payload limits (a payload past its kind's
//! limit costs one comparison), and the agents would decode the message anyway.
//!
//! Reports about rejected input go through the bus's [`ReportLimiter`] (see
//! [`super::report_limit`]): a flood is not echoed one for one; what is suppressed is counted
//! ([`Bus::suppressed_reports`]) and carried in the next report's `suppressed` field.

use std::marker::PhantomData;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use same_schemas::{
    BedId, Decoded, Envelope, ErrorReport, KeyFilter, Message, MessageId, MessageKey, MessageKind,
    Namespace, Producer, Route, SessionId, SiteId, ValidationError, codec,
};
use tokio::sync::mpsc;
use zenoh::Session;
use zenoh::bytes::Encoding;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;
use zenoh_ext::{
    AdvancedPublisher, AdvancedPublisherBuilderExt, AdvancedSubscriber,
    AdvancedSubscriberBuilderExt, CacheConfig, HistoryConfig, MissDetectionConfig, RecoveryConfig,
};

use super::intake::{Seen, sample_digest};
use super::qos;
use super::report_limit::{ReportKey, ReportLimiter, ReportLimits, Verdict};

/// Heartbeat period of advanced publishers, which lets subscribers detect missed samples.
const HEARTBEAT: Duration = Duration::from_millis(500);

/// Decoded messages a subscriber holds for its reader before it drops (and reports) new ones.
pub const SUBSCRIBER_QUEUE: usize = 1024;

/// Why a publish or a declaration failed.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error("refusing to publish an invalid {kind} message: {error}")]
    Invalid {
        kind: MessageKind,
        error: ValidationError,
    },
    #[error("Zenoh {operation} on `{key}` failed: {message}")]
    Zenoh {
        operation: &'static str,
        key: String,
        message: String,
    },
}

fn zenoh_err<'a>(
    operation: &'static str,
    key: &'a str,
) -> impl FnOnce(zenoh::Error) -> BusError + 'a {
    move |e| BusError::Zenoh {
        operation,
        key: key.to_owned(),
        message: e.to_string(),
    }
}

/// A message received on a key, with the key parsed and the Zenoh timestamp, if any.
#[derive(Debug, Clone)]
pub struct Received<T> {
    pub key: MessageKey,
    pub message: T,
    /// The sample's Zenoh (HLC) timestamp, nanoseconds since the Unix epoch.
    pub zenoh_time_ns: Option<u64>,
}

/// A Zenoh session with SAMe's typed helpers. Cheap to clone.
#[derive(Clone, Debug)]
pub struct Bus {
    session: Session,
    producer: Producer,
    rejected: Arc<AtomicU64>,
    overflowed: Arc<AtomicU64>,
    reports: Arc<Mutex<ReportLimiter>>,
    /// The origin of the limiter's monotonic clock.
    started: Instant,
}

impl Bus {
    /// Wraps an open session; `producer` stamps the envelopes this bus creates.
    pub fn new(session: Session, producer: Producer) -> Self {
        Self {
            session,
            producer,
            rejected: Arc::new(AtomicU64::new(0)),
            overflowed: Arc::new(AtomicU64::new(0)),
            reports: Arc::new(Mutex::new(ReportLimiter::new(ReportLimits::default()))),
            started: Instant::now(),
        }
    }

    /// The same bus with other rates for its reports about rejected input (for every clone
    /// made after this call).
    #[must_use]
    pub fn with_report_limits(mut self, limits: ReportLimits) -> Self {
        self.reports = Arc::new(Mutex::new(ReportLimiter::new(limits)));
        self
    }

    /// The rates of the bus's reports about rejected input.
    pub fn report_limits(&self) -> ReportLimits {
        self.limiter().limits()
    }

    /// How many reports about rejected input the limiter suppressed (counted, logged at
    /// debug level, not published).
    pub fn suppressed_reports(&self) -> u64 {
        self.limiter().suppressed_total()
    }

    fn limiter(&self) -> std::sync::MutexGuard<'_, ReportLimiter> {
        self.reports.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Asks the limiter about a report on rejected input, received by the subscription (or
    /// query) `subscription` on a key of `kind`.
    fn admit(
        &self,
        subscription: &str,
        kind: Option<MessageKind>,
        cause: same_schemas::ErrorCause,
    ) -> Verdict {
        let key = ReportKey {
            subscription: subscription.to_owned(),
            kind,
            cause,
        };
        let now = self.started.elapsed();
        self.limiter().admit(&key, now)
    }

    /// The underlying session.
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// The producer stamped on envelopes this bus creates.
    pub fn producer(&self) -> &Producer {
        &self.producer
    }

    /// A fresh envelope for a message on `route`, computed from `parents`.
    pub fn envelope(&self, route: Route, parents: impl IntoIterator<Item = MessageId>) -> Envelope {
        Envelope::new(route, self.producer.clone()).with_parents(parents)
    }

    /// An error report about the input message whose envelope is `input`: on its route, with
    /// it as the parent.
    pub fn report(
        &self,
        input: &Envelope,
        cause: same_schemas::ErrorCause,
        text: impl Into<String>,
    ) -> ErrorReport {
        ErrorReport::answering(input, self.producer.clone(), cause, text)
    }

    /// How many payloads this bus's subscribers have rejected (too large, malformed or
    /// invalid).
    pub fn rejected(&self) -> u64 {
        self.rejected.load(Ordering::Relaxed)
    }

    /// How many messages this bus's subscribers have dropped because their reader was
    /// [`SUBSCRIBER_QUEUE`] messages behind (each one reported, within the report limits).
    pub fn overflowed(&self) -> u64 {
        self.overflowed.load(Ordering::Relaxed)
    }

    /// Validates, encodes and puts a message on its live key (route + kind).
    pub async fn publish<M: Message>(&self, message: &M) -> Result<MessageKey, BusError> {
        self.publish_in(Namespace::Live, message).await
    }

    /// Validates, encodes and puts a message on its key in `namespace`.
    pub async fn publish_in<M: Message>(
        &self,
        namespace: Namespace,
        message: &M,
    ) -> Result<MessageKey, BusError> {
        let key = MessageKey::for_route(&message.envelope().route, M::KIND).in_namespace(namespace);
        let bytes = encode(message)?;
        self.put_raw(&key.to_string(), bytes).await?;
        Ok(key)
    }

    /// Puts raw bytes as JSON on any key. For tools (replay, tests) that forward payloads.
    pub async fn put_raw(&self, key: &str, bytes: Vec<u8>) -> Result<(), BusError> {
        let qos = qos::of_key(key);
        self.session
            .put(key, bytes)
            .encoding(Encoding::APPLICATION_JSON)
            .congestion_control(qos.congestion)
            .priority(qos.priority)
            .await
            .map_err(zenoh_err("put", key))
    }

    /// Declares an advanced publisher on a message key, with a history cache of `history`
    /// samples so that late subscribers still receive them, and heartbeats for miss detection.
    pub async fn declare_publisher<M: Message>(
        &self,
        key: &MessageKey,
        history: usize,
    ) -> Result<TypedPublisher<M>, BusError> {
        let k = key.to_string();
        let qos = qos::of_kind(M::KIND);
        let publisher = self
            .session
            .declare_publisher(k.clone())
            .encoding(Encoding::APPLICATION_JSON)
            .congestion_control(qos.congestion)
            .priority(qos.priority)
            .cache(CacheConfig::default().max_samples(history.max(1)))
            .sample_miss_detection(MissDetectionConfig::default().heartbeat(HEARTBEAT))
            .publisher_detection()
            .await
            .map_err(zenoh_err("declare publisher", &k))?;
        Ok(TypedPublisher {
            publisher,
            key: key.clone(),
            _message: PhantomData,
        })
    }

    /// Subscribes to live messages matching `filter`. `T` is one message type (the filter's
    /// kind must be its own) or `AnyMessage`.
    pub async fn subscribe<T: Decoded>(
        &self,
        filter: &KeyFilter,
    ) -> Result<TypedSubscriber<T>, BusError> {
        self.subscribe_keyexpr(&filter.to_string()).await
    }

    /// Subscribes to any key expression (for `same watch`).
    pub async fn subscribe_keyexpr<T: Decoded>(
        &self,
        keyexpr: &str,
    ) -> Result<TypedSubscriber<T>, BusError> {
        let (queue, rx) = self.queue::<T>(keyexpr, None);
        let sub = self
            .session
            .declare_subscriber(keyexpr)
            .callback(queue)
            .await
            .map_err(zenoh_err("declare subscriber", keyexpr))?;
        Ok(TypedSubscriber {
            _source: Source::Plain(sub),
            messages: tokio::sync::Mutex::new(rx),
        })
    }

    /// Subscribes to raw payloads on any key expression: for CDR from a ROS 2 bridge, whose
    /// decoders bound what they read. The queue holds [`SUBSCRIBER_QUEUE`] samples; a sample
    /// that finds it full is dropped, counted and logged (these keys are not SAMe keys, whose
    /// error keys a report would go to).
    pub async fn subscribe_raw(&self, keyexpr: &str) -> Result<RawSubscriber, BusError> {
        let (tx, rx) = mpsc::channel::<Sample>(SUBSCRIBER_QUEUE);
        let overflowed = self.overflowed.clone();
        let filter = keyexpr.to_owned();
        let sub = self
            .session
            .declare_subscriber(keyexpr)
            .callback(move |sample: Sample| {
                if let Err(mpsc::error::TrySendError::Full(sample)) = tx.try_send(sample) {
                    overflowed.fetch_add(1, Ordering::Relaxed);
                    let key = sample.key_expr().as_str();
                    tracing::warn!(key, filter, "raw subscriber queue full: sample dropped");
                }
            })
            .await
            .map_err(zenoh_err("declare subscriber", keyexpr))?;
        Ok(RawSubscriber {
            _source: sub,
            samples: tokio::sync::Mutex::new(rx),
        })
    }

    /// Subscribes with history: a plain subscriber for the live samples and an advanced one
    /// for the history cached by advanced publishers that joined before it (late joiners),
    /// late publishers, and missed samples recovered through the publishers' heartbeats. Both
    /// feed one queue, and the second copy of a sample is dropped before it is decoded (see
    /// [`super::intake`] for why the advanced subscriber alone loses samples).
    pub async fn subscribe_with_history<T: Decoded>(
        &self,
        filter: &KeyFilter,
    ) -> Result<TypedSubscriber<T>, BusError> {
        let k = filter.to_string();
        let seen = Arc::new(Mutex::new(Seen::default()));
        let (queue, rx) = self.queue::<T>(&k, Some(seen));
        let live = self
            .session
            .declare_subscriber(k.clone())
            .callback(queue.clone())
            .await
            .map_err(zenoh_err("declare subscriber", &k))?;
        let history = self
            .session
            .declare_subscriber(k.clone())
            .history(HistoryConfig::default().detect_late_publishers())
            .recovery(RecoveryConfig::default().heartbeat())
            .subscriber_detection()
            .callback(queue)
            .await
            .map_err(zenoh_err("declare advanced subscriber", &k))?;
        Ok(TypedSubscriber {
            _source: Source::WithHistory { live, history },
            messages: tokio::sync::Mutex::new(rx),
        })
    }

    /// Queries `keyexpr` (queryables such as an edge agent's latest state) and returns the valid
    /// replies of type `T`; invalid ones are reported and skipped, as by a subscriber.
    pub async fn get<T: Decoded>(
        &self,
        keyexpr: &str,
        timeout: Duration,
    ) -> Result<Vec<Received<T>>, BusError> {
        let replies = self
            .session
            .get(keyexpr)
            .timeout(timeout)
            .await
            .map_err(zenoh_err("get", keyexpr))?;
        let mut out = Vec::new();
        while let Ok(reply) = replies.recv_async().await {
            let Ok(sample) = reply.result() else { continue };
            let key = sample.key_expr().as_str().to_owned();
            let bytes = sample.payload().to_bytes();
            match decode_sample::<T>(&key, &bytes) {
                Ok((key, message)) => out.push(Received {
                    key,
                    message,
                    zenoh_time_ns: zenoh_time_ns(sample),
                }),
                Err(err) => {
                    if let Some(report) = self.reject(keyexpr, &key, &bytes, &err) {
                        self.publish_report(&report).await;
                    }
                }
            }
        }
        Ok(out)
    }

    /// Queries the status queryable of agent `agent` in `role`: its status, or `None` when
    /// it did not answer within `timeout` or answered with something that is not a valid
    /// `AgentStatus` (logged).
    pub async fn status(
        &self,
        role: same_schemas::AgentRole,
        agent: &same_schemas::AgentId,
        timeout: Duration,
    ) -> Result<Option<same_schemas::AgentStatus>, BusError> {
        let key = same_schemas::keys::status_queryable(role, agent);
        let replies = self
            .session
            .get(&key)
            .timeout(timeout)
            .await
            .map_err(zenoh_err("get", &key))?;
        while let Ok(reply) = replies.recv_async().await {
            let Ok(sample) = reply.result() else { continue };
            match codec::decode(&sample.payload().to_bytes()) {
                Ok(status) => return Ok(Some(status)),
                Err(e) => tracing::warn!(key, "invalid status reply: {e}"),
            }
        }
        Ok(None)
    }

    /// Counts a payload received on `key` by `subscription` that failed to decode, and
    /// returns the `ErrorReport` to publish about it, or `None` when the limiter suppresses
    /// it. Synchronous and cheap when suppressed (nothing of the payload is read again), so
    /// that the Zenoh callback can call it under a flood.
    pub fn reject(
        &self,
        subscription: &str,
        key: &str,
        bytes: &[u8],
        err: &same_schemas::DecodeError,
    ) -> Option<ErrorReport> {
        self.rejected.fetch_add(1, Ordering::Relaxed);
        let kind = MessageKey::parse(key).ok().map(|k| k.kind);
        let cause = ErrorReport::cause_of(err);
        let Verdict::Publish { suppressed } = self.admit(subscription, kind, cause) else {
            tracing::debug!(key, "rejected payload, report suppressed: {err}");
            return None;
        };
        let (envelope, offending) = self.envelope_about(key, bytes);
        let report = ErrorReport::from_decode(envelope, Some(key.to_owned()), offending, err)
            .with_suppressed(suppressed);
        tracing::warn!(
            key,
            field = report.field.as_deref().unwrap_or(""),
            suppressed,
            "rejected payload: {}",
            report.text
        );
        Some(report)
    }

    /// Publishes an error report, logging a failure.
    async fn publish_report(&self, report: &ErrorReport) {
        if let Err(e) = self.publish(report).await {
            tracing::error!("could not publish the error report: {e}");
        }
    }

    /// Publishes `report` on `runtime` without waiting (from a Zenoh callback).
    fn spawn_report(&self, runtime: Option<&tokio::runtime::Handle>, report: ErrorReport) {
        match runtime {
            Some(runtime) => {
                let bus = self.clone();
                runtime.spawn(async move { bus.publish_report(&report).await });
            }
            None => tracing::error!("no runtime to publish the error report: {}", report.text),
        }
    }
}

impl Bus {
    /// An envelope for a report about the payload `bytes` received on `key`: on the key's
    /// route (or `_/_/_`), with the payload's message id, if readable, as the parent.
    fn envelope_about(&self, key: &str, bytes: &[u8]) -> (Envelope, Option<MessageId>) {
        let route = MessageKey::parse(key).map_or_else(
            |_| not_applicable_route(),
            |k| Route {
                site: k.site,
                bed: k.bed,
                session: k.session,
            },
        );
        let offending = codec::peek_message_id(bytes);
        (self.envelope(route, offending.clone()), offending)
    }

    /// The bounded queue between a subscriber on `filter` and its reader: the Zenoh callback
    /// that fills it, and the receiving end. The callback checks the payload's length and
    /// decodes it before queueing, so only valid messages are queued; a rejected payload is
    /// reported (rate-limited) from there. A message that finds the queue full is dropped and
    /// reported, and the callback returns at once, so the session is never blocked.
    fn queue<T: Decoded>(
        &self,
        filter: &str,
        seen: Option<Arc<Mutex<Seen>>>,
    ) -> (
        impl Fn(Sample) + Clone + Send + Sync + 'static,
        mpsc::Receiver<Received<T>>,
    ) {
        let (tx, rx) = mpsc::channel(SUBSCRIBER_QUEUE);
        let bus = self.clone();
        let filter = filter.to_owned();
        let runtime = tokio::runtime::Handle::try_current().ok();
        let callback = move |sample: Sample| {
            let key = sample.key_expr().as_str();
            let bytes = sample.payload().to_bytes();
            tracing::trace!(key, bytes = bytes.len(), "sample");
            if let Some(seen) = &seen {
                let mut seen = seen.lock().unwrap_or_else(PoisonError::into_inner);
                if !seen.first(&sample_digest(key, &bytes)) {
                    tracing::trace!(key, "second copy dropped");
                    return;
                }
            }
            let received = match decode_sample::<T>(key, &bytes) {
                Ok((key, message)) => Received {
                    key,
                    message,
                    zenoh_time_ns: zenoh_time_ns(&sample),
                },
                Err(err) => {
                    if let Some(report) = bus.reject(&filter, key, &bytes, &err) {
                        bus.spawn_report(runtime.as_ref(), report);
                    }
                    return;
                }
            };
            let Err(mpsc::error::TrySendError::Full(dropped)) = tx.try_send(received) else {
                return;
            };
            bus.overflowed.fetch_add(1, Ordering::Relaxed);
            tracing::warn!(key, filter, "subscriber queue full: message dropped");
            // Only the drop of a message that must not be lost is reported: not a camera frame
            // or a status (superseded by the next, see `qos`); and not an error report, whose
            // own report could feed itself. Those are counted and logged.
            let kind = dropped.key.kind;
            if kind == MessageKind::Error
                || qos::of_kind(kind).congestion != zenoh::qos::CongestionControl::Block
            {
                return;
            }
            if let Some(report) = bus.overflow_report(&filter, key, dropped.message.envelope_of()) {
                bus.spawn_report(runtime.as_ref(), report);
            }
        };
        (callback, rx)
    }

    /// The `busy` `ErrorReport` about a message on `key` (whose envelope is `input`) that a
    /// subscriber on `filter` dropped because its reader was [`SUBSCRIBER_QUEUE`] messages
    /// behind; `None` when the limiter suppresses it.
    fn overflow_report(&self, filter: &str, key: &str, input: &Envelope) -> Option<ErrorReport> {
        let busy = same_schemas::ErrorCause::Busy;
        let kind = MessageKey::parse(key).ok().map(|k| k.kind);
        let Verdict::Publish { suppressed } = self.admit(filter, kind, busy) else {
            return None;
        };
        let text = format!(
            "dropped, not processed: the subscriber on `{filter}` ({}) had {SUBSCRIBER_QUEUE} \
             messages waiting; publish again later",
            self.producer.name
        );
        Some(
            self.report(input, busy, text)
                .on_key(key)
                .with_suppressed(suppressed),
        )
    }
}

/// The route of messages that belong to no site, bed or session: `_/_/_`.
pub fn not_applicable_route() -> Route {
    Route {
        site: SiteId::na(),
        bed: BedId::na(),
        session: SessionId::na(),
    }
}

fn encode<M: Message>(message: &M) -> Result<Vec<u8>, BusError> {
    codec::encode(message).map_err(|error| BusError::Invalid {
        kind: M::KIND,
        error,
    })
}

/// An advanced publisher bound to one message key.
#[derive(Debug)]
pub struct TypedPublisher<M> {
    publisher: AdvancedPublisher<'static>,
    key: MessageKey,
    _message: PhantomData<fn(M)>,
}

impl<M: Message> TypedPublisher<M> {
    /// The key this publisher puts on.
    pub fn key(&self) -> &MessageKey {
        &self.key
    }

    /// Validates, encodes and puts a message. Its route must match the publisher's key.
    pub async fn put(&self, message: &M) -> Result<(), BusError> {
        let route = &message.envelope().route;
        if MessageKey::for_route(route, M::KIND).in_namespace(self.key.namespace) != self.key {
            return Err(BusError::Invalid {
                kind: M::KIND,
                error: ValidationError::at(
                    "envelope",
                    same_schemas::Violation::Other(format!(
                        "route does not match the publisher key {}",
                        self.key
                    )),
                ),
            });
        }
        let bytes = encode(message)?;
        let k = self.key.to_string();
        self.publisher
            .put(bytes)
            .await
            .map_err(zenoh_err("put", &k))
    }
}

/// A subscriber to payloads that are not SAMe messages (a ROS 2 bridge's CDR), with the
/// same bounded queue as a [`TypedSubscriber`].
#[derive(Debug)]
pub struct RawSubscriber {
    _source: Subscriber<()>,
    samples: tokio::sync::Mutex<mpsc::Receiver<Sample>>,
}

impl RawSubscriber {
    /// The next sample's key and payload; `None` once the subscriber is closed.
    pub async fn recv(&self) -> Option<(String, Vec<u8>)> {
        let sample = self.samples.lock().await.recv().await?;
        Some((
            sample.key_expr().as_str().to_owned(),
            sample.payload().to_bytes().into_owned(),
        ))
    }
}

/// The Zenoh subscriber feeding a [`TypedSubscriber`]'s queue; undeclared when dropped.
#[derive(Debug)]
enum Source {
    Plain(#[allow(dead_code)] Subscriber<()>),
    WithHistory {
        #[allow(dead_code)]
        live: Subscriber<()>,
        #[allow(dead_code)]
        history: AdvancedSubscriber<()>,
    },
}

/// A subscriber that yields only valid, decoded messages, through a bounded queue (see the
/// module documentation): payloads are checked and decoded before they are queued.
#[derive(Debug)]
pub struct TypedSubscriber<T> {
    _source: Source,
    messages: tokio::sync::Mutex<mpsc::Receiver<Received<T>>>,
}

impl<T: Decoded> TypedSubscriber<T> {
    /// The next valid message (invalid payloads were reported and skipped before the queue).
    /// `None` once the subscriber is closed.
    pub async fn recv(&self) -> Option<Received<T>> {
        self.messages.lock().await.recv().await
    }
}

/// The sample's Zenoh (HLC) timestamp, nanoseconds since the Unix epoch, if it has one.
fn zenoh_time_ns(sample: &Sample) -> Option<u64> {
    sample
        .timestamp()
        .map(|t| u64::try_from(t.get_time().to_duration().as_nanos()).unwrap_or(u64::MAX))
}

/// Decodes a payload received on `key` (see [`same_schemas::decode_for_key`]). Never panics.
pub fn decode_sample<T: Decoded>(
    key: &str,
    bytes: &[u8],
) -> Result<(MessageKey, T), same_schemas::DecodeError> {
    let parsed = MessageKey::parse(key).map_err(|e| same_schemas::DecodeError::Malformed {
        kind: "unknown",
        field: "<key>".into(),
        message: e.to_string(),
    })?;
    let message = same_schemas::decode_for_key(&parsed, bytes)?;
    Ok((parsed, message))
}
