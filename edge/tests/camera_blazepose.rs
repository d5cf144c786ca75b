//! BlazePose on the candle interpreter against the official MediaPipe runtime.
//!
//! The reference (`tests/data/camera/reference.json`) was written once by
//! `tools/blazepose_reference.py` with `mediapipe==0.10.21` (the graph, static image mode,
//! model complexity 1) and `tflite-runtime==2.14.0` (the bare models), on the committed
//! images: two public-domain photographs and one **synthetic** render of the body model.
//! Each stage is compared on its own so that a difference can be placed: the bare models on
//! identical inputs, then the detection, the ROI, the landmarks, the world landmarks and the
//! mask of the whole pipeline.

mod camera_support;

use camera_support::{blazepose, data_dir, image};
use same_edge::camera::blazepose::roi::roi_from_detection;
use same_edge::camera::tflite::ConvPath;
use serde_json::Value;

fn reference() -> Value {
    let text = std::fs::read_to_string(data_dir().join("reference.json")).expect("reference");
    serde_json::from_str(&text).expect("reference json")
}

fn floats(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(floats).collect(),
        Value::Number(n) => vec![n.as_f64().expect("number")],
        other => panic!("not a number: {other}"),
    }
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

const IMAGES: [&str; 3] = ["astronaut.png", "grace_hopper.png", "synthetic_supine.png"];

/// The bare models, candle interpreter vs the TFLite runtime, on the same input tensors.
#[test]
fn bare_models_match_the_tflite_runtime() {
    let Some(bp) = blazepose() else { return };
    let reference = reference();
    for name in IMAGES {
        let r = &reference["images"][name]["bare_models"];
        let img = image(name);
        let (regressors, logits) = bp
            .run_detector(&img.nearest_tensor(224, 2.0 / 255.0, -1.0))
            .unwrap();
        let det = &r["detector"];
        let best: Vec<usize> = floats(&det["best_anchors"])
            .iter()
            .map(|v| *v as usize)
            .collect();
        let mut d_logit: f64 = 0.0;
        let mut d_reg: f64 = 0.0;
        for (k, &a) in best.iter().enumerate() {
            d_logit = d_logit.max((f64::from(logits[a]) - floats(&det["logits"][k])[0]).abs());
            let ours: Vec<f64> = regressors[a * 12..a * 12 + 12]
                .iter()
                .map(|v| f64::from(*v))
                .collect();
            d_reg = d_reg.max(max_diff(&ours, &floats(&det["regressors"][k])));
        }
        let sum: f64 = regressors.iter().map(|v| f64::from(*v)).sum();
        let abs_sum: f64 = regressors.iter().map(|v| f64::from(v.abs())).sum();
        let ref_abs = floats(&det["regressor_abs_sum"])[0];
        let d_sum = (sum - floats(&det["regressor_sum"])[0]).abs() / ref_abs;
        println!(
            "{name} detector: best-16 logits max |d| {d_logit:.2e}, regressors (224-px units) max |d| {d_reg:.2e}, sum rel {d_sum:.2e}, abs-sum rel {:.2e}",
            (abs_sum - ref_abs).abs() / ref_abs
        );
        assert!(
            d_logit < 1e-2 && d_reg < 2e-2 && d_sum < 1e-4,
            "{name} detector"
        );

        let out = bp
            .run_landmarker(&img.nearest_tensor(256, 1.0 / 255.0, 0.0))
            .unwrap();
        let lm = &r["landmark"];
        let f = |v: &[f32]| v.iter().map(|x| f64::from(*x)).collect::<Vec<_>>();
        let d_lm = max_diff(&f(&out.landmarks), &floats(&lm["landmarks"]));
        let d_world = max_diff(&f(&out.world), &floats(&lm["world"]));
        let d_flag = (f64::from(out.pose_score) - floats(&lm["pose_flag"])[0]).abs();
        let seg_abs: f64 = out.segmentation.iter().map(|v| f64::from(v.abs())).sum();
        let heat_abs: f64 = out.heatmap.iter().map(|v| f64::from(v.abs())).sum();
        let d_seg = (seg_abs / floats(&lm["segmentation_abs_sum"])[0] - 1.0).abs();
        let d_heat = (heat_abs / floats(&lm["heatmap_abs_sum"])[0] - 1.0).abs();
        println!(
            "{name} landmark model: landmarks (256-px units and logits) max |d| {d_lm:.2e}, world (m) {d_world:.2e}, pose flag {d_flag:.2e}, mask abs-sum rel {d_seg:.2e}, heatmap abs-sum rel {d_heat:.2e}"
        );
        assert!(
            d_lm < 5e-2 && d_world < 1e-3 && d_flag < 1e-3,
            "{name} landmark model"
        );
        assert!(d_seg < 1e-3 && d_heat < 1e-3, "{name} landmark maps");
    }
}

