//! Replay timing: which message to publish next, on which key, and how long to wait before it.
//!
//! Pure logic: no Zenoh and no sleeping. The caller sleeps for each item's `delay` and then
//! publishes its `payload` on its `key`. Keys move to the replay namespace by default
//! (`same/replay/v1/...`: a replay never drives a live robot), and the session can be
//! remapped through [`MessageKey::with_session`]. Payloads are the recorded bytes, except
//! that a remapped session is written into the envelope's route too (subscribers accept a
//! message only when its route matches its key): such a payload is re-encoded from the
//! decoded message. An undecodable payload is replayed as recorded.
//!
//! By default only the pipeline's inputs are replayed ([`ReplaySelection::Inputs`]: what
//! comes from outside SAMe's stages), so that live agents compute the outputs again.

use std::borrow::Cow;
use std::time::Duration;

use same_schemas::{MessageKey, MessageKind, Namespace, SessionId};

use crate::reader::RecordedMessage;

/// A replay speed factor: 2.0 replays twice as fast as recorded; `f64::INFINITY` replays with
/// no waiting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplayRate(f64);

/// A rate that is not a positive number.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("replay rate {0} must be a positive number (or infinity for no waiting)")]
pub struct BadRate(pub f64);

impl ReplayRate {
    /// Real time.
    pub const REAL_TIME: ReplayRate = ReplayRate(1.0);
    /// No waiting between messages.
    pub const UNLIMITED: ReplayRate = ReplayRate(f64::INFINITY);

    /// A rate factor, which must be positive (NaN, zero and negatives are refused).
    pub fn new(factor: f64) -> Result<Self, BadRate> {
        if factor > 0.0 {
            Ok(Self(factor))
        } else {
            Err(BadRate(factor))
        }
    }

    /// The factor.
    pub fn factor(self) -> f64 {
        self.0
    }

    /// How long to wait for a recorded gap of `gap_ns` nanoseconds at this rate.
    pub fn scale(self, gap_ns: u64) -> Duration {
        if self.0 == 1.0 {
            Duration::from_nanos(gap_ns)
        } else {
            // Finite and non-negative: gap >= 0 and factor > 0; saturates at u64::MAX.
            Duration::from_nanos((gap_ns as f64 / self.0).round() as u64)
        }
    }
}

/// Which recorded messages a replay publishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ReplaySelection {
    /// What enters SAMe's stages from outside: complaints, camera frames, observations,
    /// commands and robot outcomes.
    #[default]
    Inputs,
    /// Every message with a SAMe key, outputs included.
    All,
}

impl ReplaySelection {
    /// The kinds the pipeline takes from outside.
    pub const INPUT_KINDS: [MessageKind; 5] = [
        MessageKind::Complaint,
        MessageKind::Camera,
        MessageKind::Observation,
        MessageKind::Command,
        MessageKind::Outcome,
    ];

    fn includes(self, kind: MessageKind) -> bool {
        match self {
            ReplaySelection::Inputs => Self::INPUT_KINDS.contains(&kind),
            ReplaySelection::All => true,
        }
    }
}

/// How to replay.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayOptions {
    pub rate: ReplayRate,
    /// Which messages to publish.
    pub selection: ReplaySelection,
    /// Start again from the first message after the last, for ever.
    pub looping: bool,
    /// Replace the session of every key.
    pub remap_session: Option<SessionId>,
    /// The namespace of the published keys; [`Namespace::Replay`] unless the caller knows
    /// better.
    pub namespace: Namespace,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            rate: ReplayRate::REAL_TIME,
            selection: ReplaySelection::default(),
            looping: false,
            remap_session: None,
            namespace: Namespace::Replay,
        }
    }
}

