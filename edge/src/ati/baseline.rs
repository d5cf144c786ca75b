//! The keypoint baseline the paper compares ATI against: body keypoints, an interpolation
//! model of the target, and the probe along the surface normal.
//!
//! # Model
//! For an organ, the target estimate in the subject's ACS (metres) is, per axis `a`,
//!
//! `p̂_a = b_a + Σ_j w_{j,a} J_{j,a}`,
//!
//! an affine interpolation of the same axis of the whitelist keypoints `J_j`
//! ([`Joint::ALL`]: the hips, mid-hip, shoulders and neck, the keypoints a body fit or a pose
//! estimator gives). The weights are calibrated by least squares on the training cohort
//! ([`KeypointModel::fit`]: the minimum-norm solution, since mid-hip is the ACS origin and
//! the hips are symmetric), against each subject's organ centroid.
//!
//! # Probe
//! The contact `q` is the first skin hit from `p̂` along the organ's conventional window
//! ([`baseline_axis`]: anterior for the liver, the flank on the kidney's own side), and the
//! probe points along the inward surface normal, `r = −n(q)` (so `s_align = 1`); there is no
//! candidate search and no skeletal ranking. `s_skel` is still computed for the probe axis
//! down to the depth of `p̂` so that the baseline's path can be compared, but it does not
//! change the pose.

use nalgebra::{DMatrix, DVector, Point3, Unit, Vector3};
use same_schemas::{
    AccessRoute, Candidate, LocationKey, OrganKey, TargetFlags, TargetInit, TaskType,
};
use serde::{Deserialize, Serialize};

use super::config::AtiConfig;
use super::input::AtiInput;
use super::pose::probe_pose;
use super::scores::s_skel;
use super::views::{marker_preferences, view_plane};
use crate::ari::AriError;
use crate::ari::skeleton::{Joint, Skeleton};
use crate::convert::{pose_to_wire, vec_to_wire};

/// Organs the baseline has a window for.
pub const BASELINE_ORGANS: [&str; 3] = ["liver", "kidney_right", "kidney_left"];

/// The baseline's window of `organ`, `body` axes, with its route: the liver anteriorly
/// (`+e_z`), a kidney through the flank on its own side (`∓e_x`). `None` for other organs.
pub fn baseline_axis(organ: OrganKey) -> Option<(AccessRoute, Vector3<f64>)> {
    match organ.as_str() {
        "liver" => Some((AccessRoute::Anterior, Vector3::z())),
        "kidney_right" => Some((AccessRoute::Lateral, -Vector3::x())),
        "kidney_left" => Some((AccessRoute::Lateral, Vector3::x())),
        _ => None,
    }
}

/// The calibrated interpolation model of one organ (see the module documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KeypointModel {
    pub organ: OrganKey,
    /// `b`, ACS metres.
    pub bias: [f64; 3],
    /// `w_{j,a}`, rows in [`Joint::ALL`] order.
    pub weights: [[f64; 3]; 6],
    /// Training samples.
    pub samples: u32,
    /// Root-mean-square training error of `p̂`, metres.
    pub rmse_m: f64,
}

impl KeypointModel {
    /// Least-squares calibration on `samples`: each a skeleton and the organ's centroid, in
    /// the skeleton's frame (metres).
    pub fn fit(organ: OrganKey, samples: &[(Skeleton, Point3<f64>)]) -> Result<Self, AriError> {
        let fail = |message: String| AriError::Training {
            organ: organ.as_str().to_owned(),
            message,
        };
        if baseline_axis(organ).is_none() {
            return Err(fail("the keypoint baseline has no window for it".into()));
        }
        if samples.len() < 2 {
            return Err(fail(format!(
                "{} samples cannot calibrate the keypoint baseline",
                samples.len()
            )));
        }
        let n = samples.len();
        let mut bias = [0.0; 3];
        let mut weights = [[0.0; 3]; 6];
        let mut sq = 0.0;
        for a in 0..3 {
            let mut x = DMatrix::<f64>::zeros(n, 7);
            let mut y = DVector::<f64>::zeros(n);
            for (i, (skeleton, target)) in samples.iter().enumerate() {
                x[(i, 0)] = 1.0;
                for j in Joint::ALL {
                    x[(i, 1 + j.index())] = skeleton.local(j)[a];
                }
                y[i] = skeleton.acs().to_local(target)[a];
            }
            let w = x
                .clone()
                .svd(true, true)
                .solve(&y, 1e-10)
                .map_err(|e| fail(format!("least squares: {e}")))?;
            if w.iter().any(|v| !v.is_finite()) {
                return Err(fail("least squares gave non-finite weights".into()));
            }
            bias[a] = w[0];
            for j in Joint::ALL {
                weights[j.index()][a] = w[1 + j.index()];
            }
            sq += (x * &w - y).norm_squared();
        }
        Ok(KeypointModel {
            organ,
            bias,
            weights,
            samples: n as u32,
            rmse_m: (sq / n as f64).sqrt(),
        })
    }