/// The direct convolution kernels are deterministic (a second run gives the same bits) and
/// agree with candle's generic `conv2d` (the bench baseline): candle's gemm fuses
/// multiply-adds in the depthwise layers, so the two differ in the last bits only.
#[test]
fn conv_paths_agree_and_are_deterministic() {
    let Some(direct) = blazepose() else { return };
    assert_eq!(direct.detector().conv_path(), ConvPath::Direct);
    let candle = blazepose().unwrap().with_conv_path(ConvPath::Candle);
    let img = image("astronaut.png");
    let det_in = img.nearest_tensor(224, 2.0 / 255.0, -1.0);
    let lm_in = img.nearest_tensor(256, 1.0 / 255.0, 0.0);
    let detector = |bp: &same_edge::camera::BlazePose| {
        let (r, l) = bp.run_detector(&det_in).unwrap();
        vec![r, l]
    };
    let landmarker = |bp: &same_edge::camera::BlazePose| {
        let o = bp.run_landmarker(&lm_in).unwrap();
        vec![
            o.landmarks,
            vec![o.pose_score],
            o.world,
            o.segmentation,
            o.heatmap,
        ]
    };
    let bits = |outs: &[Vec<f32>]| -> Vec<Vec<u32>> {
        outs.iter()
            .map(|v| v.iter().map(|x| x.to_bits()).collect())
            .collect()
    };
    for (model, run) in [
        (
            "detector",
            &detector as &dyn Fn(&same_edge::camera::BlazePose) -> Vec<Vec<f32>>,
        ),
        ("landmark model", &landmarker),
    ] {
        let ours = run(&direct);
        assert!(
            bits(&ours) == bits(&run(&direct)),
            "{model}: second run differs"
        );
        let base = run(&candle);
        let sigmoid = |v: f32| 1.0 / (1.0 + (-v).exp());
        for (k, (a, b)) in ours.iter().zip(&base).enumerate() {
            let rel = a
                .iter()
                .zip(b)
                .fold(0f32, |m, (x, y)| m.max((x - y).abs() / (1.0 + y.abs())));
            // Segmentation and heatmap logits (landmark outputs 3 and 4) count as
            // probabilities: a logit of -170 may move by 2 without changing anything, and the
            // segmentation decoder amplifies last-bit differences at a few pixels (1.2e-3).
            let prob = a
                .iter()
                .zip(b)
                .fold(0f32, |m, (x, y)| m.max((sigmoid(*x) - sigmoid(*y)).abs()));
            println!(
                "{model} output {k}: direct vs candle |d| / (1 + |v|) {rel:.2e}, as probabilities {prob:.2e}"
            );
            let logits = model == "landmark model" && k >= 3;
            assert!(
                if logits { prob < 5e-3 } else { rel < 2e-4 },
                "{model} output {k}: {rel:e}, {prob:e}"
            );
        }
    }
}

