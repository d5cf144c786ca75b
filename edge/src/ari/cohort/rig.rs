//! The conditioning skeleton of a real subject: the whitelist joints of the body model fitted
//! to the subject's skin.
//!
//! The paper conditions the prior on the *rest rig* of the registered body model and insists
//! on train–test consistency (Supplementary Methods, "Skeleton-conditioned prior learning").
//! At run time SAMe reads the skeleton from the rig of the body model fitted to the
//! observation ([`Skeleton::from_rig`], posed rig in `world`). A cohort subject's skeleton is
//! therefore read the same way: the body model is fitted to the subject's skin with the fit
//! that `same anatomy --skin` uses ([`fit_skin`], [`FitOptions::default`]), and the subject's
//! skeleton becomes that rig's whitelist joints, in the cohort frame.
//!
//! The bone-label keypoints ([`import::keypoints`](crate::ari::import::keypoints)) are *not*
//! the conditioning skeleton, because MakeHuman's joints do not sit where the bones put them:
//! on the ICRP phantoms the fitted rig's hip joints lie 19-25 mm lateral, 12-18 mm superior
//! and 23-52 mm posterior of the femoral-head centres, and its shoulder joints 40-60 mm below
//! the humeral heads. A prior trained on bone keypoints and evaluated on a body-model rig
//! reads features it has never seen (issue #6: organ centroids 15 cm too high). The bone
//! keypoints stay in the subject's notes, as the distance to each rig joint.
//!
//! A skin that covers the whole body ([`MIN_BODY_HEIGHT_M`] or more) is fitted this way. A
//! shorter skin that was cut by the faces of its volume (a CT's partial field of view, such
//! as an abdominal CT) and whose femoral heads are labelled is fitted with the
//! field-of-view-aware fit ([`FieldOfView`]: the volume's box, caps off `E_s2m`, only model
//! vertices inside the box in `E_m2s`, the CT's frame as the orientation and the model's
//! mid-hip started between the femoral heads). Its joints outside the field of view
//! (shoulders, neck for an abdominal CT) are then extrapolated by the body model's shape
//! prior, which [`Conditioning::FittedToFieldOfView`] records. Any other skin leaves the
//! subject without a conditioning skeleton, so it does not enter the prior.

use crate::ari::cohort::Subject;
use crate::ari::error::AriError;
use crate::ari::skeleton::{Joint, PartialSkeleton, Skeleton};
use crate::body::BodyModel;
use crate::body::fit::{FieldOfView, FitOptions, InitialOrientation, fit_skin};
use crate::mesh_io::TriMesh;

/// The least superior–inferior extent of a skin that is fitted as a whole body, metres.
pub const MIN_BODY_HEIGHT_M: f64 = 1.4;

/// Skin points less than this inside a face of the imaged volume lie on a cap, metres:
/// 2.5 skin voxels of the import recipe (4 mm), which covers the cap's offset from the face
/// (at most about one voxel) and the rim that the smoothing (σ 1.2 voxels) rounds.
pub const CAP_TOLERANCE_M: f64 = 0.01;

/// Least share of the skin's vertices on the caps for the skin to count as cut by the
/// field of view (a skin that merely grazes a face of its volume is not).
pub const MIN_CAP_SHARE: f64 = 0.01;

/// How a subject's conditioning skeleton was obtained.
#[derive(Debug, Clone, PartialEq)]
pub enum Conditioning {
    /// The body model was fitted to the skin; its rig gives the skeleton.
    Fitted {
        /// RMS distance of the fitted skin to the subject's skin, metres.
        skin_rmse_m: f64,
        /// Distance of each bone-label keypoint to the rig joint, metres.
        bone_offsets_m: Vec<(Joint, f64)>,
    },
    /// The skin is a partial field of view: the body model was fitted to it with the
    /// field-of-view-aware fit; its rig gives the skeleton, the joints outside the field of
    /// view extrapolated by the body model's shape prior.
    FittedToFieldOfView {
        /// RMS distance of the fitted skin to the subject's skin inside the field of view,
        /// metres.
        skin_rmse_m: f64,
        /// The superior–inferior span of the field of view (of the cut skin), cohort-frame
        /// `y`, metres: `[inferior, superior]`.
        field_of_view_m: [f64; 2],
        /// Stature of the fitted body model (its rest skin's superior–inferior extent),
        /// metres.
        stature_m: f64,
        /// Distance of each bone-label keypoint to the rig joint, metres.
        bone_offsets_m: Vec<(Joint, f64)>,
    },
    /// Neither a whole-body skin nor a usable partial field of view: the subject has no
    /// conditioning skeleton.
    NoWholeBodySkin {
        /// Superior–inferior extent of the skin, metres (0 without a skin).
        height_m: f64,
    },
}

