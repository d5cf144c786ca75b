//! Typed publish and subscribe over Zenoh.
//!
//! Publishing validates and encodes; subscribing decodes and validates. A malformed or
//! invalid payload never reaches the handler and never kills the subscriber: it becomes an
//! `ErrorReport` on the error key of the payload's session (or `same/v1/_/_/_/error` when its
//! key is not a SAMe key) and a log line.

use std::marker::PhantomData;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use same_schemas::{
    BedId, Decoded, Envelope, ErrorReport, KeyFilter, Message, MessageId, MessageKey, MessageKind,
    Namespace, Producer, Route, SessionId, SiteId, ValidationError, codec,
};
use zenoh::Session;
use zenoh::bytes::Encoding;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::qos::CongestionControl;
use zenoh::sample::Sample;
use zenoh_ext::{
    AdvancedPublisher, AdvancedPublisherBuilderExt, AdvancedSubscriber,
    AdvancedSubscriberBuilderExt, CacheConfig, HistoryConfig, MissDetectionConfig, RecoveryConfig,
};

/// Heartbeat period of advanced publishers, which lets subscribers detect missed samples.
const HEARTBEAT: Duration = Duration::from_millis(500);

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
}

impl Bus {
    /// Wraps an open session; `producer` stamps the envelopes this bus creates.
    pub fn new(session: Session, producer: Producer) -> Self {
        Self {
            session,
            producer,
            rejected: Arc::new(AtomicU64::new(0)),
        }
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
        ErrorReport::about(
            self.envelope(input.route.clone(), [input.message_id.clone()]),
            cause,
            input.message_id.clone(),
            text,
        )
    }

    /// How many payloads this bus's subscribers have rejected.
    pub fn rejected(&self) -> u64 {
        self.rejected.load(Ordering::Relaxed)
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
        self.session
            .put(key, bytes)
            .encoding(Encoding::APPLICATION_JSON)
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
        let publisher = self
            .session
            .declare_publisher(k.clone())
            .encoding(Encoding::APPLICATION_JSON)
            .congestion_control(CongestionControl::Block)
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
        let sub = self
            .session
            .declare_subscriber(keyexpr)
            .await
            .map_err(zenoh_err("declare subscriber", keyexpr))?;
        Ok(TypedSubscriber {
            source: Source::Plain(sub),
            bus: self.clone(),
            _message: PhantomData,
        })
    }

    /// Subscribes through an advanced subscriber: it receives the history cached by advanced
    /// publishers that joined before it (late joiners), detects late publishers, and recovers
    /// missed samples through the publishers' heartbeats.
    pub async fn subscribe_with_history<T: Decoded>(
        &self,
        filter: &KeyFilter,
    ) -> Result<TypedSubscriber<T>, BusError> {
        let k = filter.to_string();
        let sub = self
            .session
            .declare_subscriber(k.clone())
            .history(HistoryConfig::default().detect_late_publishers())
            .recovery(RecoveryConfig::default().heartbeat())
            .subscriber_detection()
            .await
            .map_err(zenoh_err("declare advanced subscriber", &k))?;
        Ok(TypedSubscriber {
            source: Source::Advanced(sub),
            bus: self.clone(),
            _message: PhantomData,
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
                Err(err) => self.report_decode_error(&key, &bytes, &err).await,
            }
        }
        Ok(out)
    }

    /// Publishes an `ErrorReport` about a payload received on `key` that failed to decode.
    pub async fn report_decode_error(
        &self,
        key: &str,
        bytes: &[u8],
        err: &same_schemas::DecodeError,
    ) {
        self.rejected.fetch_add(1, Ordering::Relaxed);
        let route = MessageKey::parse(key).map_or_else(
            |_| not_applicable_route(),
            |k| Route {
                site: k.site,
                bed: k.bed,
                session: k.session,
            },
        );
        let offending = codec::peek_message_id(bytes);
        let envelope = self.envelope(route, offending.clone());
        let report = ErrorReport::from_decode(envelope, Some(key.to_owned()), offending, err);
        tracing::warn!(
            key,
            field = report.field.as_deref().unwrap_or(""),
            "rejected payload: {}",
            report.text
        );
        if let Err(e) = self.publish(&report).await {
            tracing::error!("could not publish the error report: {e}");
        }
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

#[derive(Debug)]
enum Source {
    Plain(Subscriber<FifoChannelHandler<Sample>>),
    Advanced(AdvancedSubscriber<FifoChannelHandler<Sample>>),
}

impl Source {
    async fn recv(&self) -> Option<Sample> {
        match self {
            Source::Plain(s) => s.recv_async().await.ok(),
            Source::Advanced(s) => s.recv_async().await.ok(),
        }
    }
}

/// A subscriber that yields only valid, decoded messages.
#[derive(Debug)]
pub struct TypedSubscriber<T> {
    source: Source,
    bus: Bus,
    _message: PhantomData<fn() -> T>,
}

impl<T: Decoded> TypedSubscriber<T> {
    /// The next valid message; invalid payloads are reported and skipped. `None` once the
    /// subscriber is closed.
    pub async fn recv(&self) -> Option<Received<T>> {
        loop {
            let sample = self.source.recv().await?;
            let key = sample.key_expr().as_str().to_owned();
            let bytes = sample.payload().to_bytes();
            tracing::trace!(key, bytes = bytes.len(), "sample");
            let zenoh_time_ns = zenoh_time_ns(&sample);
            match decode_sample::<T>(&key, &bytes) {
                Ok((key, message)) => {
                    return Some(Received {
                        key,
                        message,
                        zenoh_time_ns,
                    });
                }
                Err(err) => self.bus.report_decode_error(&key, &bytes, &err).await,
            }
        }
    }
}

/// The sample's Zenoh (HLC) timestamp, nanoseconds since the Unix epoch, if it has one.
fn zenoh_time_ns(sample: &Sample) -> Option<u64> {
    sample
        .timestamp()
        .map(|t| u64::try_from(t.get_time().to_duration().as_nanos()).unwrap_or(u64::MAX))
}

/// Decodes a payload received on `key`. Never panics.
pub fn decode_sample<T: Decoded>(
    key: &str,
    bytes: &[u8],
) -> Result<(MessageKey, T), same_schemas::DecodeError> {
    let parsed = MessageKey::parse(key).map_err(|e| same_schemas::DecodeError::Malformed {
        kind: "unknown",
        field: "<key>".into(),
        message: e.to_string(),
    })?;
    let message = T::decode_kind(parsed.kind, bytes)?;
    let route = &message.envelope_of().route;
    if route.site != parsed.site || route.bed != parsed.bed || route.session != parsed.session {
        return Err(same_schemas::DecodeError::Invalid {
            kind: parsed.kind.as_str(),
            error: ValidationError::at(
                "route",
                same_schemas::Violation::Other(format!(
                    "the envelope's route does not match the key `{key}`"
                )),
            )
            .in_field("envelope"),
        });
    }
    Ok((parsed, message))
}
