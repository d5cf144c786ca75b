//! `same probe` and `same anatomy` on the real binary, the committed body model and prior, with
//! a **synthetic** observation (the body model at its default shape, skin included).

use std::path::Path;
use std::process::Command;

use same_agents::demo::synthetic_observation;
use same_edge::body::BodyModel;
use same_schemas::{BedId, Envelope, Route, SessionId, SiteId};
use serde_json::Value;

fn same() -> Command {
    Command::new(env!("CARGO_BIN_EXE_same"))
}

/// Writes the synthetic observation (and its skin as an OBJ in millimetres) into `dir`.
fn write_inputs(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let model = BodyModel::committed().expect("body model");
    let route = Route {
        site: SiteId::na(),
        bed: BedId::na(),
        session: SessionId::na(),
    };
    let obs = synthetic_observation(&model, Envelope::new(route, same_agents::producer("test")))
        .expect("observation");
    let obs_path = dir.join("obs.json");
    std::fs::write(&obs_path, serde_json::to_vec(&obs).expect("json")).expect("write");
    // The skin mesh: the committed body model at its default shape, in its rest pose.
    let shaped = model
        .shape(&same_edge::body::fit::default_macros())
        .expect("shape");
    let posed = shaped
        .pose(&same_edge::body::Pose::rest(
            model.joint_count(),
            same_edge::body::JointTransform::identity(),
        ))
        .expect("pose");
    let mut obj = String::new();
    for v in posed.skin() {
        obj.push_str(&format!("v {} {} {}\n", v.x * 1e3, v.y * 1e3, v.z * 1e3));
    }
    for t in model.skin_triangles() {
        obj.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
    }
    let obj_path = dir.join("skin_mm.obj");
    std::fs::write(&obj_path, obj).expect("write");
    (obs_path, obj_path)
}

fn run_json(args: &[&str]) -> Value {
    let out = same().args(args).output().expect("run same");
    assert!(
        out.status.success(),
        "same {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON output")
}

fn v3(v: &Value) -> [f64; 3] {
    let a = v.as_array().expect("3-vector");
    [0, 1, 2].map(|i| a[i].as_f64().expect("number"))
}

