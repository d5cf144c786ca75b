//! A convex-probe fan (a C1-6-like curvilinear array) and what it sees in a [`Phantom`].
//!
//! The imaging plane of a probe pose is the plane of its +z (the probe axis, into the
//! patient) and +x (toward the marker) axes. The fan is the sector of that plane within
//! `±fov/2` of +z, from the contact (the apex, a simplification of the curved footprint) out
//! to `max_depth_m`. It is sampled by `rays` rays at `step_m`. Along each ray the beam stops
//! at the first sample in bone, air or outside the body past `shadow_from_m` (acoustic
//! shadowing; the first millimetres are skin-contact and may miss the voxel skin); samples
//! beyond it are not seen. The *target share* is the share of the fan's area between
//! `min_depth_m` and `max_depth_m` that is seen and lies in the target (each sample weighted
//! by its radius, the area it stands for on a polar grid).

use nalgebra::{Isometry3, Point3, Vector3};
use same_schemas::OrganKey;

use super::phantom::{Phantom, Tissue};

/// The fan geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FanModel {
    /// Full sector angle, radians (65° for a C1-6-like probe).
    pub fov_rad: f64,
    /// Shallowest depth that counts toward the share, metres.
    pub min_depth_m: f64,
    /// Deepest imaged depth, metres.
    pub max_depth_m: f64,
    /// Rays across the sector.
    pub rays: usize,
    /// Sample spacing along a ray, metres.
    pub step_m: f64,
    /// Shadowing starts this deep, metres.
    pub shadow_from_m: f64,
    /// Half the elevational thickness of the imaging plane, metres: a point this close to
    /// the plane is in the plane's field.
    pub half_thickness_m: f64,
}

impl Default for FanModel {
    /// 65°, 3-25 cm, 33 rays, 5 mm steps, shadowing from 1 cm, a 10 mm half thickness.
    fn default() -> Self {
        FanModel {
            fov_rad: 65f64.to_radians(),
            min_depth_m: 0.03,
            max_depth_m: 0.25,
            rays: 33,
            step_m: 0.005,
            shadow_from_m: 0.01,
            half_thickness_m: 0.01,
        }
    }
}

/// What one pose's fan sees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FanView {
    /// Seen target samples over all counted samples, in `[0, 1]`.
    pub target_share: f64,
    /// Target samples that were shadowed (present but not seen), over all counted samples.
    pub shadowed_share: f64,
}

impl FanModel {
    fn directions(&self, pose: &Isometry3<f64>) -> Vec<Vector3<f64>> {
        let z = pose.rotation * Vector3::z();
        let x = pose.rotation * Vector3::x();
        (0..self.rays)
            .map(|i| {
                let t = if self.rays > 1 {
                    i as f64 / (self.rays - 1) as f64 - 0.5
                } else {
                    0.0
                };
                let a = t * self.fov_rad;
                z * a.cos() + x * a.sin()
            })
            .collect()
    }

    /// The fan of `pose` (TCP at the contact, `world` = the phantom's frame) over `target`
    /// displaced by `shift`.
    pub fn scan(
        &self,
        phantom: &Phantom,
        pose: &Isometry3<f64>,
        target: OrganKey,
        shift: &Vector3<f64>,
    ) -> FanView {
        let apex = Point3::from(pose.translation.vector);
        let steps = (self.max_depth_m / self.step_m).floor() as usize;
        let (mut counted, mut seen, mut shadowed) = (0.0f64, 0.0f64, 0.0f64);
        for d in self.directions(pose) {
            let mut blocked = false;
            for s in 1..=steps {
                let r = s as f64 * self.step_m;
                let tissue = phantom.tissue(&(apex + d * r), target, shift);
                if !blocked
                    && r >= self.shadow_from_m
                    && matches!(tissue, Tissue::Bone | Tissue::Air | Tissue::Outside)
                {
                    blocked = true;
                }
                if r >= self.min_depth_m {
                    counted += r;
                    if tissue == Tissue::Target {
                        if blocked {
                            shadowed += r;
                        } else {
                            seen += r;
                        }
                    }
                }
            }
        }
        let n = counted.max(f64::MIN_POSITIVE);
        FanView {
            target_share: seen / n,
            shadowed_share: shadowed / n,
        }
    }

    /// Whether `point` lies in the field of the imaging plane of `pose`: within
    /// `half_thickness_m` of the plane, within the sector angle and between `min_depth_m`
    /// and `max_depth_m` from the apex.
    pub fn in_field(&self, pose: &Isometry3<f64>, point: &Point3<f64>) -> bool {
        let local = pose.inverse_transform_point(point);
        if local.y.abs() > self.half_thickness_m {
            return false;
        }
        let r = (local.x * local.x + local.z * local.z).sqrt();
        let angle = local.x.atan2(local.z).abs();
        (self.min_depth_m..=self.max_depth_m).contains(&r) && angle <= 0.5 * self.fov_rad
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    /// A 40 cm slab of soft tissue (z 0..0.4), a target block at depth 8-16 cm under
    /// x, y in 0.15..0.25, and optionally a bone plate at depth 4 cm.
    fn slab(bone: bool) -> Phantom {
        let n = 40;
        let mut labels = vec![0u16; n * n * n];
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let (x, y, depth) = (i as f64 * 0.01, j as f64 * 0.01, 0.39 - k as f64 * 0.01);
                    let inside = (0.15..=0.25).contains(&x) && (0.15..=0.25).contains(&y);
                    labels[i + n * (j + n * k)] = if bone && (depth - 0.04).abs() < 0.006 {
                        3
                    } else if inside && (0.08..=0.16).contains(&depth) {
                        2
                    } else {
                        1
                    };
                }
            }
        }
        super::super::phantom::toy_phantom([n, n, n], labels)
    }

    /// A probe on the slab's top face (z = 0.39) at (0.2, 0.2), looking down (-z), marker +x.
    fn down() -> Isometry3<f64> {
        let r = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        Isometry3::from_parts(Translation3::new(0.2, 0.2, 0.39), r)
    }

    #[test]
    fn the_fan_sees_the_block_unless_a_bone_plate_shadows_it() {
        let liver = OrganKey::new("liver").unwrap();
        let fan = FanModel::default();
        let open = fan.scan(&slab(false), &down(), liver, &Vector3::zeros());
        assert!(open.target_share > 0.1, "{open:?}");
        assert_eq!(open.shadowed_share, 0.0);
        let covered = fan.scan(&slab(true), &down(), liver, &Vector3::zeros());
        assert_eq!(covered.target_share, 0.0);
        assert!(covered.shadowed_share > 0.1, "{covered:?}");
        // Moving the block out of the plane (20 cm along y) removes it from the fan.
        let away = fan.scan(&slab(false), &down(), liver, &Vector3::new(0.0, 0.2, 0.0));
        assert_eq!(away.target_share, 0.0);
    }

    #[test]
    fn in_field_needs_the_plane_the_sector_and_the_depth() {
        let fan = FanModel::default();
        let pose = down();
        assert!(fan.in_field(&pose, &Point3::new(0.2, 0.2, 0.29)));
        assert!(fan.in_field(&pose, &Point3::new(0.25, 0.2, 0.29)));
        assert!(
            !fan.in_field(&pose, &Point3::new(0.2, 0.25, 0.29)),
            "off-plane"
        );
        assert!(
            !fan.in_field(&pose, &Point3::new(0.2, 0.2, 0.38)),
            "too shallow"
        );
        assert!(
            !fan.in_field(&pose, &Point3::new(0.35, 0.2, 0.35)),
            "outside the sector"
        );
    }
}
