//! Rate limits on the error reports an agent publishes about rejected input, so that a flood
//! of bad messages is not echoed onto the bus one for one.
//!
//! Reports are limited per [`ReportKey`], the subscription that rejected the payload, the
//! kind its key names and the cause, and by one global bucket per agent. The key never holds
//! the payload's key expression: keys carry session ids, and a flood spread over many
//! sessions would get a bucket for each. A report is published when both its key's bucket
//! and the global bucket have a token; otherwise it is suppressed and counted. The count of
//! reports suppressed since the previous published one goes out in that next report's
//! `suppressed` field, and the running total in the agent's `AgentStatus`.
//!
//! The buckets are GCRA token buckets in integer nanoseconds of a monotonic clock that the
//! caller passes in ([`ReportLimiter::admit`]), so the limiter is deterministic: the same
//! sequence of keys and times gives the same verdicts.

use std::collections::HashMap;
use std::time::Duration;

use same_schemas::{ErrorCause, MessageKind};

/// What a report is about, for its bucket.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct ReportKey {
    /// The key expression of the subscription (or query) that rejected the payload.
    pub subscription: String,
    /// The kind the payload's key names; `None` when it is not a SAMe key.
    pub kind: Option<MessageKind>,
    pub cause: ErrorCause,
}

/// A token bucket's shape: `burst` reports at once, refilled at `per_second`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rate {
    /// Tokens a full bucket holds (at least 1).
    pub burst: u32,
    /// Tokens added per second (at least 1).
    pub per_second: u32,
}

impl Rate {
    /// Nanoseconds between two tokens.
    fn interval_ns(self) -> u64 {
        1_000_000_000 / u64::from(self.per_second.max(1))
    }

    /// How far ahead of now a bucket's theoretical arrival time may run: `burst - 1` tokens.
    fn tolerance_ns(self) -> u64 {
        self.interval_ns() * u64::from(self.burst.max(1) - 1)
    }

    /// The most tokens a bucket of this rate can give over `elapsed`: the burst and the
    /// refill. Tests bound what they see on the bus with it.
    pub fn max_over(self, elapsed: Duration) -> u64 {
        let elapsed_ns = u64::try_from(elapsed.as_nanos()).unwrap_or(u64::MAX);
        u64::from(self.burst.max(1)) + elapsed_ns / self.interval_ns()
    }
}

/// The limiter's rates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReportLimits {
    /// Each (subscription, kind, cause).
    pub per_key: Rate,
    /// All of the agent's reports about rejected input together.
    pub global: Rate,
    /// Most keys tracked at once; past it, idle keys are forgotten and, if none is idle, a
    /// new key's reports are suppressed. Keys come from the agent's own subscriptions, so the
    /// bound is reached only by an agent with very many subscriptions.
    pub max_keys: usize,
}

impl Default for ReportLimits {
    /// 10 reports at once and 1 a second per key; 50 at once and 10 a second per agent.
    fn default() -> Self {
        Self {
            per_key: Rate {
                burst: 10,
                per_second: 1,
            },
            global: Rate {
                burst: 50,
                per_second: 10,
            },
            max_keys: 1024,
        }
    }
}

/// Whether to publish a report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Publish it, carrying the count of reports suppressed since the previous one.
    Publish { suppressed: u64 },
    /// Do not publish it; it was counted.
    Suppress,
}

/// A GCRA bucket: its theoretical arrival time, ns on the limiter's clock. 0 is a full bucket.
#[derive(Debug, Clone, Copy, Default)]
struct Bucket {
    tat_ns: u64,
}

impl Bucket {
    fn has_token(self, rate: Rate, now_ns: u64) -> bool {
        self.tat_ns <= now_ns.saturating_add(rate.tolerance_ns())
    }

    fn take(&mut self, rate: Rate, now_ns: u64) {
        self.tat_ns = self.tat_ns.max(now_ns).saturating_add(rate.interval_ns());
    }

    /// Whether the bucket is full again at `now_ns`, so forgetting it changes nothing.
    fn is_full(self, now_ns: u64) -> bool {
        self.tat_ns <= now_ns
    }
}

