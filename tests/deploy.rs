//! Everything in `deploy/` is checked by the real binary: the generated secure router config
//! is current, every config loads, and every command line of the systemd units, the compose
//! file and the Kubernetes manifests names real verbs and flags of `same`.

mod support;

use std::path::{Path, PathBuf};

use serde::Deserialize as _;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn files(dir: &Path, ext: &str, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("read dir") {
        let path = entry.expect("entry").path();
        if path.is_dir() {
            files(&path, ext, out);
        } else if path.to_string_lossy().ends_with(ext) {
            out.push(path);
        }
    }
}

fn deploy_files(ext: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    files(&repo().join("deploy"), ext, &mut out);
    out.sort();
    out
}

/// Checks that `same ARGS --help` parses: the verb and every flag before `--help` exist.
/// Paths under `/etc/same/` are mapped to the repository (the image's working directory).
fn check_command_line(origin: &Path, args: &[String]) {
    let mapped: Vec<String> = args
        .iter()
        .map(|a| {
            let a = a
                .replace(
                    "/etc/same/deploy/",
                    &format!("{}/deploy/", repo().display()),
                )
                .replace("%i", "bed-1")
                .replace("${SAME_SITE}", "site-a")
                .replace("\"$SAME_SITE\"", "site-a")
                .replace("\"$SAME_BED\"", "bed-1");
            if a.starts_with("deploy/") {
                format!("{}/{a}", repo().display())
            } else {
                a
            }
        })
        .collect();
    for a in &mapped {
        if a.ends_with(".json5") {
            assert!(
                Path::new(a).exists(),
                "{}: {a} does not exist",
                origin.display()
            );
        }
    }
    let mut with_help: Vec<&str> = mapped.iter().map(String::as_str).collect();
    with_help.push("--help");
    let out = support::run(&with_help);
    assert!(
        out.status.success(),
        "{}: `same {}` does not parse: {}",
        origin.display(),
        mapped.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn the_secure_router_config_is_the_generated_one() {
    let out = support::run(&["deploy", "router-config"]);
    assert!(out.status.success());
    let path = repo().join("deploy/zenoh/router-secure.json5");
    if std::env::var_os("SAME_BLESS").is_some() {
        std::fs::write(&path, &out.stdout).expect("bless");
    }
    let committed = std::fs::read(&path).expect("read router-secure.json5");
    assert!(
        committed == out.stdout,
        "deploy/zenoh/router-secure.json5 is out of date: \
         run `same deploy router-config > deploy/zenoh/router-secure.json5`"
    );
}

#[test]
fn every_config_in_deploy_loads_in_the_real_binary() {
    let configs = deploy_files(".json5");
    assert!(
        configs.len() >= 10,
        "router, client and role configs, and the bed config"
    );
    let mut args = vec!["deploy".to_owned(), "check".to_owned()];
    args.extend(configs.iter().map(|p| p.display().to_string()));
    let out = support::run(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert_eq!(
        text.lines().filter(|l| l.starts_with("ok")).count(),
        configs.len()
    );
}

#[test]
fn systemd_units_are_well_formed_and_run_real_verbs() {
    let units = deploy_files(".service");
    assert!(units.len() >= 4);
    for unit in units {
        let text = std::fs::read_to_string(&unit).expect("read unit");
        let mut section = String::new();
        let mut seen = std::collections::BTreeMap::<String, Vec<String>>::new();
        for line in text.lines().map(str::trim) {
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
                section = name.to_owned();
                continue;
            }
            let (key, value) = line
                .split_once('=')
                .unwrap_or_else(|| panic!("{}: `{line}` is not key=value", unit.display()));
            assert!(
                !section.is_empty(),
                "{}: key outside a section",
                unit.display()
            );
            seen.entry(format!("{section}.{key}"))
                .or_default()
                .push(value.to_owned());
        }
        for required in ["Unit.Description", "Service.ExecStart", "Install.WantedBy"] {
            assert!(
                seen.contains_key(required),
                "{}: no {required}",
                unit.display()
            );
        }
        let exec = &seen["Service.ExecStart"][0];
        let mut words = exec.split_whitespace();
        assert_eq!(
            words.next(),
            Some("/usr/local/bin/same"),
            "{}",
            unit.display()
        );
        check_command_line(&unit, &words.map(str::to_owned).collect::<Vec<_>>());
    }
}

fn yaml_command_lines(value: &serde_yaml::Value, out: &mut Vec<Vec<String>>) {
    match value {
        serde_yaml::Value::Mapping(m) => {
            for (k, v) in m {
                let key = k.as_str().unwrap_or_default();
                if (key == "command" || key == "args") && v.is_sequence() {
                    let words: Vec<String> = v
                        .as_sequence()
                        .into_iter()
                        .flatten()
                        .filter_map(|w| w.as_str().map(str::to_owned))
                        .collect();
                    if words.first().is_some_and(|w| w.starts_with("exec same ")) {
                        out.push(
                            words[0]["exec same ".len()..]
                                .split_whitespace()
                                .map(str::to_owned)
                                .collect(),
                        );
                    } else if words
                        .first()
                        .is_some_and(|w| w.starts_with("--") || w == "same")
                    {
                        out.push(words);
                    }
                }
                yaml_command_lines(v, out);
            }
        }
        serde_yaml::Value::Sequence(s) => s.iter().for_each(|v| yaml_command_lines(v, out)),
        _ => {}
    }
}

#[test]
fn compose_and_kubernetes_files_parse_and_run_real_verbs() {
    let mut yamls = deploy_files(".yaml");
    yamls.extend(deploy_files(".yml"));
    assert!(
        yamls.len() >= 2,
        "the compose file and the Kubernetes manifests"
    );
    let mut kinds = Vec::new();
    for path in yamls {
        let text = std::fs::read_to_string(&path).expect("read yaml");
        let mut lines = Vec::new();
        for doc in serde_yaml::Deserializer::from_str(&text) {
            let value = serde_yaml::Value::deserialize(doc)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            if let Some(kind) = value.get("kind").and_then(|k| k.as_str()) {
                kinds.push(kind.to_owned());
            }
            yaml_command_lines(&value, &mut lines);
        }
        assert!(
            !lines.is_empty(),
            "{}: no `same` command line",
            path.display()
        );
        for line in lines {
            check_command_line(&path, &line);
        }
    }
    for kind in ["StatefulSet", "Deployment", "DaemonSet", "Service"] {
        assert!(
            kinds.iter().any(|k| k == kind),
            "the manifests have a {kind}"
        );
    }
}

/// Every Zenoh config in `deploy/` (router, client, loopback, the secure role configs and the
/// generated secure router) sets `transport.link.rx.max_message_size` to at least the largest
/// valid message (`same_schemas::limits::MAX_MESSAGE_BYTES`: a camera frame with two 64 MiB
/// images as base64), and `same deploy check` refuses a config that sets less or none.
#[test]
fn every_zenoh_config_bounds_the_message_size_above_the_largest_valid_message() {
    use same_agents::runtime::config::MAX_MESSAGE_SIZE;
    use same_schemas::limits::MAX_MESSAGE_BYTES;
    let mut zenoh = 0;
    for path in deploy_files(".json5") {
        let text = std::fs::read_to_string(&path).expect("read");
        let value: serde_json::Value = json5::from_str(&text).expect("json5");
        if value.get("mode").is_none() {
            continue;
        }
        zenoh += 1;
        let size = value
            .pointer("/transport/link/rx/max_message_size")
            .and_then(serde_json::Value::as_u64)
            .unwrap_or_else(|| panic!("{} sets no max_message_size", path.display()));
        assert!(
            size >= MAX_MESSAGE_BYTES as u64,
            "{}: {size} < {MAX_MESSAGE_BYTES}",
            path.display()
        );
        assert_eq!(size, MAX_MESSAGE_SIZE as u64, "{}", path.display());
    }
    assert!(
        zenoh >= 10,
        "router, client, loopback, secure router and 6 role configs"
    );

    let dir = tempfile::tempdir().expect("tempdir");
    let unbounded = dir.path().join("unbounded.json5");
    std::fs::write(&unbounded, "{ mode: \"client\" }").expect("write");
    let small = dir.path().join("small.json5");
    std::fs::write(
        &small,
        "{ mode: \"client\", transport: { link: { rx: { max_message_size: 67108864 } } } }",
    )
    .expect("write");
    for (path, why) in [
        (&unbounded, "sets no Zenoh"),
        (&small, "less than the largest valid message"),
    ] {
        let out = support::run(&["deploy", "check", &path.display().to_string()]);
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(!out.status.success(), "{text}");
        assert!(text.contains("FAIL") && text.contains(why), "{text}");
    }
}
