//! A recorded demo session for the recording tests: the whole chain (scripted triage, the
//! cloud agent with the lexical grounder, the edge agent, the scripted robot, the recorder)
//! on one in-process loopback Zenoh peer. Synthetic body.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::time::Duration;

use same_agents::cli::ground::{Method, load_grounder};
use same_agents::demo::{self, DemoReport};
use same_agents::runtime::{Bus, Mode, ZenohArgs};
use same_recordings::RecorderKey;

/// Runs the demo with `complaints` into `dir` (its own runtime, so plain `#[test]`s can call
/// it), the recording signed with `key` when given.
pub fn run_signed(dir: &Path, complaints: &[&str], key: Option<RecorderKey>) -> DemoReport {
    let loaded = load_grounder(Method::Lexical, None, None).expect("lexical grounder");
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    runtime.block_on(async {
        let session = ZenohArgs::loopback(Mode::Peer, &[], &[])
            .open()
            .await
            .expect("session");
        let bus = Bus::new(session, same_agents::producer("same-demo"));
        demo::run(
            &bus,
            loaded.grounder,
            loaded.assets,
            complaints,
            dir.to_path_buf(),
            Duration::from_secs(120),
            key,
        )
        .await
        .expect("demo runs")
    })
}

/// Runs the demo with `complaints` into `dir`, unsigned.
pub fn run(dir: &Path, complaints: &[&str]) -> DemoReport {
    run_signed(dir, complaints, None)
}

/// The file of the demo's session (not the `_` file of sessionless messages).
pub fn session_file(report: &DemoReport) -> PathBuf {
    let files: Vec<&PathBuf> = report
        .recording
        .files
        .iter()
        .filter(|f| !f.to_string_lossy().contains("-_-"))
        .collect();
    assert_eq!(files.len(), 1, "one session, one file: {files:?}");
    files[0].clone()
}

/// Records one demo session (the liver and the right-kidney complaints) and returns its
/// file.
pub fn recording(dir: &Path) -> PathBuf {
    session_file(&run(dir, &[demo::COMPLAINTS[0], demo::COMPLAINTS[1]]))
}
