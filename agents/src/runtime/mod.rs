//! The Zenoh runtime every SAMe agent and tool uses: opening a session, typed publish and
//! subscribe, liveliness, shutdown and logging.

pub mod bus;
pub mod config;
pub mod liveliness;
pub mod logging;
pub mod shutdown;

pub use bus::{Bus, BusError, Received, TypedSubscriber};
pub use config::{Mode, ZenohArgs, close};