/// The limiter of one agent (shared by all its subscribers).
#[derive(Debug)]
pub struct ReportLimiter {
    limits: ReportLimits,
    global: Bucket,
    keys: HashMap<ReportKey, Bucket>,
    /// Suppressed since the last published report.
    pending: u64,
    /// Suppressed since the limiter was made.
    suppressed_total: u64,
}

impl ReportLimiter {
    pub fn new(limits: ReportLimits) -> Self {
        Self {
            limits,
            global: Bucket::default(),
            keys: HashMap::new(),
            pending: 0,
            suppressed_total: 0,
        }
    }

    /// The limiter's rates.
    pub fn limits(&self) -> ReportLimits {
        self.limits
    }

    /// Decides on a report about `key` at `now` (a monotonic time since any fixed origin,
    /// never decreasing between calls).
    pub fn admit(&mut self, key: &ReportKey, now: Duration) -> Verdict {
        let now_ns = u64::try_from(now.as_nanos()).unwrap_or(u64::MAX);
        if !self.keys.contains_key(key) && self.keys.len() >= self.limits.max_keys {
            self.keys.retain(|_, b| !b.is_full(now_ns));
        }
        let room = self.keys.len() < self.limits.max_keys;
        let bucket = match self.keys.get(key) {
            Some(b) => Some(*b),
            None if room => Some(Bucket::default()),
            None => None,
        };
        let allowed = bucket.is_some_and(|b| b.has_token(self.limits.per_key, now_ns))
            && self.global.has_token(self.limits.global, now_ns);
        if !allowed {
            self.pending += 1;
            self.suppressed_total += 1;
            return Verdict::Suppress;
        }
        let mut bucket = bucket.unwrap_or_default();
        bucket.take(self.limits.per_key, now_ns);
        self.keys.insert(key.clone(), bucket);
        self.global.take(self.limits.global, now_ns);
        Verdict::Publish {
            suppressed: std::mem::take(&mut self.pending),
        }
    }

