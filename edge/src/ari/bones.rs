//! Parametric bone templates for the skeleton prior.
//!
//! The body model has no bones, and meshes made from the ICRP voxels may not be
//! redistributed, so every bone group's template is a small parametric surface whose
//! parameters are statistics of the reference subject's bone surface (in its ACS): a
//! *banded elliptic shell* ([`ShellParams`]).
//!
//! * **Height bands** ([`BAND_HEIGHT_M`] apart along the ACS +y axis) each carry an ellipse
//!   in the transverse (x, z) plane: centre = the mid-range, semi-axes = half the range
//!   of the band's points between the [`RANGE_PERCENTILES`]. Between band centres the
//!   ellipse is interpolated linearly.
//! * **Angular sectors** ([`BoneGroup::sectors`] of them, the angle `θ = atan2(x − c_x,
//!   z − c_z)` about the band's centre, 0 anterior, +π/2 to the subject's left) each carry the
//!   height range of the bone in that direction (the same percentiles), or nothing when the
//!   sector holds fewer than [`MIN_SECTOR_SHARE`] of an even share of the points (no bone
//!   there: the anterior abdominal wall below the sternum, the front of the pelvis above
//!   the pubis).
//! * **Strips**: the height range of every sector is divided into `strips` equal pitches,
//!   and bone fills the central `fill` share of each. The rib cage uses 12 strips (the 12
//!   ribs of each side, which meet the sectors at their own heights, so the costal margin
//!   and the rib slope are kept) with `fill` = [`RIB_FILL`]; the gaps between strips are
//!   the intercostal windows. The other groups are one full strip.
//!
//! The surface is the strips as open ribbons on the shell (vertices at sector centres,
//! quads between neighbouring sectors that both hold bone), wound counter-clockwise seen
//! from outside the shell. ATI only needs the distance to bone, for which open surfaces
//! suffice. The parameters are what the asset stores beside the generated vertices, with
//! the ICRP citation: they are fitted statistics, not ICRP geometry.

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use super::error::AriError;

/// Height of a band of the shell's ellipse profile, metres.
pub const BAND_HEIGHT_M: f64 = 0.03;
/// Percentiles that bound a range (robust to stray voxels).
pub const RANGE_PERCENTILES: (f64, f64) = (0.02, 0.98);
/// A sector holds bone when it has at least this share of `N / sectors` points.
pub const MIN_SECTOR_SHARE: f64 = 0.15;
/// The share of the rib pitch a rib fills (rib height about 1.2 cm at a pitch of about
/// 2.2-2.5 cm laterally; Gray's Anatomy, 42nd ed., the thoracic wall).
pub const RIB_FILL: f64 = 0.5;
/// Bands with fewer points than this take the ellipse of their neighbours.
const MIN_BAND_POINTS: usize = 8;

/// A bone group of the skeleton prior and the shape of its template.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoneGroup {
    /// The bone key (`same_schemas::is_bone_key`).
    pub bone: &'static str,
    pub sectors: usize,
    pub strips: u32,
    pub fill: f64,
}

/// The groups of the skeleton prior: what ATI's skeletal clearance needs (paper, Methods
/// "Actionable Target Initialization": ribs, sternum, spine, pelvis).
pub const BONE_GROUPS: [BoneGroup; 5] = [
    BoneGroup {
        bone: "rib_cage",
        sectors: 32,
        strips: 12,
        fill: RIB_FILL,
    },
    BoneGroup {
        bone: "sternum",
        sectors: 12,
        strips: 1,
        fill: 1.0,
    },
    BoneGroup {
        bone: "spine",
        sectors: 12,
        strips: 1,
        fill: 1.0,
    },
    BoneGroup {
        bone: "pelvis",
        sectors: 24,
        strips: 1,
        fill: 1.0,
    },
    BoneGroup {
        bone: "sacrum",
        sectors: 12,
        strips: 1,
        fill: 1.0,
    },
];

/// One height band of the ellipse profile (reference ACS, metres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EllipseBand {
    pub y: f64,
    /// `(c_x, c_z)`.
    pub centre: [f64; 2],
    /// `(a_x, b_z)`.
    pub semi_axes: [f64; 2],
}

/// The parameters of a banded elliptic shell (see the module documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShellParams {
    /// Ascending in `y`, at least one.
    pub bands: Vec<EllipseBand>,
    /// Per sector, `[y_low, y_high]` of the bone, metres; `None` where there is none.
    pub sectors: Vec<Option<[f64; 2]>>,
    pub strips: u32,
    pub fill: f64,
}

/// The `RANGE_PERCENTILES` of `v` (NaN when `v` is empty).
fn range(v: Vec<f64>) -> [f64; 2] {
    let q = |p| same_schemas::stats::quantile(&v, p).unwrap_or(f64::NAN);
    [q(RANGE_PERCENTILES.0), q(RANGE_PERCENTILES.1)]
}

