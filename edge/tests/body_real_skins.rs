//! Fits to real skins checked against real bones (need `../shared`; under CI its absence
//! fails them). In CI: [`icrp_am_skin_fit_hips_against_femoral_heads`], one phantom, the skin
//! alone, with a femoral-head error bound. Ignored (minutes):
//!
//! * ICRP 110 AM and AF: the skin and the femoral-head centres from the ARI volume importer
//!   (`ari::import`, bone keypoints of `import::keypoints`); the body model is fitted to the
//!   skin alone, and to the skin plus the skeletal keypoints (hips, shoulders, neck; weight
//!   `λ_j3d = 50`), and
//!   the fitted hip-joint centres are compared with the femoral-head centres.
//! * HuBMAP Visible Human male: the skin mesh alone; the fitted hip centres against the
//!   acetabulum centres of the pelvis mesh ([`acetabulum_centre`]), and the spine joints
//!   (`spine05`-`spine01`, `neck01`) checked to lie inside the skin.
//!
//! `cargo test -p same-edge --test body_real_skins -- --ignored --nocapture`

use std::path::{Path, PathBuf};

use nalgebra::{Matrix4, Point3, Vector3, Vector4};
use parry3d::query::PointQueryWithLocation;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use same_edge::ari::Joint;
use same_edge::ari::import::labels::TableKind;
use same_edge::ari::import::{ImportConfig, nifti_subject};
use same_edge::body::BodyModel;
use same_edge::body::fit::{FitOptions, FittedBody, fit, fit_skin};
use same_edge::convert;
use same_edge::mesh_io::{self, TriMesh, Units};
use same_schemas::{DepthStatus, Keypoint3d, KeypointName};

fn shared() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/anatomy")
}

fn head(model: &BodyModel, fitted: &FittedBody<'_>, name: &str) -> Point3<f64> {
    fitted.joint_heads().expect("joint heads")[model.joint_index(name).expect("joint")]
}

/// Bound on each fitted hip centre's distance from its femoral-head centre, ICRP AM, skin
/// alone, metres: a regression guard from the measured value (61.9 mm left, 61.8 mm right,
/// 2026-12-22) with a margin of about 20 %.
const AM_SKIN_HIP_BOUND_M: f64 = 0.075;

/// The CI form of [`icrp_hips_against_femoral_heads`]: ICRP AM only, the body model fitted
/// to its skin alone (no keypoints), each fitted hip centre within [`AM_SKIN_HIP_BOUND_M`]
/// of the femoral-head centre of the ARI volume importer.
#[test]
fn icrp_am_skin_fit_hips_against_femoral_heads() {
    let Some(dir) =
        same_schemas::local::require(shared().join("icrp110"), same_schemas::local::SHARED)
    else {
        return;
    };
    let model = BodyModel::committed().unwrap();
    let t = std::time::Instant::now();
    let subject = nifti_subject(
        "AM",
        &dir.join("AM.nii.gz"),
        &dir.join("labels.tsv"),
        TableKind::Icrp,
        &ImportConfig::default(),
    )
    .unwrap();
    let surface = subject.skin.as_ref().expect("skin");
    let skin = TriMesh::new("AM", surface.vertices(), surface.triangles()).unwrap();
    let import_s = t.elapsed().as_secs_f64();
    let t = std::time::Instant::now();
    let fitted = fit_skin(&model, &skin, &FitOptions::default()).unwrap();
    let fit_s = t.elapsed().as_secs_f64();
    for (joint, truth) in [
        ("upperleg01.L", Joint::LeftHip),
        ("upperleg01.R", Joint::RightHip),
    ] {
        let truth = subject.skeleton.get(truth).expect("femoral head");
        let d = (head(&model, &fitted, joint) - truth).norm();
        println!(
            "ICRP AM skin only: {joint} {:.1} mm from the femoral head (bound {:.0} mm); import {import_s:.1} s, fit {fit_s:.1} s",
            d * 1e3,
            AM_SKIN_HIP_BOUND_M * 1e3
        );
        assert!(
            d < AM_SKIN_HIP_BOUND_M,
            "{joint}: {d} m from the femoral head"
        );
    }
}

