//! Quality of service per message kind: the one table that says which messages may be
//! dropped under congestion and which must never be.
//!
//! Zenoh's default for a put is `CongestionControl::Drop`: when a transmission queue toward
//! a peer or router is full, the sample is discarded silently. That is right for a camera
//! stream, where the next frame supersedes the lost one, and wrong for a complaint or a probe
//! pose, whose loss leaves a patient's session unanswered. So every pipeline message is put
//! with `Block` (the publisher waits for room, back-pressure travels to the sender, nothing is
//! lost), and only the high-rate, superseded-by-the-next kinds (`camera`, `status`) may drop.
//! Everything is reliable, at one priority, so that no kind overtakes another.
//!
//! Back-pressure ends at the receiving agent's bounded work queue, which refuses with a
//! `busy` `ErrorReport` rather than growing (the cloud agent's `--queue`), and at the typed
//! subscriber's bounded queue, which reports an overflow rather than blocking its session
//! ([`super::bus::Bus::subscribe`]).

use same_schemas::{MessageKey, MessageKind};
use zenoh::qos::{CongestionControl, Priority};

/// How samples of one kind travel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    pub congestion: CongestionControl,
    pub priority: Priority,
}

/// The one priority of every SAMe sample. Zenoh keeps a publisher's order only within a
/// priority, and order matters (an observation before the target that uses it, a recording
/// in the order things happened), so no kind overtakes another.
pub const PRIORITY: Priority = Priority::DataHigh;

/// The quality of service of `kind`.
pub fn of_kind(kind: MessageKind) -> Qos {
    use MessageKind as K;
    let congestion = match kind {
        // Superseded by the next sample: drop rather than stall the pipeline behind them.
        K::Camera | K::Status => CongestionControl::Drop,
        K::Complaint
        | K::Target
        | K::Observation
        | K::Body
        | K::Anatomy
        | K::ProbeInit
        | K::Command
        | K::Outcome
        | K::Error => CongestionControl::Block,
    };
    Qos {
        congestion,
        priority: PRIORITY,
    }
}

/// The quality of service of a sample put on `key`: its kind's, or Zenoh's default
/// congestion control for a key outside SAMe's grammar.
pub fn of_key(key: &str) -> Qos {
    MessageKey::parse(key).map_or(
        Qos {
            congestion: CongestionControl::default(),
            priority: PRIORITY,
        },
        |k| of_kind(k.kind),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_superseded_kinds_may_be_dropped() {
        for kind in MessageKind::ALL {
            let droppable = matches!(kind, MessageKind::Camera | MessageKind::Status);
            assert_eq!(
                of_kind(kind).congestion == CongestionControl::Drop,
                droppable,
                "{kind:?}"
            );
        }
    }

    #[test]
    fn replayed_keys_keep_their_kind_and_foreign_keys_get_defaults() {
        let live = "same/v1/site-a/bed-1/s-1/probe_init";
        let replay = "same/replay/v1/site-a/bed-1/s-1/probe_init";
        assert_eq!(of_key(live), of_kind(MessageKind::ProbeInit));
        assert_eq!(of_key(replay), of_kind(MessageKind::ProbeInit));
        assert_eq!(of_key("not/ours").congestion, CongestionControl::default());
    }
}