impl ShellParams {
    /// Fits the shell of `group` to bone surface points (reference ACS, metres).
    pub fn fit(group: &BoneGroup, points: &[Point3<f64>]) -> Result<Self, AriError> {
        let fail = |message: String| AriError::Training {
            organ: group.bone.to_owned(),
            message,
        };
        if points.len() < MIN_BAND_POINTS || group.sectors < 3 || group.strips == 0 {
            return Err(fail(format!(
                "{} points cannot fit a bone template",
                points.len()
            )));
        }
        let [y0, y1] = range(points.iter().map(|p| p.y).collect());
        let n_bands = (((y1 - y0) / BAND_HEIGHT_M).ceil() as usize).max(1);
        let height = (y1 - y0) / n_bands as f64;
        let mut bands: Vec<EllipseBand> = Vec::with_capacity(n_bands);
        for b in 0..n_bands {
            let (lo, hi) = (y0 + b as f64 * height, y0 + (b + 1) as f64 * height);
            let inside: Vec<&Point3<f64>> =
                points.iter().filter(|p| (lo..=hi).contains(&p.y)).collect();
            if inside.len() < MIN_BAND_POINTS {
                continue;
            }
            let [x0, x1] = range(inside.iter().map(|p| p.x).collect());
            let [z0, z1] = range(inside.iter().map(|p| p.z).collect());
            bands.push(EllipseBand {
                y: 0.5 * (lo + hi),
                centre: [0.5 * (x0 + x1), 0.5 * (z0 + z1)],
                semi_axes: [(0.5 * (x1 - x0)).max(1e-3), (0.5 * (z1 - z0)).max(1e-3)],
            });
        }
        if bands.is_empty() {
            return Err(fail("no height band has enough points".into()));
        }
        let mut shell = ShellParams {
            bands,
            sectors: vec![None; group.sectors],
            strips: group.strips,
            fill: group.fill,
        };
        let mut heights: Vec<Vec<f64>> = vec![Vec::new(); group.sectors];
        for p in points {
            heights[shell.sector_of(p)].push(p.y);
        }
        let min_count = (MIN_SECTOR_SHARE * points.len() as f64 / group.sectors as f64)
            .max(MIN_BAND_POINTS as f64);
        for (s, h) in heights.into_iter().enumerate() {
            if h.len() as f64 >= min_count {
                shell.sectors[s] = Some(range(h));
            }
        }
        Ok(shell)
    }

    /// The ellipse at height `y` (linear between band centres, constant beyond the ends).
    pub fn ellipse_at(&self, y: f64) -> EllipseBand {
        let b = &self.bands;
        let i = b.partition_point(|e| e.y < y);
        if i == 0 {
            return b[0];
        }
        if i == b.len() {
            return b[b.len() - 1];
        }
        let (lo, hi) = (&b[i - 1], &b[i]);
        let t = (y - lo.y) / (hi.y - lo.y);
        let mix = |u: f64, v: f64| u + t * (v - u);
        EllipseBand {
            y,
            centre: [
                mix(lo.centre[0], hi.centre[0]),
                mix(lo.centre[1], hi.centre[1]),
            ],
            semi_axes: [
                mix(lo.semi_axes[0], hi.semi_axes[0]),
                mix(lo.semi_axes[1], hi.semi_axes[1]),
            ],
        }
    }

    /// The centre angle of sector `s`: `θ_s = −π + (s + ½)·2π / S`.
    pub fn sector_angle(&self, s: usize) -> f64 {
        let n = self.sectors.len() as f64;
        -std::f64::consts::PI + (s as f64 + 0.5) * std::f64::consts::TAU / n
    }

    /// The sector of a point (by its angle about the ellipse centre at its height).
    pub fn sector_of(&self, p: &Point3<f64>) -> usize {
        let e = self.ellipse_at(p.y);
        let theta = (p.x - e.centre[0]).atan2(p.z - e.centre[1]);
        let n = self.sectors.len();
        let s = ((theta + std::f64::consts::PI) / std::f64::consts::TAU * n as f64).floor();
        (s.max(0.0) as usize).min(n - 1)
    }

    /// The shell point at angle `theta` and height `y`.
    pub fn point(&self, theta: f64, y: f64) -> Point3<f64> {
        let e = self.ellipse_at(y);
        Point3::new(
            e.centre[0] + e.semi_axes[0] * theta.sin(),
            y,
            e.centre[1] + e.semi_axes[1] * theta.cos(),
        )
    }

    /// Rows of one strip: both edges, and enough in between that no row is more than a band
    /// apart.
    fn rows(&self, low: f64, high: f64) -> usize {
        ((high - low) / BAND_HEIGHT_M).ceil().max(1.0) as usize + 1
    }

