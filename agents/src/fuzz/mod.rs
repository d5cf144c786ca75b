//! The fuzz harness behind `same bench fuzz`, on stable Rust: valid seeds from the
//! project's own writers ([`targets::seeds`]), mutated ([`mutate`]) and decoded in child
//! processes under an address-space limit and a watchdog ([`harness`]). A panic, an abort
//! (allocation failure included) or a hang is counted and its input saved.

pub mod harness;
pub mod mutate;
pub mod targets;

pub use harness::{FuzzOptions, FuzzReport};
pub use targets::{Target, UnknownTarget, Verdict};