/// One message to publish.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayItem<'a> {
    /// Time to wait after publishing the previous item (zero for the first of each pass).
    pub delay: Duration,
    /// The key to publish on.
    pub key: MessageKey,
    /// The bytes to publish: the recorded ones, or re-encoded with the remapped route.
    pub payload: Cow<'a, [u8]>,
    pub message: &'a RecordedMessage,
    /// Which pass over the recording, from 0 (always 0 without looping).
    pub pass: u64,
}

/// The replay schedule of a recording's messages.
#[derive(Debug, Clone)]
pub struct Replay<'a> {
    messages: Vec<&'a RecordedMessage>,
    skipped: usize,
    options: ReplayOptions,
    next: usize,
    pass: u64,
}

impl<'a> Replay<'a> {
    /// Schedules the selected messages with a SAMe key (decoded or undecoded), in log-time
    /// order; others (Foxglove channels, foreign topics, unselected kinds) are skipped.
    pub fn new(messages: &'a [RecordedMessage], options: ReplayOptions) -> Self {
        let mut keyed: Vec<&RecordedMessage> = messages
            .iter()
            .filter(|m| {
                m.key
                    .as_ref()
                    .is_some_and(|k| options.selection.includes(k.kind))
            })
            .collect();
        keyed.sort_by_key(|m| m.log_time_ns);
        Self {
            skipped: messages.len() - keyed.len(),
            messages: keyed,
            options,
            next: 0,
            pass: 0,
        }
    }

    /// Messages left out: no SAMe key, or a kind not selected.
    pub fn skipped(&self) -> usize {
        self.skipped
    }

    /// Messages per pass.
    pub fn len(&self) -> usize {
        self.messages.len()
    }

    /// Whether there is nothing to replay.
    pub fn is_empty(&self) -> bool {
        self.messages.is_empty()
    }

    fn key(&self, message: &RecordedMessage) -> Option<MessageKey> {
        let key = message.key.clone()?.in_namespace(self.options.namespace);
        Some(match &self.options.remap_session {
            Some(s) => key.with_session(s.clone()),
            None => key,
        })
    }

    /// The payload with the envelope's session set to the remapped one.
    fn payload(&self, message: &'a RecordedMessage) -> Cow<'a, [u8]> {
        let Some(session) = &self.options.remap_session else {
            return Cow::Borrowed(&message.payload);
        };
        let remapped = message.decode().ok().and_then(|mut m| {
            m.envelope_mut().route.session = session.clone();
            m.encode().ok()
        });
        match remapped {
            Some(bytes) => Cow::Owned(bytes),
            None => Cow::Borrowed(&message.payload),
        }
    }
}

impl<'a> Iterator for Replay<'a> {
    type Item = ReplayItem<'a>;

    fn next(&mut self) -> Option<ReplayItem<'a>> {
        if self.next == self.messages.len() {
            if !self.options.looping || self.messages.is_empty() {
                return None;
            }
            self.next = 0;
            self.pass += 1;
        }
        let message = *self.messages.get(self.next)?;
        let delay = match self.next.checked_sub(1).and_then(|i| self.messages.get(i)) {
            Some(previous) => self
                .options
                .rate
                .scale(message.log_time_ns.saturating_sub(previous.log_time_ns)),
            None => Duration::ZERO,
        };
        self.next += 1;
        Some(ReplayItem {
            delay,
            key: self.key(message)?,
            payload: self.payload(message),
            message,
            pass: self.pass,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_must_be_positive() {
        assert!(ReplayRate::new(0.0).is_err());
        assert!(ReplayRate::new(-1.0).is_err());
        assert!(ReplayRate::new(f64::NAN).is_err());
        assert_eq!(
            ReplayRate::new(2.0).map(|r| r.scale(1_000)),
            Ok(Duration::from_nanos(500))
        );
        assert_eq!(ReplayRate::UNLIMITED.scale(u64::MAX), Duration::ZERO);
        assert_eq!(
            ReplayRate::REAL_TIME.scale(u64::MAX),
            Duration::from_nanos(u64::MAX)
        );
    }
}
