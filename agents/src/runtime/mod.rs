//! The Zenoh runtime every SAMe agent and tool uses: opening a session, typed publish and
//! subscribe, history publishers, queryables, status, liveliness, shutdown and logging.

pub mod bus;
pub mod config;
pub mod history;
pub mod intake;
pub mod liveliness;
pub mod logging;
pub mod qos;
pub mod queryable;
pub mod report_limit;
pub mod shutdown;
pub mod status;

pub use bus::{Bus, BusError, RawSubscriber, Received, TypedSubscriber};
pub use config::{Mode, ZenohArgs, close};
pub use history::HistoryPublishers;
pub use queryable::{LatestStore, Served};
pub use report_limit::{Rate, ReportLimiter, ReportLimits};
pub use status::StatusBoard;
