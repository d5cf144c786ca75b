//! Shared helpers of the end-to-end tests: free loopback ports and sessions.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, ExitStatus, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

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

    /// Asks it to stop as systemd does (SIGTERM) and waits up to `timeout` for it to exit.
    pub fn terminate(&mut self, timeout: Duration) -> ExitStatus {
        let sent = Command::new("kill")
            .arg("-TERM")
            .arg(self.0.id().to_string())
            .status()
            .expect("run kill");
        assert!(sent.success(), "SIGTERM sent");
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = self.0.try_wait().expect("wait") {
                return status;
            }
            assert!(
                Instant::now() < deadline,
                "no exit {timeout:?} after SIGTERM"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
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

/// Whether the default (dense, MiniLM) grounding can run: the MiniLM model is fetched, and the
/// committed semantic database is embedded into the default index cache
/// (`~/.cache/same/index`). The embedding is done once per test binary, by one `same ground`,
/// before any cloud agent starts, so that parallel tests do not each embed it (minutes on 2
/// cores, cold; `.ci/run` does it in its own step first). Without the model this returns
/// `false` (the caller skips), and fails under CI.
pub fn dense_ready() -> bool {
    static READY: OnceLock<bool> = OnceLock::new();
    *READY.get_or_init(|| {
        use same_schemas::local::{FETCH_MODELS, models_dir, require};
        if require(models_dir().join("minilm/model.safetensors"), FETCH_MODELS).is_none() {
            return false;
        }
        let out = run(&["ground", "pain in the right upper quadrant"]);
        assert!(
            out.status.success(),
            "same ground (dense): {}",
            String::from_utf8_lossy(&out.stderr)
        );
        true
    })
}

/// Whether the local LLM (SmolLM2) is fetched; as [`dense_ready`] otherwise.
pub fn llm_ready() -> bool {
    use same_schemas::local::{FETCH_MODELS, models_dir, require};
    dense_ready()
        && require(
            models_dir().join("smollm2/SmolLM2-135M-Instruct.Q4_1.gguf"),
            FETCH_MODELS,
        )
        .is_some()
}

/// The independent decoders' python (`SAME_PYTHON`, the venv `.ci/run` makes): required
/// under CI; elsewhere `None`, and the caller's test says it is skipped.
pub fn python() -> Option<PathBuf> {
    match std::env::var_os("SAME_PYTHON") {
        Some(p) => Some(PathBuf::from(p)),
        None if std::env::var_os("CI").is_some() => {
            panic!(
                "SAME_PYTHON must point at the CI venv's python: the `python venv` step of .ci/run makes it"
            )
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

/// An agent running in this process: `stop` ends it, `task` yields what it returned.
pub struct InProcess<T> {
    pub stop: tokio::sync::oneshot::Sender<()>,
    pub task: tokio::task::JoinHandle<anyhow::Result<T>>,
}

/// Runs an edge agent in this process; returns once it is subscribed.
pub async fn run_edge(agent: same_agents::edge_agent::EdgeAgent) -> InProcess<()> {
    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
    let (stop, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let task = tokio::spawn(same_agents::edge_agent::run(
        agent,
        move || {
            let _ = ready_tx.send(());
        },
        async move {
            let _ = stop_rx.await;
        },
    ));
    ready_rx.await.expect("edge ready");
    InProcess { stop, task }
}

/// Runs the recorder in this process, on `bus`, with `config`.
pub fn run_recorder(
    bus: Bus,
    config: same_agents::recorder::RecorderConfig,
) -> InProcess<same_agents::recorder::RecorderReport> {
    let (stop, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let task = tokio::spawn(async move {
        same_agents::recorder::run(&bus, &config, async {
            let _ = stop_rx.await;
        })
        .await
    });
    InProcess { stop, task }
}

/// A complaint from the test triage on `route`.
pub fn complaint(bus: &Bus, route: &same_schemas::Route, text: &str) -> same_schemas::Complaint {
    same_schemas::Complaint {
        schema_version: same_schemas::SCHEMA_VERSION,
        envelope: bus.envelope(route.clone(), []),
        complaint_id: same_schemas::ComplaintId::random(),
        text: text.to_owned(),
        language: "en".into(),
        sender: same_schemas::Sender {
            role: same_schemas::SenderRole::Triage,
            id: same_schemas::AgentId::new("triage-test").expect("id"),
        },
    }
}