impl Conditioning {
    /// One line for the subject's notes.
    pub fn note(&self) -> String {
        match self {
            Conditioning::Fitted {
                skin_rmse_m,
                bone_offsets_m,
            } => format!(
                "skeleton: body-model rig fitted to the skin (skin RMSE {:.1} mm); bone \
                 keypoints from the rig joints: {}",
                skin_rmse_m * 1e3,
                offsets_note(bone_offsets_m)
            ),
            Conditioning::FittedToFieldOfView {
                skin_rmse_m,
                field_of_view_m,
                stature_m,
                bone_offsets_m,
            } => format!(
                "skeleton: body-model rig fitted to a partial field of view (superior-inferior \
                 {:.3} to {:.3} m, skin RMSE {:.1} mm inside it), joints outside it \
                 extrapolated by the body model's shape prior (fitted stature {:.2} m); bone \
                 keypoints from the rig joints: {}",
                field_of_view_m[0],
                field_of_view_m[1],
                skin_rmse_m * 1e3,
                stature_m,
                offsets_note(bone_offsets_m)
            ),
            Conditioning::NoWholeBodySkin { height_m } if *height_m == 0.0 => {
                "skeleton: none (no skin to fit the body model to)".to_owned()
            }
            Conditioning::NoWholeBodySkin { height_m } => format!(
                "skeleton: none (the skin spans {height_m:.2} m superior-inferior, under the \
                 {MIN_BODY_HEIGHT_M} m of a whole body, and is not a partial field of view \
                 with both femoral heads inside it, so the body model is not fitted)"
            ),
        }
    }
}

