//! `tracing` logs to stderr, filtered by `SAME_LOG` (or `RUST_LOG`), default `info`; coloured
//! only when stderr is a terminal (`same demo > log 2>&1` writes plain text).

use std::io::IsTerminal as _;

use tracing_subscriber::EnvFilter;

/// Installs the log subscriber once; later calls are no-ops.
pub fn init() {
    let filter = std::env::var("SAME_LOG")
        .or_else(|_| std::env::var("RUST_LOG"))
        .unwrap_or_else(|_| "info,zenoh=warn,zenoh_transport=warn,zenoh_link_tcp=warn".into());
    let _ = tracing_subscriber::fmt()
        .with_env_filter(EnvFilter::new(filter))
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .try_init();
}