/// The whole pipeline, stage by stage, vs the MediaPipe graph.
#[test]
fn pipeline_matches_mediapipe_within_1e2() {
    let Some(bp) = blazepose() else { return };
    let reference = reference();
    let mut failures = Vec::new();
    for name in IMAGES {
        let r = &reference["images"][name]["pipeline"];
        let img = image(name);
        let pose = bp.estimate(&img).unwrap();
        if r["person"] == Value::Bool(false) {
            assert!(pose.is_none(), "{name}: MediaPipe finds no person");
            println!("{name}: no person, as MediaPipe");
            continue;
        }
        let pose = pose.unwrap_or_else(|| panic!("{name}: MediaPipe finds a person"));
        let det = &r["detection"];
        let d_score = (f64::from(pose.detection.score) - floats(&det["score"])[0]).abs();
        let ours_box: Vec<f64> = pose.detection.bbox.iter().map(|v| f64::from(*v)).collect();
        let d_box = max_diff(&ours_box, &floats(&det["box"]));
        let ours_kp: Vec<f64> = pose
            .detection
            .keypoints
            .iter()
            .flatten()
            .map(|v| f64::from(*v))
            .collect();
        let d_kp = max_diff(&ours_kp, &floats(&det["keypoints"]));
        // The ROI from the reference's own detection isolates the ROI arithmetic.
        let roi = &r["roi"];
        let ref_roi = [
            floats(&roi["x_center"])[0],
            floats(&roi["y_center"])[0],
            floats(&roi["width"])[0],
            floats(&roi["height"])[0],
            floats(&roi["rotation"])[0],
        ];
        let ours_roi = [
            pose.roi.x_center,
            pose.roi.y_center,
            pose.roi.width,
            pose.roi.height,
            pose.roi.rotation,
        ];
        let d_roi = max_diff(&ours_roi, &ref_roi);
        let mut ref_det = pose.detection.clone();
        for (k, kp) in ref_det.keypoints.iter_mut().enumerate() {
            let v = floats(&det["keypoints"][k]);
            *kp = [v[0] as f32, v[1] as f32];
        }
        let own = roi_from_detection(&ref_det, img.width(), img.height());
        let d_roi_arith = max_diff(
            &[
                own.x_center,
                own.y_center,
                own.width,
                own.height,
                own.rotation,
            ],
            &ref_roi,
        );
        println!(
            "{name} detection: score |d| {d_score:.2e}, box {d_box:.2e}, keypoints {d_kp:.2e}; ROI {d_roi:.2e} (from the reference detection: {d_roi_arith:.2e})"
        );
        assert!(
            d_score < 1e-2 && d_box < 1e-2 && d_kp < 1e-2,
            "{name} detection"
        );
        assert!(d_roi_arith < 1e-5, "{name} ROI arithmetic");
        assert!(d_roi < 2e-2, "{name} ROI");

        let lms = &r["landmarks"];
        // The landmark stage alone, on the reference's ROI.
        let ref_roi_t = same_edge::camera::blazepose::roi::Roi {
            x_center: ref_roi[0],
            y_center: ref_roi[1],
            width: ref_roi[2],
            height: ref_roi[3],
            rotation: ref_roi[4],
        };
        let on_ref = bp
            .landmarks_in(&img, pose.detection.clone(), ref_roi_t)
            .unwrap();
        let mut d_stage: f64 = 0.0;
        for (k, l) in on_ref.landmarks.iter().enumerate() {
            let v = floats(&lms[k]);
            let d = (f64::from(l.x) - v[0])
                .abs()
                .max((f64::from(l.y) - v[1]).abs());
            if std::env::var_os("CAMERA_DEBUG").is_some() {
                let o = &pose.landmarks[k];
                println!(
                    "  {k:2} ref-roi |d| {d:.2e}  own |d| {:.2e} vis {:.2}",
                    (f64::from(o.x) - v[0])
                        .abs()
                        .max((f64::from(o.y) - v[1]).abs()),
                    v[3]
                );
            }
            d_stage = d_stage.max(d);
        }
        println!("{name} landmark stage on the reference ROI: x, y max |d| {d_stage:.2e}");
        failures.extend(
            (d_stage >= 1e-2).then(|| format!("{name}: landmark stage on the reference ROI")),
        );
        let (mut d_xy, mut d_z, mut d_vis, mut d_pres) = (0f64, 0f64, 0f64, 0f64);
        let mut per_landmark = Vec::new();
        for (k, l) in pose.landmarks.iter().enumerate() {
            let v = floats(&lms[k]);
            let d = (f64::from(l.x) - v[0])
                .abs()
                .max((f64::from(l.y) - v[1]).abs());
            per_landmark.push(d);
            d_xy = d_xy.max(d);
            d_z = d_z.max((f64::from(l.z) - v[2]).abs());
            d_vis = d_vis.max((f64::from(l.visibility) - v[3]).abs());
            d_pres = d_pres.max((f64::from(l.presence) - v[4]).abs());
        }
        let ours_world: Vec<f64> = pose.world.iter().flatten().map(|v| f64::from(*v)).collect();
        let d_world = max_diff(&ours_world, &floats(&r["world_landmarks"]));
        let fraction = pose.mask.data.iter().filter(|p| **p > 0.5).count() as f64
            / pose.mask.data.len() as f64;
        let d_fraction = (fraction - floats(&r["mask_fraction"])[0]).abs();
        let within = per_landmark.iter().filter(|d| **d < 1e-2).count();
        let median =
            same_schemas::stats::median(per_landmark.iter().copied()).expect("33 landmarks");
        println!(
            "{name} landmarks (33): x, y |d| median {median:.2e}, max {d_xy:.2e} (normalized), {within}/33 within 1e-2; z {d_z:.2e}, visibility {d_vis:.2e}, presence {d_pres:.2e}; world {d_world:.2e} m; mask > 0.5 fraction |d| {d_fraction:.2e}"
        );
        // The bound, on every landmark (limbs outside the photo included).
        failures.extend(
            (within < 33 || median >= 1e-3)
                .then(|| format!("{name}: landmarks x, y {d_xy:.2e}, {within}/33 within 1e-2")),
        );
        failures.extend(
            (d_vis >= 2e-2 || d_pres >= 2e-2).then(|| format!("{name}: visibility, presence")),
        );
        failures.extend((d_world >= 2e-2).then(|| format!("{name}: world landmarks")));
        failures.extend((d_fraction >= 1e-2).then(|| format!("{name}: mask")));
    }
    assert!(failures.is_empty(), "{failures:?}");
}
