//! The skeletal feature `x = φ(J_local)` of an organ (paper, Supplementary Methods
//! "Skeleton-conditioned prior learning").
//!
//! Each organ uses a fixed subset of [`JOINTS_PER_ORGAN`] whitelist joints, chosen once on the
//! reference subject as the joints nearest to the organ's reference centroid
//! ([`JointSubset::nearest`]) and stored in the prior. With the selected joints `j1, j2, j3`
//! in the subject's ACS (metres), `φ` is the 10-vector
//!
//! | index | feature |
//! |---|---|
//! | 0–2 | `j2 − j1` (relative offset to the first joint) |
//! | 3–5 | `j3 − j1` |
//! | 6, 7, 8 | `‖j1 − j2‖`, `‖j1 − j3‖`, `‖j2 − j3‖` (pairwise distances) |
//! | 9 | `cos ∠(j2 − j1, j3 − j1)`, the angle at the first joint (0 when an offset vanishes) |

use nalgebra::{Point3, SVector, Vector3};
use serde::{Deserialize, Serialize};

use super::error::AriError;
use super::skeleton::{Joint, Skeleton};

/// Joints per organ (the paper's default `N = 3`).
pub const JOINTS_PER_ORGAN: usize = 3;
/// Length of `φ`: two offsets, three distances, one angle cosine.
pub const FEATURE_DIM: usize = 10;

/// A feature vector `φ(J_local)`.
pub type Features = SVector<f64, FEATURE_DIM>;

/// Three distinct whitelist joints, in selection order (nearest first).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "[Joint; 3]", into = "[Joint; 3]")]
pub struct JointSubset([Joint; JOINTS_PER_ORGAN]);

impl TryFrom<[Joint; 3]> for JointSubset {
    type Error = AriError;
    fn try_from(j: [Joint; 3]) -> Result<Self, AriError> {
        if j[0] == j[1] || j[0] == j[2] || j[1] == j[2] {
            return Err(AriError::Asset(format!(
                "joint subset {j:?} repeats a joint"
            )));
        }
        Ok(JointSubset(j))
    }
}

impl From<JointSubset> for [Joint; 3] {
    fn from(s: JointSubset) -> Self {
        s.0
    }
}

impl JointSubset {
    /// The [`JOINTS_PER_ORGAN`] whitelist joints nearest to `centroid` (both in the ACS of
    /// `skeleton`), ties broken by joint id.
    pub fn nearest(skeleton: &Skeleton, centroid: &Point3<f64>) -> JointSubset {
        let mut by_distance: Vec<(f64, Joint)> = Joint::ALL
            .into_iter()
            .map(|j| ((skeleton.local(j) - centroid).norm(), j))
            .collect();
        by_distance.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        JointSubset([by_distance[0].1, by_distance[1].1, by_distance[2].1])
    }

    pub fn joints(&self) -> &[Joint; JOINTS_PER_ORGAN] {
        &self.0
    }

    /// `φ` of this subset on `skeleton`, in its ACS.
    pub fn features(&self, skeleton: &Skeleton) -> Features {
        let [a, b, c] = self.0.map(|j| skeleton.local(j));
        phi(&a, &b, &c)
    }
}

/// `φ(j1, j2, j3)` (see the module table).
pub fn phi(j1: &Point3<f64>, j2: &Point3<f64>, j3: &Point3<f64>) -> Features {
    let (u, v): (Vector3<f64>, Vector3<f64>) = (j2 - j1, j3 - j1);
    let (nu, nv) = (u.norm(), v.norm());
    let cos = if nu > 0.0 && nv > 0.0 {
        u.dot(&v) / (nu * nv)
    } else {
        0.0
    };
    Features::from_column_slice(&[u.x, u.y, u.z, v.x, v.y, v.z, nu, nv, (j3 - j2).norm(), cos])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ari::skeleton::tests::upright;

    #[test]
    fn phi_of_a_right_triangle() {
        let f = phi(
            &Point3::origin(),
            &Point3::new(3.0, 0.0, 0.0),
            &Point3::new(0.0, 4.0, 0.0),
        );
        let want = [3.0, 0.0, 0.0, 0.0, 4.0, 0.0, 3.0, 4.0, 5.0, 0.0];
        assert_eq!(f.as_slice(), &want);
    }

    #[test]
    fn nearest_joints_of_a_pelvic_point() {
        let s = upright();
        let subset = JointSubset::nearest(&s, &Point3::new(0.0, 0.02, 0.05));
        assert_eq!(subset.joints()[0], Joint::MidHip);
        let mut rest = [subset.joints()[1], subset.joints()[2]];
        rest.sort();
        assert_eq!(rest, [Joint::LeftHip, Joint::RightHip]);
        // mid-hip, left hip, right hip are collinear: the angle at mid-hip is 180°.
        assert!((subset.features(&s)[9] + 1.0).abs() < 1e-12);
        assert!(JointSubset::try_from([Joint::Neck, Joint::Neck, Joint::MidHip]).is_err());
    }
}