    /// `p̂` in the skeleton's ACS, metres.
    pub fn predict_local(&self, skeleton: &Skeleton) -> Point3<f64> {
        Point3::from(Vector3::from_fn(|a, _| {
            self.bias[a]
                + Joint::ALL
                    .iter()
                    .map(|j| self.weights[j.index()][a] * skeleton.local(*j)[a])
                    .sum::<f64>()
        }))
    }

    /// `p̂` in the skeleton's frame (`world`), metres.
    pub fn predict(&self, skeleton: &Skeleton) -> Point3<f64> {
        skeleton.acs().to_parent(&self.predict_local(skeleton))
    }

    /// The baseline's initialization of the organ for the keypoint skeleton (in the input's
    /// `world`): one candidate, or `no_access` when `p̂` is outside the skin or its window
    /// ray misses it.
    pub fn initialize(
        &self,
        input: &AtiInput,
        skeleton: &Skeleton,
        task: TaskType,
        config: &AtiConfig,
    ) -> TargetInit {
        let p_hat = self.predict(skeleton);
        let flags = |no_access: bool| TargetFlags {
            fallback_to_centroid: false,
            no_skeleton: input.skeleton().is_none(),
            no_access,
        };
        let mut init = TargetInit {
            location: LocationKey::WHOLE,
            requested: None,
            p_tar: vec_to_wire(&p_hat.coords),
            flags: flags(true),
            candidates: Vec::new(),
            search_region: None,
        };
        let Some((route, axis)) = baseline_axis(self.organ) else {
            return init;
        };
        if !input.skin().contains(&p_hat) {
            return init;
        }
        let direction = Unit::new_normalize(skeleton.acs().axes * axis);
        let Some(hit) = input.skin().first_hit(&p_hat, &direction) else {
            return init;
        };
        let ray = -hit.normal;
        let view = view_plane(self.organ, &LocationKey::WHOLE, task, route);
        let markers = marker_preferences(view).map(|m| input.acs().axes * m);
        let probe = probe_pose(
            &hit.point,
            &hit.normal,
            &ray,
            &markers,
            config.max_tilt_rad(),
        );
        let delta = config.delta_skel_m();
        let s_skel = match input.skeleton() {
            Some(bones) => {
                let end = hit.point + ray.into_inner() * hit.distance_m;
                s_skel(bones.clearance_m(&hit.point, &end, delta), delta)
            }
            None => 1.0,
        };
        init.flags = flags(false);
        init.candidates.push(Candidate {
            rank: 1,
            contact: vec_to_wire(&hit.point.coords),
            normal: vec_to_wire(&hit.normal),
            ray: vec_to_wire(&ray),
            pose: pose_to_wire(&probe.pose),
            pose_robot_base: input
                .robot_base()
                .map(|t| pose_to_wire(&(t.isometry() * probe.pose))),
            tilt_rad: probe.tilt_rad,
            s_align: 1.0,
            s_skel,
            score: s_skel,
            access: route,
            view,
        });
        init
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ari::skeleton::PartialSkeleton;

    fn skeleton(height: f64, breadth: f64) -> Skeleton {
        let mut s = PartialSkeleton::default();
        s.set(Joint::LeftHip, Point3::new(breadth * 0.09, 0.0, 0.0));
        s.set(Joint::RightHip, Point3::new(-breadth * 0.09, 0.0, 0.0));
        s.set(
            Joint::LeftShoulder,
            Point3::new(breadth * 0.18, height * 0.5, -0.02),
        );
        s.set(
            Joint::RightShoulder,
            Point3::new(-breadth * 0.18, height * 0.5, -0.02),
        );
        s.set(Joint::Neck, Point3::new(0.0, height * 0.55, -0.04));
        s.complete().unwrap()
    }

    #[test]
    fn calibration_recovers_an_exact_interpolation() {
        let liver = OrganKey::new("liver").unwrap();
        // The liver centroid at 60 % of the trunk height, 40 % of the shoulder breadth to
        // the right, 3 cm anterior: exactly an interpolation of the keypoints.
        let truth = |s: &Skeleton| {
            let sh = s.local(Joint::RightShoulder);
            s.acs()
                .to_parent(&Point3::new(0.4 * sh.x, 1.2 * sh.y, 0.03))
        };
        let samples: Vec<(Skeleton, Point3<f64>)> = (0..12)
            .map(|i| {
                let s = skeleton(0.9 + 0.02 * i as f64, 1.2 - 0.03 * (i * i % 7) as f64);
                let p = truth(&s);
                (s, p)
            })
            .collect();
        let model = KeypointModel::fit(liver, &samples).unwrap();
        assert!(model.rmse_m < 1e-9, "{}", model.rmse_m);
        let held_out = skeleton(0.97, 1.05);
        assert!((model.predict(&held_out) - truth(&held_out)).norm() < 1e-6);
    }

    #[test]
    fn organs_without_a_window_and_tiny_cohorts_are_typed_errors() {
        let s = skeleton(1.0, 1.0);
        let spleen = OrganKey::new("spleen").unwrap();
        assert!(KeypointModel::fit(spleen, &[(s, Point3::origin()); 3]).is_err());
        let liver = OrganKey::new("liver").unwrap();
        assert!(KeypointModel::fit(liver, &[(s, Point3::origin())]).is_err());
    }
}
