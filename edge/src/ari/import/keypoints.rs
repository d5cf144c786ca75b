//! Skeletal keypoints from bone labels (paper, Supplementary Table "Geometry-derived 3D
//! keypoints"): femoral heads → hips, humeral heads → shoulders, spine → neck.
//!
//! All positions are voxel centres in the cohort frame (+y superior). The midline is the mean
//! `x` of the spine voxels (else of the pelvis); bones labelled for both sides at once are
//! split by the side of the midline (`x >` midline is the subject's left).
//!
//! * Joint head (hip, shoulder): the bone's apex `a` is its most superior voxel on that side;
//!   the head centre is estimated at `a − r ŷ` ([`HEAD_RADIUS_M`]) and refined as the
//!   centroid of that side's bone voxels within [`HEAD_SUPPORT_M`] of the estimate.
//! * Neck: the centroid of the thoracic-spine voxels within [`NECK_BAND_M`] of its superior
//!   end, taken only when the cervical spine is labelled too (so the end is the
//!   cervicothoracic junction, not a field-of-view cut).

use nalgebra::{Point3, Vector3};

use super::labels::LabelTable;
use super::volume::LabelVolume;
use crate::ari::decompose::centroid;
use crate::ari::skeleton::{Joint, PartialSkeleton};

/// Typical adult femoral and humeral head radius, metres.
pub const HEAD_RADIUS_M: f64 = 0.022;
/// Radius of the sphere whose bone voxels make the head centre, metres.
pub const HEAD_SUPPORT_M: f64 = 0.025;
/// Height of the band at the top of the thoracic spine that makes the neck, metres.
pub const NECK_BAND_M: f64 = 0.015;

fn head(voxels: &[Point3<f64>]) -> Option<Point3<f64>> {
    let apex = voxels.iter().map(|p| p.y).fold(f64::NEG_INFINITY, f64::max);
    if !apex.is_finite() {
        return None;
    }
    let top: Vec<Point3<f64>> = voxels.iter().filter(|p| p.y >= apex).copied().collect();
    let estimate = centroid(&top) - Vector3::y() * HEAD_RADIUS_M;
    let support: Vec<Point3<f64>> = voxels
        .iter()
        .filter(|p| (*p - estimate).norm() <= HEAD_SUPPORT_M)
        .copied()
        .collect();
    (!support.is_empty()).then(|| centroid(&support))
}

/// The whitelist joints that the bone labels of `volume` support.
pub fn from_labels(volume: &LabelVolume, table: &LabelTable) -> PartialSkeleton {
    let mut s = PartialSkeleton::default();
    let spine = volume.voxel_centres(&table.group_ids(&[
        "spine_cervical",
        "spine_thoracic",
        "spine_lumbar",
    ]));
    let midline_source = if spine.is_empty() {
        volume.voxel_centres(&table.group_ids(&["pelvis"]))
    } else {
        spine
    };
    if midline_source.is_empty() {
        return s;
    }
    let midline = centroid(&midline_source).x;
    for (group, left, right) in [
        ("femur", Joint::LeftHip, Joint::RightHip),
        ("humerus", Joint::LeftShoulder, Joint::RightShoulder),
    ] {
        let voxels = volume.voxel_centres(&table.group_ids(&[group]));
        let (l, r): (Vec<_>, Vec<_>) = voxels.into_iter().partition(|p| p.x > midline);
        if let Some(p) = head(&l) {
            s.set(left, p);
        }
        if let Some(p) = head(&r) {
            s.set(right, p);
        }
    }
    let has_cervical = !table.group_ids(&["spine_cervical"]).is_empty()
        && !volume
            .voxel_centres(&table.group_ids(&["spine_cervical"]))
            .is_empty();
    let thoracic = volume.voxel_centres(&table.group_ids(&["spine_thoracic"]));
    if has_cervical && !thoracic.is_empty() {
        let top = thoracic
            .iter()
            .map(|p| p.y)
            .fold(f64::NEG_INFINITY, f64::max);
        let band: Vec<_> = thoracic
            .into_iter()
            .filter(|p| p.y >= top - NECK_BAND_M)
            .collect();
        s.set(Joint::Neck, centroid(&band));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ari::import::labels::TableKind;
    use crate::ari::import::volume::Affine;
    use nalgebra::Matrix3;

    #[test]
    fn femoral_heads_of_two_balls_and_a_spine() {
        // 1 mm voxels; femur ids 1 as balls of radius 10 voxels centred at x = ±40 mm,
        // spine id 2 as a midline column.
        let (nx, ny, nz) = (120, 40, 40);
        let mut labels = vec![0u16; nx * ny * nz];
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    let p = Vector3::new(i as f64, j as f64, k as f64);
                    let l = Vector3::new(20.0, 20.0, 20.0);
                    let r = Vector3::new(100.0, 20.0, 20.0);
                    let v = &mut labels[i + nx * (j + ny * k)];
                    if (p - l).norm() <= 10.0 || (p - r).norm() <= 10.0 {
                        *v = 1;
                    } else if i == 60 && k == 20 {
                        *v = 2;
                    }
                }
            }
        }
        let affine = Affine {
            linear: Matrix3::from_diagonal_element(0.001),
            offset: Vector3::new(-0.06, 0.0, 0.0),
        };
        let volume = LabelVolume::new([nx, ny, nz], labels, affine).unwrap();
        let table = LabelTable::parse(
            "id\tname\tgroup\n1\tfemur\tfemur\n2\tspine\tspine_lumbar\n",
            TableKind::Icrp,
        )
        .unwrap();
        let s = from_labels(&volume, &table);
        let left = s.get(Joint::LeftHip).unwrap();
        let right = s.get(Joint::RightHip).unwrap();
        // Ball of radius 10 mm: apex at +10 mm, estimate at −12 mm below it; the support
        // sphere clips the ball's top, so the centre sits within a few mm of the true one.
        assert!(
            (left - Point3::new(0.04, 0.02, 0.02)).norm() < 0.004,
            "{left}"
        );
        assert!(
            (right - Point3::new(-0.04, 0.02, 0.02)).norm() < 0.004,
            "{right}"
        );
        assert!(s.get(Joint::LeftShoulder).is_none());
        assert!(s.get(Joint::Neck).is_none());
    }
}