#[test]
#[ignore = "needs ../shared and minutes: -- --ignored --nocapture"]
fn icrp_hips_against_femoral_heads() {
    let model = BodyModel::committed().unwrap();
    let dir = shared().join("icrp110");
    let options = FitOptions::default();
    for id in ["AM", "AF"] {
        let t = std::time::Instant::now();
        let subject = nifti_subject(
            id,
            &dir.join(format!("{id}.nii.gz")),
            &dir.join("labels.tsv"),
            TableKind::Icrp,
            &ImportConfig::default(),
        )
        .unwrap();
        let surface = subject.skin.as_ref().expect("skin");
        let skin = TriMesh::new(id, surface.vertices(), surface.triangles()).unwrap();
        let import_s = t.elapsed().as_secs_f64();
        let truth_l = subject
            .skeleton
            .get(Joint::LeftHip)
            .expect("left femoral head");
        let truth_r = subject
            .skeleton
            .get(Joint::RightHip)
            .expect("right femoral head");

        let t = std::time::Instant::now();
        let alone = fit_skin(&model, &skin, &options).unwrap();
        let alone_s = t.elapsed().as_secs_f64();
        let keypoints: Vec<Keypoint3d> = [
            (Joint::LeftHip, KeypointName::LeftHip),
            (Joint::RightHip, KeypointName::RightHip),
            (Joint::LeftShoulder, KeypointName::LeftShoulder),
            (Joint::RightShoulder, KeypointName::RightShoulder),
            (Joint::Neck, KeypointName::Neck),
        ]
        .into_iter()
        .filter_map(|(j, name)| {
            subject.skeleton.get(j).map(|p| Keypoint3d {
                name,
                position: p.coords.into(),
                confidence: 1.0,
                depth: DepthStatus::Geometric,
            })
        })
        .collect();
        // Bone keypoints are exact: weigh them well above the surface (λ_j3d = 50).
        let with_options = FitOptions {
            min_keypoints: 3,
            keypoint_weight: 50.0,
            ..options.clone()
        };
        let t = std::time::Instant::now();
        let with = fit(&model, &keypoints, Some(&skin), &with_options).unwrap();
        let with_s = t.elapsed().as_secs_f64();
        for (label, fitted, secs) in [
            ("skin only", &alone, alone_s),
            ("skin + skeletal keypoints", &with, with_s),
        ] {
            let dl = head(&model, fitted, "upperleg01.L") - truth_l;
            let dr = head(&model, fitted, "upperleg01.R") - truth_r;
            let (l, r) = (dl.norm(), dr.norm());
            // Body axes: +x the subject's left, +y superior, +z anterior.
            println!(
                "ICRP {id} {label}: hip offset (x, y, z) L {:.0?} R {:.0?} mm",
                (dl * 1e3).as_slice(),
                (dr * 1e3).as_slice()
            );
            println!(
                "ICRP {id} {label}: hip error L {:.1} mm, R {:.1} mm; skin rmse {:.1} mm; keypoint rmse {:.1} mm; femoral heads L {:.0?} R {:.0?} mm; macros {:?}; inflation {:.1} mm; {} keypoints; import {import_s:.1} s, fit {secs:.1} s",
                l * 1e3,
                r * 1e3,
                fitted.quality().skin_rmse_m.unwrap_or(f64::NAN) * 1e3,
                fitted.quality().keypoint_rmse_m.unwrap_or(f64::NAN) * 1e3,
                (truth_l.coords * 1e3).as_slice(),
                (truth_r.coords * 1e3).as_slice(),
                fitted.macros(),
                fitted.inflation_m() * 1e3,
                if label == "skin only" {
                    0
                } else {
                    keypoints.len()
                },
            );
            assert!(l < 0.1 && r < 0.1, "{id} {label}: hips off by {l} / {r} m");
        }
    }
}

/// Residual tolerance of a point on an acetabulum sphere, metres.
const CUP_TOLERANCE_M: f64 = 0.002;
/// Radius range of an adult acetabulum, metres.
const CUP_RADIUS_M: (f64, f64) = (0.020, 0.032);

/// The sphere through four points: centre and radius.
fn sphere(p: [&Point3<f64>; 4]) -> Option<(Point3<f64>, f64)> {
    // x² + y² + z² + D x + E y + F z + G = 0.
    let mut a = Matrix4::zeros();
    let mut b = Vector4::zeros();
    for (i, q) in p.iter().enumerate() {
        a.set_row(i, &nalgebra::RowVector4::new(q.x, q.y, q.z, 1.0));
        b[i] = -(q.coords.norm_squared());
    }
    let s = a.lu().solve(&b)?;
    let c = Point3::new(-s[0] / 2.0, -s[1] / 2.0, -s[2] / 2.0);
    let r2 = c.coords.norm_squared() - s[3];
    (r2 > 0.0).then(|| (c, r2.sqrt()))
}