    /// The template surface: vertices (reference ACS, metres) and counter-clockwise
    /// triangles, deterministic.
    pub fn mesh(&self) -> (Vec<Point3<f64>>, Vec<[u32; 3]>) {
        let n = self.sectors.len();
        let strips = self.strips.max(1) as usize;
        let mut vertices = Vec::new();
        let mut triangles = Vec::new();
        // Strip k of sector s spans the central `fill` of its pitch; with the same row count
        // in every sector, neighbouring columns join row by row.
        let max_rows = self
            .sectors
            .iter()
            .flatten()
            .map(|[lo, hi]| self.rows(0.0, (hi - lo) / strips as f64 * self.fill))
            .max()
            .unwrap_or(2);
        let rows = max_rows.max(2);
        for k in 0..strips {
            let first = vertices.len();
            let index = |s: usize, r: usize| (first + s * rows + r) as u32;
            for s in 0..n {
                let theta = self.sector_angle(s);
                let [lo, hi] = self.sectors[s].unwrap_or([0.0, 0.0]);
                let pitch = (hi - lo) / strips as f64;
                let a = lo + pitch * (k as f64 + 0.5 * (1.0 - self.fill));
                let b = lo + pitch * (k as f64 + 0.5 * (1.0 + self.fill));
                for r in 0..rows {
                    let y = a + (b - a) * r as f64 / (rows - 1) as f64;
                    vertices.push(self.point(theta, y));
                }
            }
            for s in 0..n {
                let t = (s + 1) % n;
                if self.sectors[s].is_none() || self.sectors[t].is_none() {
                    continue;
                }
                for r in 0..rows - 1 {
                    let (p00, p10, p11, p01) =
                        (index(s, r), index(t, r), index(t, r + 1), index(s, r + 1));
                    triangles.push([p00, p10, p11]);
                    triangles.push([p00, p11, p01]);
                }
            }
        }
        // Drop the vertices of empty sectors (no triangle uses them), keeping the order.
        let mut used = vec![false; vertices.len()];
        for t in &triangles {
            for &i in t {
                used[i as usize] = true;
            }
        }
        let mut remap = vec![0u32; vertices.len()];
        let mut kept = Vec::with_capacity(vertices.len());
        for (i, v) in vertices.into_iter().enumerate() {
            if used[i] {
                remap[i] = kept.len() as u32;
                kept.push(v);
            }
        }
        for t in &mut triangles {
            *t = t.map(|i| remap[i as usize]);
        }
        (kept, triangles)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on an elliptic cylinder x = 0.15 sin θ, z = 0.1 cos θ + 0.02, y in 0..0.3,
    /// without the anterior quarter.
    fn open_cylinder() -> Vec<Point3<f64>> {
        let mut v = Vec::new();
        for i in 0..120 {
            let theta = -std::f64::consts::PI + (i as f64 + 0.5) * std::f64::consts::TAU / 120.0;
            if theta.abs() < std::f64::consts::FRAC_PI_4 {
                continue;
            }
            for j in 0..=30 {
                v.push(Point3::new(
                    0.15 * theta.sin(),
                    0.01 * j as f64,
                    0.1 * theta.cos() + 0.02,
                ));
            }
        }
        v
    }

    #[test]
    fn shell_fit_recovers_an_elliptic_cylinder_and_its_opening() {
        let group = BoneGroup {
            bone: "rib_cage",
            sectors: 16,
            strips: 1,
            fill: 1.0,
        };
        let shell = ShellParams::fit(&group, &open_cylinder()).unwrap();
        let e = shell.ellipse_at(0.15);
        assert!((e.semi_axes[0] - 0.15).abs() < 0.01, "{e:?}");
        // The anterior quarter is open, so the z range is 0.1 (posterior) down to
        // 0.1 cos 45° anteriorly: the fitted ellipse is shorter in z, never longer.
        assert!(e.semi_axes[1] < 0.1 + 1e-9, "{e:?}");
        let front = shell.sector_of(&Point3::new(0.0, 0.1, 0.5));
        let back = shell.sector_of(&Point3::new(0.0, 0.1, -0.5));
        assert!(shell.sectors[front].is_none());
        let [lo, hi] = shell.sectors[back].unwrap();
        assert!(lo < 0.02 && hi > 0.28, "{lo} {hi}");
    }

    #[test]
    fn rib_strips_leave_gaps_and_face_outward() {
        let group = BoneGroup {
            bone: "rib_cage",
            sectors: 16,
            strips: 4,
            fill: 0.5,
        };
        let shell = ShellParams::fit(&group, &open_cylinder()).unwrap();
        let (v, t) = shell.mesh();
        assert!(!t.is_empty());
        assert!(t.iter().flatten().all(|&i| (i as usize) < v.len()));
        for tri in &t {
            let [a, b, c] = tri.map(|i| v[i as usize]);
            let n = (b - a).cross(&(c - a));
            let e = shell.ellipse_at(a.y);
            let out = nalgebra::Vector3::new(a.x - e.centre[0], 0.0, a.z - e.centre[1]);
            assert!(n.dot(&out) > 0.0, "inward triangle {tri:?}");
        }
        // Mid-pitch between strips 0 and 1 (y = 0.3 / 4 = 0.075 at the back) is a gap.
        let gap = v.iter().filter(|p| (p.y - 0.075).abs() < 0.01).count();
        assert_eq!(gap, 0);
    }

    #[test]
    fn too_few_points_is_a_typed_error() {
        let group = BONE_GROUPS[0];
        assert!(matches!(
            ShellParams::fit(&group, &[Point3::origin(); 3]),
            Err(AriError::Training { .. })
        ));
    }
}
