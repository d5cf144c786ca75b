//! The ground truth of a simulated scan: which tissue a point of a subject lies in, read from
//! the subject's label volume (ICRP 110 voxels), for a virtual subject through its
//! [`Warp`] back into the real one, with the trial's breathing shift applied to the target.

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Point3, Vector3};
use same_schemas::OrganKey;

use crate::ari::cohort::virtual_population::Warp;
use crate::ari::import::labels::LabelTable;
use crate::ari::import::volume::LabelVolume;

/// Label groups that block the beam as bone (ICRP 110 `group` names).
pub const BONE_GROUPS: [&str; 11] = [
    "ribs",
    "sternum",
    "spine_cervical",
    "spine_thoracic",
    "spine_lumbar",
    "sacrum",
    "pelvis",
    "femur",
    "scapula",
    "clavicle",
    "humerus",
];

/// Label groups that block the beam as air. ICRP labels bowel *contents*, not bowel gas, so
/// bowel gas is not modelled.
pub const AIR_GROUPS: [&str; 5] = [
    "lung_left",
    "lung_right",
    "internal_air",
    "trachea",
    "bronchi",
];

/// What a point is, for the beam.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tissue {
    /// Outside the body (label 0): the beam does not continue.
    Outside,
    Bone,
    Air,
    /// The scan's target organ (breathing shift applied).
    Target,
    /// Any other soft tissue.
    Soft,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Class {
    Outside,
    Bone,
    Air,
    Soft,
}

/// A subject's labelled body for scan simulation.
#[derive(Debug, Clone)]
pub struct Phantom {
    volume: LabelVolume,
    to_voxel: Matrix3<f64>,
    offset: Vector3<f64>,
    class: Vec<Class>,
    organs: BTreeMap<OrganKey, Vec<u16>>,
    warp: Option<Warp>,
}

impl Phantom {
    /// The phantom of a real subject's label volume (cohort frame) and table. `None` when the
    /// volume's affine is singular.
    pub fn new(volume: LabelVolume, table: &LabelTable) -> Option<Self> {
        let affine = *volume.affine();
        let to_voxel = affine.linear.try_inverse()?;
        let max_id = table.groups.values().flatten().copied().max().unwrap_or(0) as usize;
        let mut class = vec![Class::Soft; max_id + 1];
        class[0] = Class::Outside;
        for id in table.group_ids(&BONE_GROUPS) {
            class[id as usize] = Class::Bone;
        }
        for id in table.group_ids(&AIR_GROUPS) {
            class[id as usize] = Class::Air;
        }
        Some(Phantom {
            volume,
            to_voxel,
            offset: affine.offset,
            class,
            organs: table.organs.clone(),
            warp: None,
        })
    }

    /// The same phantom seen through a virtual subject's warp.
    pub fn warped(&self, warp: Warp) -> Self {
        Phantom {
            warp: Some(warp),
            ..self.clone()
        }
    }

    /// The label at a point of the real subject (nearest voxel; 0 outside the volume).
    fn label(&self, p: &Point3<f64>) -> u16 {
        let ijk = self.to_voxel * (p.coords - self.offset);
        let dims = self.volume.dims();
        let mut idx = [0usize; 3];
        for a in 0..3 {
            let v = ijk[a].round();
            if !(v >= 0.0 && v < dims[a] as f64) {
                return 0;
            }
            idx[a] = v as usize;
        }
        self.volume.label(idx[0], idx[1], idx[2])
    }

    fn class_of(&self, label: u16) -> Class {
        self.class
            .get(label as usize)
            .copied()
            .unwrap_or(Class::Soft)
    }

    /// The tissue at `p` (the subject's frame, metres) when `target` is displaced by `shift`
    /// (metres, same frame): bone and air first, then the displaced target, else soft tissue.
    pub fn tissue(&self, p: &Point3<f64>, target: OrganKey, shift: &Vector3<f64>) -> Tissue {
        let body = match &self.warp {
            Some(w) => w.body_inverse(p),
            None => *p,
        };
        match self.class_of(self.label(&body)) {
            Class::Outside => return Tissue::Outside,
            Class::Bone => return Tissue::Bone,
            Class::Air => return Tissue::Air,
            Class::Soft => {}
        }
        let moved = p - shift;
        let organ_point = match &self.warp {
            Some(w) => w.organ_inverse(target, &moved),
            None => moved,
        };
        let label = self.label(&organ_point);
        let is_target = self
            .organs
            .get(&target)
            .is_some_and(|ids| ids.binary_search(&label).is_ok());
        if is_target {
            Tissue::Target
        } else {
            Tissue::Soft
        }
    }
}

/// A test phantom on a 1 cm grid from raw labels: 1 soft tissue, 2 liver, 3 ribs.
#[cfg(test)]
pub(crate) fn toy_phantom(dims: [usize; 3], labels: Vec<u16>) -> Phantom {
    use crate::ari::import::labels::TableKind;
    use crate::ari::import::volume::Affine;
    let affine = Affine {
        linear: Matrix3::identity() * 0.01,
        offset: Vector3::zeros(),
    };
    let table = LabelTable::parse(
        "id\tname\tgroup\n1\tfat\tresidual_soft_tissue\n2\tLiver\tliver\n3\tRibs\tribs\n",
        TableKind::Icrp,
    )
    .expect("the toy label table parses");
    Phantom::new(
        LabelVolume::new(dims, labels, affine).expect("a consistent toy volume"),
        &table,
    )
    .expect("a toy phantom")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 1 cm grid: body label 1 everywhere inside a box, a liver block (2), a rib slab (3).
    pub(crate) fn block_phantom() -> Phantom {
        let dims = [20, 20, 20];
        let mut labels = vec![0u16; 8000];
        for k in 1..19 {
            for j in 1..19 {
                for i in 1..19 {
                    let l = if (8..12).contains(&i) && (8..12).contains(&j) {
                        2
                    } else if k == 15 {
                        3
                    } else {
                        1
                    };
                    labels[i + 20 * (j + 20 * k)] = l;
                }
            }
        }
        toy_phantom(dims, labels)
    }

    #[test]
    fn tissue_classes_and_the_breathing_shift() {
        let ph = block_phantom();
        let liver = OrganKey::new("liver").unwrap();
        let none = Vector3::zeros();
        assert_eq!(
            ph.tissue(&Point3::new(0.1, 0.1, 0.05), liver, &none),
            Tissue::Target
        );
        assert_eq!(
            ph.tissue(&Point3::new(0.03, 0.03, 0.05), liver, &none),
            Tissue::Soft
        );
        assert_eq!(
            ph.tissue(&Point3::new(0.03, 0.03, 0.15), liver, &none),
            Tissue::Bone
        );
        assert_eq!(
            ph.tissue(&Point3::new(0.5, 0.1, 0.1), liver, &none),
            Tissue::Outside
        );
        // Shifted 4 cm along -y, the liver block now covers y 0.04..0.08.
        let shift = Vector3::new(0.0, -0.04, 0.0);
        assert_eq!(
            ph.tissue(&Point3::new(0.1, 0.05, 0.05), liver, &shift),
            Tissue::Target
        );
        assert_eq!(
            ph.tissue(&Point3::new(0.1, 0.1, 0.05), liver, &shift),
            Tissue::Soft
        );
    }
}
