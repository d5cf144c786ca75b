//! The rendering pipeline of one synthetic frame (see [`render`]).

use nalgebra::{Point3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::frame::{GroundTruth, SyntheticFrame};
use super::keypoints::{self, Images};
use super::raycast::{PixelLabel, Scene, Slab};
use super::scene::{JITTERED_JOINTS, jitter, supine_rotation, symmetric};
use super::subject::{ShapedSubject, stature_and_bmi};
use super::{SceneOptions, SynthError, noise, shade};
use crate::body::fit::Landmarks;
use crate::body::{BodyModel, JointTransform, Pose};
use crate::mesh_io::vertex_normals;

/// Renders the body of `subject` under `options`. Synthetic.
///
/// The steps, each drawing from one seeded stream in this order: the pose (turn and joint
/// rotations), the per-vertex shape noise of the posed skin, the skin tone, the depth noise,
/// the depth holes, the keypoints. Depth comes from ray casting the perturbed skin, the bed
/// and the occluder ([`super::raycast`]); the skin cloud is the body pixels with depth; the
/// keypoints are read from the images ([`super::keypoints`]).
pub fn render(
    model: &BodyModel,
    subject: &ShapedSubject,
    options: &SceneOptions,
) -> Result<SyntheticFrame, SynthError> {
    options.check()?;
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let shaped = subject.shaped(model)?;
    let (height_m, bmi) = stature_and_bmi(&shaped)?;

    // Pose: supine, turned, joints jittered; then placed so that the rest skin's box centre
    // is on the optical axis and its back on the bed.
    let rotation = supine_rotation(symmetric(&mut rng, options.max_turn_rad));
    let mut pose = Pose::rest(
        model.joint_count(),
        JointTransform::from_rigid_parts(rotation, Vector3::zeros()),
    );
    for (name, scale) in JITTERED_JOINTS {
        let j = model
            .joint_index(name)
            .ok_or_else(|| SynthError::Scene(format!("no joint `{name}`")))?;
        pose.rotations[j] =
            UnitQuaternion::from_scaled_axis(jitter(&mut rng, options.pose_sigma_rad * scale));
    }
    let (lo, hi) = bounds(shaped.pose(&pose)?.skin());
    let centre = nalgebra::center(&lo, &hi);
    let shift = Vector3::new(-centre.x, -centre.y, options.bed_distance_m - hi.z);
    pose.placement = JointTransform::from_rigid_parts(rotation, shift);
    let posed = shaped.pose(&pose)?;
    let joint_heads: Vec<Point3<f64>> = posed
        .joint_transforms()
        .iter()
        .map(|g| Point3::from(*g.translation()))
        .collect();
    let triangles = model.skin_triangles();
    let normals = vertex_normals(posed.skin(), triangles);
    let skin = noise::shape_noise(&mut rng, posed.skin(), &normals, options.shape_noise_m);
    let tone = shade::skin_tone(rng.random_range(0.0..1.0));

    let (lo, hi) = bounds(&skin);
    let bed = Slab {
        min: Point3::new(-3.0, -3.0, hi.z),
        max: Point3::new(3.0, 3.0, hi.z + 0.3),
    };
    let occluder = match options.occlude_arm {
        None => None,
        Some(side) => Some(arm_occluder(model, &joint_heads, &skin, side)?),
    };
    let scene = Scene::new(&skin, triangles, bed, occluder)?;
    let camera = &options.camera;
    let hits = scene.render(camera);
    let mask: Vec<PixelLabel> = hits.iter().map(|h| h.label).collect();
    if !mask.contains(&PixelLabel::Body) {
        return Err(SynthError::Scene(format!(
            "the body (box {lo:?} to {hi:?}) is not in the image"
        )));
    }
    let rgb = hits
        .iter()
        .enumerate()
        .map(|(i, h)| {
            let (u, v) = (i % camera.width(), i / camera.width());
            shade::shade(h, &camera.ray(u as f64, v as f64), tone)
        })
        .collect();

    let mut depth: Vec<Option<f64>> = hits
        .iter()
        .map(|h| (h.label != PixelLabel::Nothing).then_some(h.depth_m))
        .collect();
    noise::depth_noise(&mut rng, &mut depth, options.depth_sigma_m);
    noise::drop_depth(&mut rng, &mut depth, camera.width(), options.missing_depth);
    // What the sensor delivers: whole millimetres.
    let depth_mm: Vec<u16> = depth
        .iter()
        .map(|z| z.map_or(0, |z| (z * 1000.0).round().clamp(1.0, 65535.0) as u16))
        .collect();
    let measured: Vec<Option<f64>> = depth_mm
        .iter()
        .map(|&d| (d > 0).then(|| f64::from(d) / 1000.0))
        .collect();
    let skin_points = measured
        .iter()
        .zip(&mask)
        .enumerate()
        .map(|(i, (z, l))| {
            let (u, v) = (i % camera.width(), i / camera.width());
            match (z, l) {
                (Some(z), PixelLabel::Body) => Some(camera.back_project(u as f64, v as f64, *z)),
                _ => None,
            }
        })
        .collect();

    let landmarks = Landmarks::new(model).map_err(|e| SynthError::Scene(e.to_string()))?;
    let images = Images {
        camera,
        labels: &mask,
        depth: &measured,
    };
    let (mut keypoints_2d, mut keypoints_3d) =
        keypoints::observe(&mut rng, &landmarks, &joint_heads, &skin, &images, options);
    keypoints_2d.sort_by_key(|k| k.name);
    keypoints_3d.sort_by_key(|k| k.name);

    Ok(SyntheticFrame {
        intrinsics: *camera.intrinsics(),
        depth_mm,
        rgb,
        mask,
        keypoints_2d,
        keypoints_3d,
        skin_points,
        truth: GroundTruth {
            macros: subject.macros,
            effective_weight: subject.effective_weight,
            height_m,
            bmi,
            pose,
            joint_heads,
            skin,
        },
    })
}

fn bounds(points: &[Point3<f64>]) -> (Point3<f64>, Point3<f64>) {
    points.iter().fold(
        (
            Point3::from([f64::INFINITY; 3]),
            Point3::from([f64::NEG_INFINITY; 3]),
        ),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    )
}

/// Gap between the arm's front and the occluder, metres.
const OCCLUDER_GAP_M: f64 = 0.12;
/// Margin of the occluder around the arm, metres.
const OCCLUDER_MARGIN_M: f64 = 0.04;

/// The slab over one arm (see [`super::scene`]): it covers, in x and y, the skin vertices
/// nearer to the arm's segments (mid upper arm to wrist, and the hand) than 8 cm.
fn arm_occluder(
    model: &BodyModel,
    heads: &[Point3<f64>],
    skin: &[Point3<f64>],
    side: super::Side,
) -> Result<Slab, SynthError> {
    let joint = |name: &str| {
        let full = format!("{name}.{}", side.suffix());
        model
            .joint_index(&full)
            .map(|j| heads[j])
            .ok_or_else(|| SynthError::Scene(format!("no joint `{full}`")))
    };
    let shoulder = joint("upperarm01")?;
    let elbow = joint("lowerarm01")?;
    let wrist = joint("wrist")?;
    let hand_end = wrist + (wrist - elbow) * 0.7;
    let upper = nalgebra::center(&shoulder, &elbow);
    let segment_distance = |p: &Point3<f64>, a: &Point3<f64>, b: &Point3<f64>| {
        let ab = b - a;
        let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
        (p - (a + ab * t)).norm()
    };
    let arm: Vec<&Point3<f64>> = skin
        .iter()
        .filter(|p| {
            segment_distance(p, &upper, &elbow) < 0.08
                || segment_distance(p, &elbow, &wrist) < 0.08
                || segment_distance(p, &wrist, &hand_end) < 0.08
        })
        .collect();
    if arm.is_empty() {
        return Err(SynthError::Scene("no arm vertices to occlude".into()));
    }
    let (lo, hi) = bounds(&arm.into_iter().copied().collect::<Vec<_>>());
    let top = lo.z - OCCLUDER_GAP_M;
    // Widen by the margin, scaled to the occluder's depth so that it covers the arm's image.
    let scale = top / lo.z.max(1e-3);
    let m = OCCLUDER_MARGIN_M;
    Ok(Slab {
        min: Point3::new(lo.x * scale - m, lo.y * scale - m, top - 0.01),
        max: Point3::new(hi.x * scale + m, hi.y * scale + m, top),
    })
}
