//! Shared helpers of the end-to-end tests: free loopback ports and sessions.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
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

/// A child process of the real `same` binary, killed when dropped.
pub struct Running(pub Child);

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

impl Running {
    /// Its resident memory now, in bytes, if it can be read.
    pub fn rss_bytes(&self) -> Option<u64> {
        same_agents::memory::resident_bytes(self.0.id())
    }

    /// Its standard output, line by line (only for [`spawn_piped`]).
    pub fn lines(&mut self) -> std::io::Lines<BufReader<ChildStdout>> {
        BufReader::new(self.0.stdout.take().expect("spawned with a piped stdout")).lines()
    }
}

fn same(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_same"));
    c.args(args).stdin(Stdio::null());
    if std::env::var_os("SAME_LOG").is_none() {
        c.stderr(Stdio::null());
    }
    c
}

/// Spawns `same ARGS` with its output discarded.
pub fn spawn(args: &[&str]) -> Running {
    Running(
        same(args)
            .stdout(Stdio::null())
            .spawn()
            .expect("spawn same"),
    )
}

/// Spawns `same ARGS` with its standard output piped to the test.
pub fn spawn_piped(args: &[&str]) -> Running {
    Running(
        same(args)
            .stdout(Stdio::piped())
            .spawn()
            .expect("spawn same"),
    )
}

/// Runs `same ARGS` to completion.
pub fn run(args: &[&str]) -> std::process::Output {
    same(args).output().expect("run same")
}

/// The independent decoders' python (`SAME_PYTHON`, the venv `.ci/run` makes): required
/// under CI; elsewhere `None`, and the caller's test says it is skipped.
pub fn python() -> Option<PathBuf> {
    match std::env::var_os("SAME_PYTHON") {
        Some(p) => Some(PathBuf::from(p)),
        None if std::env::var_os("CI").is_some() => {
            panic!("SAME_PYTHON must point at the CI venv's python")
        }
        None => {
            eprintln!(
                "skipped: set SAME_PYTHON to a python with rosbags and mcap (see tools/requirements-ci.txt)"
            );
            None
        }
    }
}

/// Runs a script of `tests/python` and parses its JSON output.
pub fn run_script(python: &Path, script: &str, args: &[&std::ffi::OsStr]) -> serde_json::Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/python")
        .join(script);
    let out = Command::new(python)
        .arg(path)
        .args(args)
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "{script}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON from the script")
}