fn norm(v: [f64; 3]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Every candidate: unit n and r, r into the body (against n), a unit quaternion,
/// `score = s_align · s_skel`, best first.
fn check_candidates(target: &Value) -> usize {
    let cands = target["candidates"].as_array().expect("candidates");
    let mut last = f64::INFINITY;
    for c in cands {
        let (n, r) = (v3(&c["n"]), v3(&c["r"]));
        assert!(
            (norm(n) - 1.0).abs() < 1e-6 && (norm(r) - 1.0).abs() < 1e-6,
            "{c}"
        );
        assert!(
            n.iter().zip(&r).map(|(a, b)| a * b).sum::<f64>() < 0.0,
            "r points inward"
        );
        let q = &c["pose"]["orientation"];
        let qn = ["x", "y", "z", "w"]
            .iter()
            .map(|k| q[k].as_f64().expect("quaternion").powi(2))
            .sum::<f64>()
            .sqrt();
        assert!((qn - 1.0).abs() < 1e-3, "{c}");
        let (a, s, score) = (
            c["s_align"].as_f64().expect("s_align"),
            c["s_skel"].as_f64().expect("s_skel"),
            c["score"].as_f64().expect("score"),
        );
        assert!((0.0..=1.0).contains(&s), "{c}");
        assert!((a * s - score).abs() < 1e-9, "{c}");
        assert!(score <= last + 1e-12, "best first");
        last = score;
    }
    cands.len()
}

#[test]
fn probe_and_anatomy_on_a_synthetic_observation() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (obs, obj) = write_inputs(dir.path());
    let obs = obs.to_str().expect("utf8 path");

    // SAMe, default targets: the centroid and the three liver landmarks, skeleton on.
    let p = run_json(&["probe", "--observation", obs, "--organ", "liver", "--json"]);
    assert_eq!(p["frame"], "world");
    assert_eq!(p["units"], "m");
    assert_eq!(p["synthetic"], true);
    assert_eq!(
        p["bones"].as_u64(),
        Some(5),
        "the skeleton prior is instantiated"
    );
    let targets = p["targets"].as_array().expect("targets");
    let names: Vec<&str> = targets
        .iter()
        .map(|t| t["location"].as_str().unwrap())
        .collect();
    assert_eq!(names[0], "whole");
    assert_eq!(names.len(), 4, "{names:?}");
    for t in targets {
        assert_eq!(t["flags"]["no_skeleton"], false);
        let n = check_candidates(t);
        assert!((1..=3).contains(&n), "{t}");
    }

    // --targets, --k and the keypoint baseline.
    let p = run_json(&[
        "probe",
        "--observation",
        obs,
        "--organ",
        "kidney_right",
        "--targets",
        "centroid,upper_pole",
        "--k",
        "2",
        "--json",
    ]);
    let targets = p["targets"].as_array().expect("targets");
    assert_eq!(targets.len(), 2);
    assert_eq!(targets[1]["location"], "upper_pole");
    assert!(targets.iter().all(|t| check_candidates(t) <= 2));
    let b = run_json(&[
        "probe",
        "--observation",
        obs,
        "--organ",
        "kidney_right",
        "--method",
        "keypoint-baseline",
        "--json",
    ]);
    assert_eq!(b["method"], "keypoint-baseline");
    let t = &b["targets"][0];
    assert_eq!(check_candidates(t), 1);
    assert_eq!(t["candidates"][0]["s_align"].as_f64(), Some(1.0));
    assert_eq!(t["candidates"][0]["access"], "lateral");

    // A skin mesh in millimetres: printed in metres, on the input skin.
    let p = run_json(&[
        "probe",
        "--skin",
        obj.to_str().unwrap(),
        "--units",
        "mm",
        "--organ",
        "liver",
        "--targets",
        "whole",
        "--json",
    ]);
    assert_eq!(p["skin"], "input");
    let q = v3(&p["targets"][0]["candidates"][0]["q"]);
    assert!(norm(q) < 3.0, "metres, not millimetres: {q:?}");

    // same anatomy: organs with landmarks and uncertainty, bones, meshes written.
    let out = dir.path().join("meshes");
    let a = run_json(&[
        "anatomy",
        "--observation",
        obs,
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let organs = a["organs"].as_array().expect("organs");
    assert!(organs.len() >= 10, "{}", organs.len());
    for o in organs {
        assert_eq!(o["landmarks"][0]["location"], "whole");
        assert!(
            v3(&o["bbox_extent_m"])
                .iter()
                .all(|e| *e > 0.005 && *e < 0.6),
            "{o}"
        );
        assert!(
            v3(&o["sigma_pos_m"]).iter().all(|s| *s >= 0.0 && *s < 0.1),
            "{o}"
        );
    }
    let bones = a["bones"].as_array().expect("bones");
    assert_eq!(bones.len(), 5);
    for b in bones {
        let name = b["bone"].as_str().unwrap();
        let ply = std::fs::read(out.join(format!("{name}.ply"))).expect("bone mesh written");
        let header = String::from_utf8_lossy(&ply[..200.min(ply.len())]).to_string();
        assert!(
            header.contains(&format!("element face {}", b["triangles"])),
            "{name}: {header}"
        );
    }
    assert!(out.join("liver.ply").exists());
    let only = run_json(&[
        "anatomy",
        "--observation",
        obs,
        "--organs",
        "liver",
        "--json",
    ]);
    assert_eq!(only["organs"].as_array().map(Vec::len), Some(1));
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (obs, _) = write_inputs(dir.path());
    let fail = |args: &[&str], needle: &str| {
        let out = same().args(args).output().expect("run same");
        assert!(!out.status.success(), "same {args:?} must fail");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "same {args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    };
    let obs = obs.to_str().unwrap();
    fail(
        &["probe", "--observation", obs, "--organ", "stomach"],
        "stomach",
    );
    fail(
        &[
            "probe",
            "--observation",
            obs,
            "--organ",
            "spleen",
            "--method",
            "keypoint-baseline",
        ],
        "keypoint baseline",
    );
    fail(
        &[
            "probe",
            "--observation",
            obs,
            "--organ",
            "liver",
            "--k",
            "0",
        ],
        "k_cand",
    );
    fail(
        &["probe", "--skin", "/nonexistent.ply", "--organ", "liver"],
        "nonexistent",
    );
    fail(
        &["anatomy", "--observation", obs, "--organs", "stomach"],
        "stomach",
    );
    std::fs::write(dir.path().join("bad.json"), "{}").unwrap();
    fail(
        &[
            "anatomy",
            "--observation",
            dir.path().join("bad.json").to_str().unwrap(),
        ],
        "not an observation",
    );
}
