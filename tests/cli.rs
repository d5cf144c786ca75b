//! The `same` binary: schema, publish and watch.

mod support;

use std::process::{Command, Stdio};
use std::time::Duration;

use same_schemas::{MessageKind, schema};

fn same() -> Command {
    Command::new(env!("CARGO_BIN_EXE_same"))
}

#[test]
fn schema_prints_the_checked_in_schema() {
    let out = same()
        .args(["schema", "--kind", "probe_init"])
        .output()
        .expect("run same");
    assert!(out.status.success());
    assert_eq!(
        String::from_utf8(out.stdout).expect("utf8"),
        schema::json_schema_text(MessageKind::ProbeInit)
    );
}

#[test]
fn publish_of_an_invalid_file_names_the_field() {
    let dir = tempfile::tempdir().expect("tempdir");
    let example = same()
        .args(["schema", "--kind", "target", "--example"])
        .output()
        .expect("run same");
    assert!(example.status.success());
    let mut value: serde_json::Value =
        serde_json::from_slice(&example.stdout).expect("json example");
    value["primary"]["locations"][0]["location"] = "renal_hilum".into();
    let path = dir.path().join("bad-target.json");
    std::fs::write(&path, serde_json::to_vec(&value).expect("json")).expect("write");

    let out = same()
        .args(["--loopback", "publish", "target"])
        .arg(&path)
        .output()
        .expect("run same");
    assert!(!out.status.success(), "an invalid file must not publish");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("primary.locations[0].location"), "{stderr}");
    assert!(stderr.contains("renal_hilum"), "{stderr}");
}

#[test]
fn publish_reaches_watch() {
    let port = support::free_port();
    let ep = support::endpoint(port);
    let dir = tempfile::tempdir().expect("tempdir");
    let example = same()
        .args(["schema", "--kind", "complaint", "--example"])
        .output()
        .expect("run same");
    let path = dir.path().join("complaint.json");
    std::fs::write(&path, &example.stdout).expect("write");

    let watch = same()
        .args([
            "--loopback",
            "--listen",
            &ep,
            "watch",
            "--json",
            "--count",
            "1",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn watch");
    std::thread::sleep(Duration::from_millis(500));
    let publish = same()
        .args([
            "--loopback",
            "--connect",
            &ep,
            "publish",
            "complaint",
            "--wait",
            "5s",
        ])
        .arg(&path)
        .output()
        .expect("run publish");
    assert!(
        publish.status.success(),
        "{}",
        String::from_utf8_lossy(&publish.stderr)
    );
    let out = watch
        .wait_with_output()
        .expect("watch exits after one message");
    let line: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON line");
    assert_eq!(line["key"], "same/v1/site-a/bed-1/sess-0001/complaint");
    assert_eq!(
        line["message"]["text"],
        "Pain in the right upper abdomen after fatty meals"
    );
}

#[test]
fn every_zenoh_config_in_deploy_loads() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/zenoh");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).expect("deploy/zenoh") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "json5") {
            let args = same_agents::runtime::ZenohArgs {
                zenoh_config: Some(path.clone()),
                ..Default::default()
            };
            args.to_config()
                .unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
            n += 1;
        }
    }
    assert!(n >= 3, "expected the router, client and loopback configs");
}

#[test]
fn models_status_reports_missing_models() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = same()
        .args(["models", "status", "--models-dir"])
        .arg(dir.path())
        .output()
        .expect("run same");
    assert_eq!(out.status.code(), Some(1));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("minilm") && text.contains("missing"),
        "{text}"
    );
}

/// The session options are listed by the verbs that open a Zenoh session, not by the others;
/// both placements (before the verb, as the README, the systemd units and the manifests
/// write it, and after it) parse.
#[test]
fn session_options_only_on_zenoh_verbs() {
    let help = |verb: &str| {
        let out = same().args([verb, "--help"]).output().expect("run same");
        assert!(out.status.success(), "same {verb} --help");
        String::from_utf8(out.stdout).expect("utf8")
    };
    // Whether the help lists `option` (as the first word of a line: `--mode` is not
    // `--models-dir`).
    let lists = |text: &str, option: &str| {
        text.lines()
            .any(|l| l.trim_start().split([' ', ',', '=']).next() == Some(option))
    };
    for verb in [
        "ground", "anatomy", "probe", "fit", "synth", "observe", "eval", "train", "build",
        "inspect", "audit", "recover", "export", "schema", "models", "deploy",
    ] {
        let text = help(verb);
        for option in [
            "--zenoh-config",
            "--mode",
            "--connect",
            "--listen",
            "--loopback",
        ] {
            assert!(
                !lists(&text, option),
                "same {verb} --help lists {option}:\n{text}"
            );
        }
    }
    for verb in [
        "cloud", "edge", "triage", "robot", "router", "watch", "publish", "record", "replay",
    ] {
        let text = help(verb);
        assert!(
            lists(&text, "--zenoh-config") && lists(&text, "--connect"),
            "same {verb} --help lists the session options:\n{text}"
        );
    }
    // Before and after the verb, a bad config file is read (and refused) either way.
    for args in [
        ["--zenoh-config", "/nonexistent.json5", "router"],
        ["router", "--zenoh-config", "/nonexistent.json5"],
    ] {
        let out = same().args(args).output().expect("run same");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?}");
        assert!(
            stderr.contains("reading Zenoh config /nonexistent.json5"),
            "{args:?}: {stderr}"
        );
    }
}

/// Logs written to a file or a pipe carry no ANSI colour codes.
#[test]
fn logs_to_a_pipe_are_plain_text() {
    let mut router = same()
        .args(["--loopback", "router"])
        .env("SAME_LOG", "debug")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn same router");
    std::thread::sleep(Duration::from_millis(1500));
    router.kill().expect("kill");
    let out = router.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("DEBUG") || stderr.contains("INFO"),
        "{stderr}"
    );
    assert!(!stderr.contains('\u{1b}'), "escape codes in {stderr:?}");
}