    /// Reports suppressed since the limiter was made.
    pub fn suppressed_total(&self) -> u64 {
        self.suppressed_total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(subscription: &str, cause: ErrorCause) -> ReportKey {
        ReportKey {
            subscription: subscription.into(),
            kind: Some(MessageKind::Complaint),
            cause,
        }
    }

    fn limits(key_burst: u32, key_rate: u32, global_burst: u32, global_rate: u32) -> ReportLimits {
        ReportLimits {
            per_key: Rate {
                burst: key_burst,
                per_second: key_rate,
            },
            global: Rate {
                burst: global_burst,
                per_second: global_rate,
            },
            max_keys: 8,
        }
    }

    fn published(v: Verdict) -> Option<u64> {
        match v {
            Verdict::Publish { suppressed } => Some(suppressed),
            Verdict::Suppress => None,
        }
    }

    #[test]
    fn a_key_gets_its_burst_then_one_per_interval_and_the_next_report_counts_the_rest() {
        let mut l = ReportLimiter::new(limits(3, 2, 100, 100));
        let k = key("same/v1/*/*/*/complaint", ErrorCause::Malformed);
        let t0 = Duration::ZERO;
        let verdicts: Vec<_> = (0..10).map(|_| published(l.admit(&k, t0))).collect();
        assert_eq!(
            verdicts,
            [
                Some(0),
                Some(0),
                Some(0),
                None,
                None,
                None,
                None,
                None,
                None,
                None
            ]
        );
        // Half a second later (2 a second) one token is back; that report carries the 7.
        assert_eq!(published(l.admit(&k, Duration::from_millis(499))), None);
        assert_eq!(
            published(l.admit(&k, Duration::from_millis(500))),
            Some(8),
            "7 at t0 and 1 at 499 ms"
        );
        assert_eq!(published(l.admit(&k, Duration::from_millis(500))), None);
        assert_eq!(l.suppressed_total(), 9);
    }

    #[test]
    fn keys_are_independent_but_share_the_global_cap() {
        let mut l = ReportLimiter::new(limits(2, 1, 3, 1));
        let a = key("a", ErrorCause::Malformed);
        let b = key("a", ErrorCause::Invalid);
        let c = key("c", ErrorCause::Malformed);
        let t = Duration::from_secs(5);
        assert_eq!(published(l.admit(&a, t)), Some(0));
        assert_eq!(published(l.admit(&a, t)), Some(0));
        assert_eq!(published(l.admit(&a, t)), None, "a's bucket is empty");
        assert_eq!(
            published(l.admit(&b, t)),
            Some(1),
            "b has its own bucket; the global cap has a third token"
        );
        assert_eq!(published(l.admit(&c, t)), None, "the global cap is spent");
        assert_eq!(published(l.admit(&b, t)), None);
        // A suppressed key does not spend a global token: one second refills one global
        // token, and c (whose bucket is full) gets it.
        let t1 = t + Duration::from_secs(1);
        assert_eq!(published(l.admit(&c, t1)), Some(2));
        assert_eq!(l.suppressed_total(), 3);
    }

    #[test]
    fn a_flood_over_many_sessions_shares_one_bucket() {
        // The key holds no session: 10 000 rejections on 10 000 session keys of one
        // subscription are one key, and publish only its burst.
        let mut l = ReportLimiter::new(ReportLimits::default());
        let k = key("same/v1/*/*/*/complaint", ErrorCause::Malformed);
        let t = Duration::from_secs(1);
        let mut reports = 0;
        let mut carried = 0;
        for _ in 0..10_000 {
            if let Some(s) = published(l.admit(&k, t)) {
                reports += 1;
                carried += s;
            }
        }
        let burst = u64::from(ReportLimits::default().per_key.burst);
        assert_eq!(reports, burst);
        assert_eq!(
            carried, 0,
            "the burst came first, nothing was suppressed before it"
        );
        assert_eq!(l.suppressed_total(), 10_000 - burst);
        // The next report, a second later, carries all of them.
        assert_eq!(
            published(l.admit(&k, t + Duration::from_secs(1))),
            Some(10_000 - burst)
        );
    }

    #[test]
    fn the_same_sequence_gives_the_same_verdicts() {
        let run = || {
            let mut l = ReportLimiter::new(limits(3, 5, 7, 11));
            (0..500_u64)
                .map(|i| {
                    let cause = if i % 3 == 0 {
                        ErrorCause::Invalid
                    } else {
                        ErrorCause::Malformed
                    };
                    let k = key(if i % 5 == 0 { "x" } else { "y" }, cause);
                    l.admit(&k, Duration::from_millis(i * 7))
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(run(), run());
    }

    #[test]
    fn the_key_table_is_bounded_and_forgets_idle_keys() {
        let mut l = ReportLimiter::new(limits(1, 1, 1000, 1000));
        let t = Duration::from_secs(1);
        for i in 0..8 {
            assert!(published(l.admit(&key(&format!("s{i}"), ErrorCause::Malformed), t)).is_some());
        }
        // The table is full and no key is idle yet: a ninth key is suppressed.
        let ninth = key("s8", ErrorCause::Malformed);
        assert_eq!(published(l.admit(&ninth, t)), None);
        assert_eq!(l.keys.len(), 8);
        // A second later every bucket is full again: they are forgotten and the ninth fits.
        assert_eq!(
            published(l.admit(&ninth, t + Duration::from_secs(1))),
            Some(1)
        );
        assert_eq!(l.keys.len(), 1);
    }

    #[test]
    fn max_over_bounds_what_a_bucket_gives() {
        let rate = Rate {
            burst: 10,
            per_second: 1,
        };
        assert_eq!(rate.max_over(Duration::ZERO), 10);
        assert_eq!(rate.max_over(Duration::from_millis(2500)), 12);
        let mut l = ReportLimiter::new(ReportLimits {
            per_key: rate,
            global: Rate {
                burst: 1000,
                per_second: 1000,
            },
            max_keys: 4,
        });
        let k = key("k", ErrorCause::Malformed);
        let given = (0..2500_u64)
            .filter(|ms| published(l.admit(&k, Duration::from_millis(*ms))).is_some())
            .count();
        assert!(given as u64 <= rate.max_over(Duration::from_millis(2499)));
        assert_eq!(given, 12);
    }
}
