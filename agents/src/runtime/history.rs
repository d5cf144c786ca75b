//! Advanced publishers with a history cache, one per message key, declared on first use.
//!
//! Every session has its own keys (`same/v1/<site>/<bed>/<session>/<kind>`), so an agent
//! cannot declare its publishers up front. [`HistoryPublishers`] declares the advanced
//! publisher of a key the first time a message goes there, and keeps at most `capacity` of
//! them (the least recently used is undeclared first), so that late subscribers get the last
//! message of each recent session while memory stays bounded however many sessions come.

use std::collections::VecDeque;

use same_schemas::{Message, MessageKey, Namespace};
use tokio::sync::Mutex;

use super::bus::{Bus, BusError, TypedPublisher};

/// Samples each publisher keeps for late joiners: the latest message of its key.
const HISTORY: usize = 1;

/// The advanced publishers of one message kind, by key, least recently used first.
#[derive(Debug)]
pub struct HistoryPublishers<M> {
    bus: Bus,
    capacity: usize,
    publishers: Mutex<VecDeque<TypedPublisher<M>>>,
}

impl<M: Message> HistoryPublishers<M> {
    /// At most `capacity` (at least 1) keys keep a publisher and its history at a time.
    pub fn new(bus: Bus, capacity: usize) -> Self {
        Self {
            bus,
            capacity: capacity.max(1),
            publishers: Mutex::new(VecDeque::new()),
        }
    }

    /// Validates and puts `message` on its live key, through that key's advanced publisher.
    pub async fn publish(&self, message: &M) -> Result<MessageKey, BusError> {
        let key =
            MessageKey::for_route(&message.envelope().route, M::KIND).in_namespace(Namespace::Live);
        let mut publishers = self.publishers.lock().await;
        let publisher = match publishers.iter().position(|p| *p.key() == key) {
            Some(i) => publishers.remove(i),
            None => None,
        };
        let publisher = match publisher {
            Some(p) => p,
            None => {
                if publishers.len() >= self.capacity {
                    publishers.pop_front();
                }
                self.bus.declare_publisher::<M>(&key, HISTORY).await?
            }
        };
        let result = publisher.put(message).await;
        publishers.push_back(publisher);
        result.map(|()| key)
    }

    /// How many keys hold a publisher now (at most the capacity).
    pub async fn declared(&self) -> usize {
        self.publishers.lock().await.len()
    }
}