fn offsets_note(bone_offsets_m: &[(Joint, f64)]) -> String {
    if bone_offsets_m.is_empty() {
        return "none labelled".to_owned();
    }
    bone_offsets_m
        .iter()
        .map(|(j, d)| format!("{} {:.0} mm", j.as_str(), d * 1e3))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Replaces `subject.skeleton` by its conditioning skeleton (see the module documentation)
/// and notes how it was obtained.
pub fn condition_on_rig(
    subject: &mut Subject,
    model: &BodyModel,
) -> Result<Conditioning, AriError> {
    let height_m = subject.skin.as_ref().map_or(0.0, |s| {
        let (lo, hi) = s.bounding_box();
        hi.y - lo.y
    });
    let fov = partial_field_of_view(subject);
    let conditioning = match &subject.skin {
        Some(surface) if height_m >= MIN_BODY_HEIGHT_M || fov.is_some() => {
            let skin = TriMesh::new(&subject.id, surface.vertices(), surface.triangles()).map_err(
                |source| AriError::Mesh {
                    path: subject.id.clone().into(),
                    source,
                },
            )?;
            let fit_err = |message: String| AriError::BodyFit {
                subject: subject.id.clone(),
                message,
            };
            let options = match &fov {
                None => FitOptions::default(),
                // The cohort frame has the body axes of the model's rest frame.
                Some(fov) => FitOptions {
                    initial_orientation: InitialOrientation::Given(
                        nalgebra::UnitQuaternion::identity(),
                    ),
                    field_of_view: Some(fov.clone()),
                    ..FitOptions::default()
                },
            };
            let fitted = fit_skin(model, &skin, &options).map_err(|e| fit_err(e.to_string()))?;
            let rig = fitted.posed_rig().map_err(|e| fit_err(e.to_string()))?;
            let skeleton = Skeleton::from_rig(&rig)?;
            let bone_offsets_m = Joint::ALL
                .into_iter()
                .filter_map(|j| {
                    subject
                        .skeleton
                        .get(j)
                        .map(|b| (j, (b - skeleton.joint(j)).norm()))
                })
                .collect();
            subject.skeleton = partial(&skeleton);
            let skin_rmse_m = fitted.quality().skin_rmse_m.unwrap_or(f64::NAN);
            match fov {
                None => Conditioning::Fitted {
                    skin_rmse_m,
                    bone_offsets_m,
                },
                Some(_) => {
                    let (lo, hi) = surface.bounding_box();
                    let rest = fitted.shaped().skin();
                    let (top, bottom) = rest
                        .iter()
                        .fold((f64::NEG_INFINITY, f64::INFINITY), |(t, b), p| {
                            (t.max(p.y), b.min(p.y))
                        });
                    Conditioning::FittedToFieldOfView {
                        skin_rmse_m,
                        field_of_view_m: [lo.y, hi.y],
                        stature_m: top - bottom,
                        bone_offsets_m,
                    }
                }
            }
        }
        _ => {
            subject.skeleton = PartialSkeleton::default();
            Conditioning::NoWholeBodySkin { height_m }
        }
    };
    subject.notes.push(conditioning.note());
    Ok(conditioning)
}

/// Whether `subject`'s skin is a partial field of view: shorter than [`MIN_BODY_HEIGHT_M`]
/// and cut by the faces of its imaged volume (at least [`MIN_CAP_SHARE`] of its vertices
/// less than [`CAP_TOLERANCE_M`] inside one of them). Such a skin's extents are those of
/// the slab, not of the body. A subject without an imaged volume (a mesh library, a virtual
/// subject) is not.
pub fn is_partial_field_of_view(subject: &Subject) -> bool {
    let (Some(skin), Some(faces)) = (subject.skin.as_ref(), subject.imaged.as_ref()) else {
        return false;
    };
    let (lo, hi) = skin.bounding_box();
    let on_caps = skin
        .vertices()
        .iter()
        .filter(|p| faces.iter().any(|f| f.depth(p) < CAP_TOLERANCE_M))
        .count();
    hi.y - lo.y < MIN_BODY_HEIGHT_M
        && !faces.is_empty()
        && on_caps as f64 >= MIN_CAP_SHARE * skin.vertices().len() as f64
}

/// The field of view of a partial-field-of-view skin ([`is_partial_field_of_view`]), started
/// between the femoral-head keypoints; `None` for any other skin, or when a femoral head is
/// missing or outside the volume.
fn partial_field_of_view(subject: &Subject) -> Option<FieldOfView> {
    if !is_partial_field_of_view(subject) {
        return None;
    }
    let faces = subject.imaged.as_ref()?;
    let left = subject.skeleton.get(Joint::LeftHip)?;
    let right = subject.skeleton.get(Joint::RightHip)?;
    FieldOfView::new(
        faces.clone(),
        CAP_TOLERANCE_M,
        nalgebra::center(&left, &right),
    )
    .ok()
}

fn partial(skeleton: &Skeleton) -> PartialSkeleton {
    let mut p = PartialSkeleton::default();
    for j in Joint::ALL {
        if j != Joint::MidHip {
            p.set(j, skeleton.joint(j));
        }
    }
    p
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use nalgebra::Point3;

    use super::*;
    use crate::ari::cohort::Surface;
    use crate::body::fit::{CutPlane, default_macros};
    use crate::body::{JointTransform, Pose};

    /// The skin vertices of `model`'s default body at rest and that body's rig skeleton.
    fn default_body(model: &BodyModel) -> (Vec<Point3<f64>>, Skeleton) {
        let shaped = model.shape(&default_macros()).expect("shape");
        let posed = shaped
            .pose(&Pose::rest(model.joint_count(), JointTransform::identity()))
            .expect("pose");
        let truth = Skeleton::from_rig(&posed.rig()).expect("skeleton");
        (posed.skin().to_vec(), truth)
    }

    fn subject(vertices: Vec<Point3<f64>>, triangles: Vec<[u32; 3]>) -> Subject {
        Subject {
            id: "s".into(),
            derived_from: None,
            organs: BTreeMap::new(),
            bones: BTreeMap::new(),
            skin: Some(Surface::new(vertices, triangles).expect("surface")),
            imaged: None,
            skeleton: PartialSkeleton::default(),
            notes: Vec::new(),
        }
    }

    #[test]
    fn a_body_model_skin_gives_back_its_own_rig() {
        let model = BodyModel::committed().expect("model");
        let (skin, truth) = default_body(&model);
        let mut s = subject(skin, model.skin_triangles().to_vec());
        // A bone keypoint 3 cm from the rig's left hip is reported, not used.
        s.skeleton.set(
            Joint::LeftHip,
            truth.joint(Joint::LeftHip) + nalgebra::Vector3::x() * 0.03,
        );
        let c = condition_on_rig(&mut s, &model).expect("conditioning");
        let Conditioning::Fitted {
            skin_rmse_m,
            bone_offsets_m,
        } = c
        else {
            panic!("a whole-body skin is fitted: {c:?}");
        };
        assert!(skin_rmse_m < 0.005, "skin RMSE {skin_rmse_m}");
        let fitted = s.skeleton.complete().expect("complete skeleton");
        for j in Joint::ALL {
            let d = (fitted.joint(j) - truth.joint(j)).norm();
            assert!(d < 0.01, "{}: {d} m from the truth", j.as_str());
        }
        assert_eq!(bone_offsets_m.len(), 1);
        assert!(
            (bone_offsets_m[0].1 - 0.03).abs() < 0.01,
            "{bone_offsets_m:?}"
        );
        assert!(s.notes.last().expect("note").contains("left_hip"));
    }

    /// The faces of the box `lo..hi` (cohort frame), inside towards it.
    fn box_faces(lo: Point3<f64>, hi: Point3<f64>) -> Vec<CutPlane> {
        (0..3)
            .flat_map(|a| {
                let e = nalgebra::Vector3::ith(a, 1.0);
                [
                    CutPlane::new(lo, e).expect("plane"),
                    CutPlane::new(hi, -e).expect("plane"),
                ]
            })
            .collect()
    }

    #[test]
    fn a_degenerate_partial_skin_leaves_no_skeleton() {
        let model = BodyModel::committed().expect("model");
        let v = vec![
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(0.3, 0.0, 0.0),
            Point3::new(0.0, 0.4, 0.0),
            Point3::new(0.0, 0.0, 0.2),
        ];
        let tetrahedron = subject(v, vec![[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]);
        // No imaged volume: nothing says where the skin was cut.
        let mut s = tetrahedron.clone();
        s.skeleton.set(Joint::Neck, Point3::new(0.0, 0.4, 0.0));
        let c = condition_on_rig(&mut s, &model).expect("conditioning");
        assert_eq!(c, Conditioning::NoWholeBodySkin { height_m: 0.4 });
        assert_eq!(s.skeleton.missing().len(), Joint::ALL.len());
        assert!(s.notes.last().expect("note").contains("0.40 m"));
        // Cut by its volume's faces, but without femoral heads to start from.
        let mut s = tetrahedron;
        s.imaged = Some(box_faces(
            Point3::new(-0.1, 0.0, -0.1),
            Point3::new(0.4, 0.4, 0.3),
        ));
        let c = condition_on_rig(&mut s, &model).expect("conditioning");
        assert_eq!(c, Conditioning::NoWholeBodySkin { height_m: 0.4 });
    }

    #[test]
    fn an_abdominal_field_of_view_gets_a_fitted_skeleton() {
        // Synthetic: the default body cut to an abdominal slab, closed by caps, in a box
        // whose superior and inferior faces are the slab's.
        let model = BodyModel::committed().expect("model");
        let (skin, truth) = default_body(&model);
        let mid = truth.joint(Joint::MidHip);
        let (lo, hi) = (mid.y - 0.10, mid.y + 0.32);
        let (vertices, triangles) = crate::body::fit::field_of_view::test_support::slab_skin(
            &skin,
            model.skin_triangles(),
            lo,
            hi,
            0.03,
        );
        let mut s = subject(vertices, triangles);
        s.imaged = Some(box_faces(
            Point3::new(-0.5, lo, -0.5),
            Point3::new(0.5, hi, 0.5),
        ));
        // Femoral heads 15 mm below and 35 mm in front of the rig's hips.
        let offset = nalgebra::Vector3::new(0.0, -0.015, 0.035);
        for j in [Joint::LeftHip, Joint::RightHip] {
            s.skeleton.set(j, truth.joint(j) + offset);
        }
        let c = condition_on_rig(&mut s, &model).expect("conditioning");
        let Conditioning::FittedToFieldOfView {
            skin_rmse_m,
            field_of_view_m,
            stature_m,
            ref bone_offsets_m,
        } = c
        else {
            panic!("a cut skin with femoral heads is fitted: {c:?}");
        };
        assert!(skin_rmse_m < 0.006, "skin RMSE {skin_rmse_m}");
        assert!((field_of_view_m[0] - lo).abs() < 0.03 && (field_of_view_m[1] - hi).abs() < 0.03);
        assert!((1.2..2.2).contains(&stature_m), "stature {stature_m}");
        for j in [Joint::LeftHip, Joint::RightHip] {
            let (_, d) = bone_offsets_m
                .iter()
                .find(|(k, _)| *k == j)
                .expect("offset");
            assert!((d - offset.norm()).abs() < 0.02, "{}: {d} m", j.as_str());
        }
        let fitted = s.skeleton.complete().expect("complete skeleton");
        for j in [Joint::LeftHip, Joint::RightHip] {
            let d = (fitted.joint(j) - truth.joint(j)).norm();
            assert!(d < 0.02, "{}: {d} m from the truth", j.as_str());
        }
        let note = s.notes.last().expect("note");
        assert!(
            note.contains("partial field of view") && note.contains("extrapolated"),
            "{note}"
        );
    }
}
