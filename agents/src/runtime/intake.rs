//! Intake that misses nothing and delivers nothing twice.
//!
//! Why two subscribers. zenoh-ext's advanced subscriber (history for late joiners, recovery
//! of missed samples) orders the samples of a source that carries no sequence number by their
//! HLC timestamp, and drops one whose timestamp is not newer than the last it delivered. The
//! samples of plain `put`s (the triage CLI, a third-party client, an ultrasound segmenter)
//! carry no sequence number, and a router stamps all of them with its own clock, so the
//! samples of several publishers share one "source": when the router stamps them in one order
//! and delivers them in another, the advanced subscriber drops the late one silently.
//! Measured over loopback (`tests/no_loss.rs`): three publishers × 800 complaints with
//! SAMe's blocking QoS, a plain subscriber received all 2,400, the advanced one 2,399.
//!
//! So every subscription that needs history has both: a plain subscriber for the live samples
//! (it delivers everything the router forwards) and an advanced one for the history of
//! publishers that were there first and for recovery. Both feed one queue, and [`Seen`]
//! drops the second copy of each sample before it is decoded: by the digest of its key and
//! bytes ([`sample_digest`]), so that undecodable payloads, which have no trusted message id,
//! are deduplicated too, and a forged payload that reuses a message id cannot hide the real
//! message. Two copies of one message (the live sample and its history replay) are the same
//! bytes.

use std::collections::{HashSet, VecDeque};

use sha2::{Digest, Sha256};

/// The digest that identifies a sample: SHA-256 over the key's length (u64, little-endian),
/// the key and the payload.
pub fn sample_digest(key: &str, payload: &[u8]) -> [u8; 32] {
    Sha256::new()
        .chain_update((key.len() as u64).to_le_bytes())
        .chain_update(key.as_bytes())
        .chain_update(payload)
        .finalize()
        .into()
}

/// How many samples a subscription remembers to drop the second copy of one. Far
/// more than the history and recovery depth of any publisher (the second copy arrives within
/// a history query or a heartbeat of the first).
pub const SEEN_CAPACITY: usize = 65_536;

/// A bounded memory of the samples delivered (their digests): the oldest is forgotten first.
#[derive(Debug)]
pub struct Seen {
    order: VecDeque<[u8; 32]>,
    ids: HashSet<[u8; 32]>,
    capacity: usize,
}

impl Default for Seen {
    fn default() -> Self {
        Self::with_capacity(SEEN_CAPACITY)
    }
}

impl Seen {
    /// A memory of at most `capacity` ids (at least one).
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            order: VecDeque::new(),
            ids: HashSet::new(),
            capacity: capacity.max(1),
        }
    }

    /// Records `id`; `true` when it is new, `false` for a message delivered before.
    pub fn first(&mut self, id: &[u8; 32]) -> bool {
        if self.ids.contains(id) {
            return false;
        }
        if self.order.len() == self.capacity {
            if let Some(old) = self.order.pop_front() {
                self.ids.remove(&old);
            }
        }
        self.order.push_back(*id);
        self.ids.insert(*id);
        true
    }

    /// How many ids it remembers now.
    pub fn len(&self) -> usize {
        self.order.len()
    }

    /// Whether it remembers none.
    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn id(n: usize) -> [u8; 32] {
        sample_digest("same/v1/s/b/c/complaint", format!("payload {n}").as_bytes())
    }

    #[test]
    fn the_second_copy_is_dropped_and_the_oldest_forgotten_first() {
        let mut seen = Seen::with_capacity(3);
        assert!(seen.first(&id(1)));
        assert!(!seen.first(&id(1)), "a second copy");
        assert!(seen.first(&id(2)));
        assert!(seen.first(&id(3)));
        assert!(seen.first(&id(4)), "past capacity, 1 is forgotten");
        assert_eq!(seen.len(), 3);
        assert!(seen.first(&id(1)), "forgotten, so new again");
        assert!(!seen.first(&id(4)));
    }
}
