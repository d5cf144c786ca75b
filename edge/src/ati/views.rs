//! The access and view table: from which sides an organ is approached, and which imaging
//! plane (hence where the probe marker points) each approach uses.
//!
//! # Sources
//! * AIUM Practice Parameter for the Performance of an Ultrasound Examination of the Abdomen
//!   and/or Retroperitoneum (AIUM, 2022 revision): the liver, kidneys and spleen are imaged
//!   in long-axis (sagittal or coronal) and transverse planes; the kidneys and spleen also
//!   through the flank and the lower intercostal spaces.
//! * Image orientation convention (AIUM; Hagen-Ansert, *Textbook of Diagnostic Sonography*,
//!   8th ed., ch. 1; Rumack et al., *Diagnostic Ultrasound*, 5th ed., ch. 1): in
//!   longitudinal (sagittal, coronal) planes the transducer marker points toward the
//!   patient's head; in transverse planes toward the patient's right.
//! * Subcostal oblique views of the porta hepatis and the hepatic dome run along the right
//!   costal margin, marker toward the patient's right shoulder (Hagen-Ansert, ch. "Liver").
//! * The spleen and the upper renal poles are often reached only between the lower ribs, the
//!   footprint lying in the intercostal space (Rumack, ch. "Spleen"; FAST left upper
//!   quadrant view, ACEP/AIUM FAST guidelines).
//!
//! # Access axes (`body` frame: +x subject's left, +y superior, +z anterior)
//! Every organ is approached along `e_z` (the paper's forward projection). Kidneys and the
//! spleen are also approached side-on, along `±e_x` on their own side (lateral), and through
//! the posterolateral flank, along `(±e_x − e_z)/√2` (oblique).

use nalgebra::{Unit, Vector3};
use same_schemas::{AccessRoute, LocationKey, OrganKey, TaskType, ViewPlane};

use crate::body::Acs;

/// A direction from the target toward the skin along which candidates are sought, with the
/// access route it stands for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccessAxis {
    pub route: AccessRoute,
    /// Unit direction in `world`.
    pub direction: Unit<Vector3<f64>>,
}

/// Which side of the body an organ lies on, for side entries.
fn side(organ: OrganKey) -> Option<f64> {
    match organ.as_str() {
        "kidney_left" | "spleen" => Some(1.0),
        "kidney_right" => Some(-1.0),
        _ => None,
    }
}

/// The access axes of `organ`, anterior first, in `world`.
pub fn access_axes(organ: OrganKey, acs: &Acs) -> Vec<AccessAxis> {
    let to_world = |v: Vector3<f64>| Unit::new_normalize(acs.axes * v);
    let mut axes = vec![AccessAxis {
        route: AccessRoute::Anterior,
        direction: to_world(Vector3::z()),
    }];
    if let Some(s) = side(organ) {
        axes.push(AccessAxis {
            route: AccessRoute::Lateral,
            direction: to_world(Vector3::x() * s),
        });
        axes.push(AccessAxis {
            route: AccessRoute::Oblique,
            direction: to_world(Vector3::new(s, 0.0, -1.0)),
        });
    }
    axes
}

/// The imaging plane of a candidate reached by `route` for `location` of `organ` under
/// `task` (see the module's sources):
///
/// | organ | route | plane |
/// |---|---|---|
/// | liver | anterior, `porta_hepatis` or `hepatic_dome` | oblique (subcostal) |
/// | any | anterior, task `fast_exam` | transverse |
/// | any | anterior | sagittal |
/// | spleen, kidney `upper_pole` | lateral, oblique | intercostal |
/// | any | lateral, oblique | coronal |
pub fn view_plane(
    organ: OrganKey,
    location: &LocationKey,
    task: TaskType,
    route: AccessRoute,
) -> ViewPlane {
    let loc = location.as_str();
    match route {
        AccessRoute::Anterior | AccessRoute::Subcostal => {
            if organ.as_str() == "liver" && matches!(loc, "porta_hepatis" | "hepatic_dome") {
                ViewPlane::Oblique
            } else if task == TaskType::FastExam {
                ViewPlane::Transverse
            } else {
                ViewPlane::Sagittal
            }
        }
        AccessRoute::Intercostal => ViewPlane::Intercostal,
        AccessRoute::Lateral | AccessRoute::Oblique | AccessRoute::Posterior => {
            if organ.as_str() == "spleen" || loc == "upper_pole" {
                ViewPlane::Intercostal
            } else {
                ViewPlane::Coronal
            }
        }
    }
}

/// Where the marker (+x of the probe) should point for `view`, in `body` axes, best first;
/// the pose uses the first one not (nearly) parallel to the probe axis.
///
/// * sagittal, coronal: the head (`+e_y`);
/// * transverse: the patient's right (`−e_x`);
/// * oblique (subcostal): the patient's right shoulder, `(−e_x + e_y)/√2`;
/// * intercostal: posterior-superior along the rib course, `(e_y − e_z)/√2` (the lower ribs
///   descend anteriorly at roughly 45° on the lateral chest wall), so the footprint lies in
///   the intercostal space.
pub fn marker_preferences(view: ViewPlane) -> [Vector3<f64>; 3] {
    let head = Vector3::y();
    let right = -Vector3::x();
    let diag = |a: Vector3<f64>, b: Vector3<f64>| (a + b) / 2.0_f64.sqrt();
    match view {
        ViewPlane::Sagittal | ViewPlane::Coronal => [head, right, Vector3::z()],
        ViewPlane::Transverse => [right, head, Vector3::z()],
        ViewPlane::Oblique => [diag(right, head), head, right],
        ViewPlane::Intercostal => [diag(head, -Vector3::z()), head, right],
    }
}
