//! Canonicalization: approximate inverse skinning of posed organ vertices into the subject's
//! rest-rig space (paper, Methods "Canonical representation construction" and Supplementary
//! Methods "Canonicalization via organ-aware inverse skinning").
//!
//! With the row-vector convention of [`JointTransform`], the unposing transform of joint `j`
//! is `ΔG_j = (G_j^pose)⁻¹ G_j^rest` and a vertex maps as
//! `ṽ_canon = Σ_j w_vj ṽ_pose ΔG_j` with `w_vj ∝ (d(v, j)² + ε)⁻¹`, normalised over the
//! vertex's support `N(v)`: the organ's support joints (a trunk-restricted, organ-centric
//! subset chosen by the caller). This is a forward-style blend of per-joint unposing
//! transforms, not the exact inverse of linear blend skinning.
//!
//! Cohort subjects imported from segmented CT have no fitted body yet, so their acquisition
//! pose is their rest pose and this step is the identity for them (every `ΔG_j = I`); it is
//! applied as soon as a posed rig and its rest rig are available.

use nalgebra::Point3;

use super::error::AriError;
use crate::body::JointTransform;

/// `ε` of the inverse-squared distance weights, m².
pub const WEIGHT_EPSILON_M2: f64 = 1e-6;

/// One support joint of an organ: its posed and rest transforms and its posed position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupportJoint {
    /// `G^pose` (row-vector convention).
    pub pose: JointTransform,
    /// `G^rest`.
    pub rest: JointTransform,
    /// The joint's position in the posed (acquisition) frame, metres: `d(v, j)` is measured to it.
    pub position: Point3<f64>,
}

/// The inverse-squared distance weights `w_vj = (d² + ε)⁻¹ / Σ_k (d_k² + ε)⁻¹` of one vertex.
pub fn weights(v: &Point3<f64>, support: &[SupportJoint], out: &mut Vec<f64>) {
    out.clear();
    out.extend(
        support
            .iter()
            .map(|j| 1.0 / ((v - j.position).norm_squared() + WEIGHT_EPSILON_M2)),
    );
    let total: f64 = out.iter().sum();
    for w in out.iter_mut() {
        *w /= total;
    }
}

/// Unposes posed vertices (metres) into the rest-rig space by the blended `ΔG_j` of `support`.
pub fn unpose(
    vertices: &[Point3<f64>],
    support: &[SupportJoint],
) -> Result<Vec<Point3<f64>>, AriError> {
    if support.is_empty() {
        return Err(AriError::DegenerateRig(
            "inverse skinning needs at least one support joint".into(),
        ));
    }
    let unposing: Vec<JointTransform> = support
        .iter()
        .map(|j| j.pose.inverse().then(&j.rest))
        .collect();
    let mut w = Vec::with_capacity(support.len());
    Ok(vertices
        .iter()
        .map(|v| {
            weights(v, support, &mut w);
            let blended = unposing
                .iter()
                .zip(&w)
                .fold(nalgebra::Vector3::zeros(), |acc, (g, wj)| {
                    acc + g.apply(v).coords * *wj
                });
            Point3::from(blended)
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    #[test]
    fn a_rigidly_moved_organ_returns_to_rest() {
        // Both joints moved by the same rigid motion: the blend is that motion's inverse
        // whatever the weights.
        let motion = JointTransform::rigid(
            UnitQuaternion::from_euler_angles(0.3, -0.2, 0.5),
            Vector3::new(0.1, -0.05, 0.2),
        )
        .unwrap();
        let rest = |y: f64| {
            JointTransform::rigid(UnitQuaternion::identity(), Vector3::new(0.0, y, 0.0)).unwrap()
        };
        let (rest_a, rest_b) = (rest(0.9), rest(1.2));
        let support = [rest_a, rest_b].map(|rest| {
            let pose = rest.then(&motion);
            SupportJoint {
                pose,
                rest,
                position: pose.apply(&Point3::origin()),
            }
        });
        let rest_vertices = [Point3::new(0.05, 1.0, 0.1), Point3::new(-0.1, 1.1, 0.0)];
        let posed: Vec<_> = rest_vertices.iter().map(|v| motion.apply(v)).collect();
        let back = unpose(&posed, &support).unwrap();
        for (b, r) in back.iter().zip(&rest_vertices) {
            assert!((b - r).norm() < 1e-12);
        }
    }

    #[test]
    fn weights_follow_inverse_squared_distance() {
        let j = |y: f64| SupportJoint {
            pose: JointTransform::identity(),
            rest: JointTransform::identity(),
            position: Point3::new(0.0, y, 0.0),
        };
        let mut w = Vec::new();
        weights(&Point3::origin(), &[j(1.0), j(2.0)], &mut w);
        let (a, b) = (
            1.0 / (1.0 + WEIGHT_EPSILON_M2),
            1.0 / (4.0 + WEIGHT_EPSILON_M2),
        );
        assert!((w[0] - a / (a + b)).abs() < 1e-15);
        assert!((w[0] + w[1] - 1.0).abs() < 1e-15);
        assert!(unpose(&[Point3::origin()], &[]).is_err());
    }
}
