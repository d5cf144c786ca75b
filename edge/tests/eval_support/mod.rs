//! What the CI smoke evaluations (`ari_eval`, `ati_eval`) share: a **synthetic** voxel trunk
//! imported as a real subject, with the skeletal keypoints of a trunk scaled by `s`.

use nalgebra::Point3;
use same_edge::ari::import::labels::{LabelTable, TableKind};
use same_edge::ari::import::volume::LabelVolume;
use same_edge::ari::import::{ImportConfig, volume_subject};
use same_edge::ari::skeleton::{Joint, PartialSkeleton};
use same_edge::ati::eval::cohort::RealSubject;
use same_edge::ati::eval::phantom::Phantom;

/// `volume` (ICRP-style labels of `table`, voxels of `voxel_m`) imported as subject `id`,
/// with hips, shoulders and neck of a trunk scaled by `s` (body axes, metres), and kept as
/// its phantom.
pub fn toy_subject(
    id: &str,
    volume: LabelVolume,
    table: &str,
    voxel_m: f64,
    s: f64,
) -> RealSubject {
    let table = LabelTable::parse(table, TableKind::Icrp).expect("table");
    let config = ImportConfig {
        voxel_m,
        ..ImportConfig::default()
    };
    let mut subject = volume_subject(id, &volume, &table, &config).expect("import");
    let mut k = PartialSkeleton::default();
    k.set(Joint::LeftHip, Point3::new(0.09, -0.05, 0.0) * s);
    k.set(Joint::RightHip, Point3::new(-0.09, -0.05, 0.0) * s);
    k.set(Joint::LeftShoulder, Point3::new(0.14, 0.62, -0.02) * s);
    k.set(Joint::RightShoulder, Point3::new(-0.14, 0.62, -0.02) * s);
    k.set(Joint::Neck, Point3::new(0.0, 0.68, -0.05) * s);
    subject.skeleton = k;
    RealSubject {
        phantom: Phantom::new(volume, &table).expect("phantom"),
        subject,
    }
}