/// The acetabulum centre of one side of a hip-bone mesh, by a seeded RANSAC sphere fit:
/// candidates are the vertices of that side (`side` = +1 left, −1 right of the mesh's mean
/// x) whose outward normal points laterally (`n_x · side > 0.3`): the cup's surface faces
/// the femoral head. Spheres through 4 random candidates with a radius in
/// [`CUP_RADIUS_M`] and the centre lateral of the points' mean score the candidates within
/// [`CUP_TOLERANCE_M`] of the sphere whose normal points towards the centre; the best is
/// refined as the mean of the inliers' points pushed back by the radius along their normals.
fn acetabulum_centre(pelvis: &TriMesh, side: f64) -> (Point3<f64>, f64, usize) {
    let mid = pelvis.vertices().iter().map(|p| p.x).sum::<f64>() / pelvis.vertices().len() as f64;
    let cand: Vec<(Point3<f64>, Vector3<f64>)> = pelvis
        .vertices()
        .iter()
        .zip(pelvis.normals())
        .filter(|(p, n)| (p.x - mid) * side > 0.0 && n.x * side > 0.3)
        .map(|(p, n)| (*p, *n))
        .collect();
    let mean = cand.iter().map(|(p, _)| p.coords).sum::<Vector3<f64>>() / cand.len() as f64;
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let mut best = (Point3::origin(), 0.0, 0usize);
    for _ in 0..20_000 {
        let idx: [usize; 4] = std::array::from_fn(|_| rng.random_range(0..cand.len()));
        let Some((c, r)) = sphere(idx.map(|i| &cand[i].0)) else {
            continue;
        };
        if !(CUP_RADIUS_M.0..CUP_RADIUS_M.1).contains(&r) || (c.x - mean.x) * side <= 0.0 {
            continue;
        }
        let inliers = cand
            .iter()
            .filter(|(p, n)| ((p - c).norm() - r).abs() < CUP_TOLERANCE_M && n.dot(&(c - p)) > 0.0)
            .count();
        if inliers > best.2 {
            best = (c, r, inliers);
        }
    }
    let (c, r, _) = best;
    let inliers: Vec<Point3<f64>> = cand
        .iter()
        .filter(|(p, n)| ((p - c).norm() - r).abs() < CUP_TOLERANCE_M && n.dot(&(c - p)) > 0.0)
        .map(|(p, n)| p + n * r)
        .collect();
    let refined = Point3::from(
        inliers.iter().map(|p| p.coords).sum::<Vector3<f64>>() / inliers.len().max(1) as f64,
    );
    (refined, r, inliers.len())
}

/// Whether `p` lies inside the closed, outward mesh `mesh` (the closest point's face normal
/// points away from `p`).
fn inside(mesh: &TriMesh, parry: &parry3d::shape::TriMesh, p: &Point3<f64>) -> bool {
    let (proj, (tri, _)) =
        parry.project_local_point_and_get_location(convert::point_to_parry(p), false);
    let q = convert::point_from_parry(proj.point);
    let [a, b, c] = mesh.triangles()[tri as usize].map(|i| mesh.vertices()[i as usize]);
    let n = (b - a).cross(&(c - a));
    n.dot(&(p - q)) < 0.0
}

#[test]
#[ignore = "needs ../shared and a minute: -- --ignored --nocapture"]
fn hubmap_hips_against_acetabula_and_spine_inside() {
    let dir = shared().join("hubmap_vh_male");
    let model = BodyModel::committed().unwrap();
    let skin = mesh_io::read_skin(&dir.join("VH_M_Skin.glb"), Units::M).unwrap();
    let pelvis = mesh_io::read(&dir.join("VH_M_Pelvis.glb"), Units::M).unwrap();
    let t = std::time::Instant::now();
    let fitted = fit_skin(&model, &skin, &FitOptions::default()).unwrap();
    let fit_s = t.elapsed().as_secs_f64();
    let q = fitted.quality();
    println!(
        "HuBMAP VH male skin ({} vertices): skin rmse {:.1} mm, macros {:?}, inflation {:.1} mm, fit {fit_s:.1} s",
        skin.vertices().len(),
        q.skin_rmse_m.unwrap_or(f64::NAN) * 1e3,
        fitted.macros(),
        fitted.inflation_m() * 1e3
    );
    for (name, side) in [("upperleg01.L", 1.0), ("upperleg01.R", -1.0)] {
        let (cup, r, n) = acetabulum_centre(&pelvis, side);
        let hip = head(&model, &fitted, name);
        let d = hip - cup;
        println!(
            "  {name}: acetabulum centre {:.1?} mm (sphere r {:.1} mm, {n} inliers); fitted hip {:.1?} mm; distance {:.1} mm (dx {:.1}, dy {:.1}, dz {:.1})",
            (cup.coords * 1e3).as_slice(),
            r * 1e3,
            (hip.coords * 1e3).as_slice(),
            d.norm() * 1e3,
            d.x * 1e3,
            d.y * 1e3,
            d.z * 1e3
        );
        assert!(n > 50, "no acetabulum found on side {side}");
        assert!(
            d.norm() < 0.08,
            "{name}: {} m from the acetabulum",
            d.norm()
        );
    }
    let parry = skin.to_parry().unwrap();
    // The spine joints. Not `root`: MakeHuman's root is a control bone whose head lies 108 mm
    // posterior of the hip joints at rest, at the sacral skin.
    for name in [
        "spine05", "spine04", "spine03", "spine02", "spine01", "neck01",
    ] {
        let p = head(&model, &fitted, name);
        let ok = inside(&skin, &parry, &p);
        println!(
            "  {name} {:.1?} mm inside the skin: {ok}",
            (p.coords * 1e3).as_slice()
        );
        assert!(ok, "{name} lies outside the skin");
    }
}
