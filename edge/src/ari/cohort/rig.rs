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
//! Only a skin that covers the whole body can be fitted this way: a skin shorter than
//! [`MIN_BODY_HEIGHT_M`] (a CT's partial field of view) leaves the subject without a
//! conditioning skeleton, so it does not enter the prior.

use crate::ari::cohort::Subject;
use crate::ari::error::AriError;
use crate::ari::skeleton::{Joint, PartialSkeleton, Skeleton};
use crate::body::BodyModel;
use crate::body::fit::{FitOptions, fit_skin};
use crate::mesh_io::TriMesh;

/// The least superior–inferior extent of a skin that is fitted as a whole body, metres.
pub const MIN_BODY_HEIGHT_M: f64 = 1.4;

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
    /// No whole-body skin: the subject has no conditioning skeleton.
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
            } => {
                let offsets: Vec<String> = bone_offsets_m
                    .iter()
                    .map(|(j, d)| format!("{} {:.0} mm", j.as_str(), d * 1e3))
                    .collect();
                format!(
                    "skeleton: body-model rig fitted to the skin (skin RMSE {:.1} mm); bone \
                     keypoints from the rig joints: {}",
                    skin_rmse_m * 1e3,
                    if offsets.is_empty() {
                        "none labelled".to_owned()
                    } else {
                        offsets.join(", ")
                    }
                )
            }
            Conditioning::NoWholeBodySkin { height_m } if *height_m == 0.0 => {
                "skeleton: none (no skin to fit the body model to)".to_owned()
            }
            Conditioning::NoWholeBodySkin { height_m } => format!(
                "skeleton: none (the skin spans {height_m:.2} m superior-inferior, under the \
                 {MIN_BODY_HEIGHT_M} m of a whole body, so the body model is not fitted)"
            ),
        }
    }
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
    let conditioning = match &subject.skin {
        Some(surface) if height_m >= MIN_BODY_HEIGHT_M => {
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
            let fitted = fit_skin(model, &skin, &FitOptions::default())
                .map_err(|e| fit_err(e.to_string()))?;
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
            Conditioning::Fitted {
                skin_rmse_m: fitted.quality().skin_rmse_m.unwrap_or(f64::NAN),
                bone_offsets_m,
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
    use crate::body::fit::default_macros;
    use crate::body::{JointTransform, Pose};

    fn subject(vertices: Vec<Point3<f64>>, triangles: Vec<[u32; 3]>) -> Subject {
        Subject {
            id: "s".into(),
            derived_from: None,
            organs: BTreeMap::new(),
            bones: BTreeMap::new(),
            skin: Some(Surface::new(vertices, triangles).expect("surface")),
            skeleton: PartialSkeleton::default(),
            notes: Vec::new(),
        }
    }

    #[test]
    fn a_body_model_skin_gives_back_its_own_rig() {
        let model = BodyModel::committed().expect("model");
        let shaped = model.shape(&default_macros()).expect("shape");
        let posed = shaped
            .pose(&Pose::rest(model.joint_count(), JointTransform::identity()))
            .expect("pose");
        let truth = Skeleton::from_rig(&posed.rig()).expect("skeleton");
        let mut s = subject(posed.skin().to_vec(), model.skin_triangles().to_vec());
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

    #[test]
    fn a_partial_field_of_view_leaves_no_skeleton() {
        let model = BodyModel::committed().expect("model");
        let v = vec![
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(0.3, 0.0, 0.0),
            Point3::new(0.0, 0.4, 0.0),
            Point3::new(0.0, 0.0, 0.2),
        ];
        let mut s = subject(v, vec![[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]);
        s.skeleton.set(Joint::Neck, Point3::new(0.0, 0.4, 0.0));
        let c = condition_on_rig(&mut s, &model).expect("conditioning");
        assert_eq!(c, Conditioning::NoWholeBodySkin { height_m: 0.4 });
        assert_eq!(s.skeleton.missing().len(), Joint::ALL.len());
        assert!(s.notes.last().expect("note").contains("0.40 m"));
    }
}
