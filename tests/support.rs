//! Shared helpers of the end-to-end tests: free loopback ports and sessions.

#![allow(dead_code)]

use std::net::TcpListener;
use std::time::Duration;

use same_agents::runtime::{Bus, Mode, ZenohArgs};

/// A TCP port that was free a moment ago on 127.0.0.1.
pub fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .expect("bind an ephemeral port")
        .local_addr()
        .expect("addr")
        .port()
}

/// The loopback endpoint of a port.
pub fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// Opens a session on loopback with multicast scouting off.
pub async fn open(mode: Mode, connect: &[String], listen: &[String]) -> Bus {
    if std::env::var_os("SAME_LOG").is_some() {
        same_agents::runtime::logging::init();
    }
    let session = ZenohArgs::loopback(mode, connect, listen)
        .open()
        .await
        .expect("open a Zenoh session");
    Bus::new(session, same_agents::producer("same-tests"))
}

/// Waits until `f` holds, up to `timeout`.
pub async fn eventually(timeout: Duration, mut f: impl FnMut() -> bool) -> bool {
    let deadline = tokio::time::Instant::now() + timeout;
    while tokio::time::Instant::now() < deadline {
        if f() {
            return true;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    f()
}
