//! The patient's skin from depth: the person's depth pixels (segmentation mask, eroded),
//! small holes filled, edge-aware smoothing, back-projection to an organized cloud in
//! `camera`, a grid mesh that skips depth discontinuities, and outward normals (toward the
//! camera).

use nalgebra::Point3;
use same_schemas::{Frame, Mesh};

use super::depth::DepthImage;
use crate::camera::CameraError;
use crate::camera::blazepose::landmarks::Mask;
use crate::mesh_io::vertex_normals;
use crate::synth::PinholeCamera;

/// How the skin surface is built.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceOptions {
    /// Person probability above which a pixel is the person.
    pub mask_threshold: f32,
    /// Pixels removed from the mask's border (the mask bleeds onto the bed at the silhouette).
    pub erode_px: usize,
    /// Holes (missing depth inside the person) up to this radius, pixels, are filled.
    pub fill_radius_px: usize,
    /// Passes of the 3 x 3 edge-aware depth mean.
    pub smoothing_passes: usize,
    /// Neighbours farther apart in depth than `max(jump_m, jump_rel · z)` are not joined
    /// (not averaged, not meshed).
    pub jump_m: f32,
    pub jump_rel: f32,
    /// Mesh every `stride`-th pixel in each direction.
    pub mesh_stride: usize,
    /// Fewest mesh vertices of a usable skin.
    pub min_vertices: usize,
}

impl Default for SurfaceOptions {
    fn default() -> Self {
        SurfaceOptions {
            mask_threshold: 0.5,
            erode_px: 2,
            fill_radius_px: 2,
            smoothing_passes: 1,
            jump_m: 0.02,
            jump_rel: 0.01,
            mesh_stride: 2,
            min_vertices: 100,
        }
    }
}

impl SurfaceOptions {
    fn jump(&self, z: f32) -> f32 {
        self.jump_m.max(self.jump_rel * z)
    }
}

/// The person's depth after masking, hole filling and smoothing: `z` metres per pixel.
pub fn person_depth(depth: &DepthImage, mask: &Mask, o: &SurfaceOptions) -> Vec<Option<f32>> {
    let (w, h) = (depth.width(), depth.height());
    let mut person: Vec<bool> = (0..w * h)
        .map(|i| mask.at(i % w, i / w) > o.mask_threshold)
        .collect();
    for _ in 0..o.erode_px {
        let prev = person.clone();
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                if prev[i] {
                    let edge = u == 0
                        || v == 0
                        || u + 1 == w
                        || v + 1 == h
                        || !prev[i - 1]
                        || !prev[i + 1]
                        || !prev[i - w]
                        || !prev[i + w];
                    person[i] = !edge;
                }
            }
        }
    }
    let mut z: Vec<Option<f32>> = (0..w * h)
        .map(|i| if person[i] { depth.values()[i] } else { None })
        .collect();
    // Fill holes: a missing person pixel takes the median of its valid neighbours, growing
    // one pixel a pass, when at least 3 of its 8 neighbours have depth.
    for _ in 0..o.fill_radius_px {
        let prev = z.clone();
        for v in 1..h.saturating_sub(1) {
            for u in 1..w.saturating_sub(1) {
                let i = v * w + u;
                if !person[i] || prev[i].is_some() {
                    continue;
                }
                let n: Vec<f32> = neighbours(i, w).filter_map(|j| prev[j]).collect();
                if n.len() >= 3 {
                    z[i] = same_schemas::stats::median(n.iter().map(|&d| f64::from(d)))
                        .map(|d| d as f32);
                }
            }
        }
    }
    for _ in 0..o.smoothing_passes {
        let prev = z.clone();
        for v in 1..h.saturating_sub(1) {
            for u in 1..w.saturating_sub(1) {
                let i = v * w + u;
                let Some(c) = prev[i] else { continue };
                let jump = o.jump(c);
                let (mut sum, mut n) = (c, 1.0f32);
                for j in neighbours(i, w) {
                    if let Some(d) = prev[j] {
                        if (d - c).abs() < jump {
                            sum += d;
                            n += 1.0;
                        }
                    }
                }
                z[i] = Some(sum / n);
            }
        }
    }
    z
}

fn neighbours(i: usize, w: usize) -> impl Iterator<Item = usize> {
    [
        i - w - 1,
        i - w,
        i - w + 1,
        i - 1,
        i + 1,
        i + w - 1,
        i + w,
        i + w + 1,
    ]
    .into_iter()
}

/// Back-projects `z` (row-major, the camera's size) into `camera`, metres.
pub fn back_project(camera: &PinholeCamera, z: &[Option<f32>]) -> Vec<Option<Point3<f64>>> {
    let w = camera.width();
    z.iter()
        .enumerate()
        .map(|(i, d)| d.map(|d| camera.back_project((i % w) as f64, (i / w) as f64, f64::from(d))))
        .collect()
}

/// The grid mesh of an organized cloud (every `stride`-th pixel), in `camera`: two
/// triangles per grid cell whose corners have points no farther apart in depth than the
/// jump limit, wound counter-clockwise seen from the camera, so that normals face it.
pub fn grid_mesh(
    cloud: &[Option<Point3<f64>>],
    width: usize,
    height: usize,
    o: &SurfaceOptions,
) -> Result<Mesh, CameraError> {
    let s = o.mesh_stride.max(1);
    let (gw, gh) = (width.div_ceil(s), height.div_ceil(s));
    let mut index = vec![u32::MAX; gw * gh];
    let mut vertices = Vec::new();
    for gv in 0..gh {
        for gu in 0..gw {
            if let Some(p) = cloud[(gv * s) * width + gu * s] {
                index[gv * gw + gu] = vertices.len() as u32;
                vertices.push(p);
            }
        }
    }
    let z = |k: u32| vertices[k as usize].z as f32;
    let joined = |a: u32, b: u32| (z(a) - z(b)).abs() < o.jump(z(a).min(z(b))) * s as f32;
    let mut triangles = Vec::new();
    for gv in 0..gh.saturating_sub(1) {
        for gu in 0..gw.saturating_sub(1) {
            let a = index[gv * gw + gu];
            let b = index[gv * gw + gu + 1];
            let c = index[(gv + 1) * gw + gu];
            let d = index[(gv + 1) * gw + gu + 1];
            // (a, c, b): image down then right, counter-clockwise seen from the camera.
            for t in [[a, c, b], [b, c, d]] {
                if t.iter().all(|&k| k != u32::MAX)
                    && joined(t[0], t[1])
                    && joined(t[1], t[2])
                    && joined(t[0], t[2])
                {
                    triangles.push(t);
                }
            }
        }
    }
    // Keep only the vertices that a triangle uses.
    let mut used = vec![u32::MAX; vertices.len()];
    let mut kept = Vec::new();
    for t in &mut triangles {
        for k in t.iter_mut() {
            if used[*k as usize] == u32::MAX {
                used[*k as usize] = kept.len() as u32;
                kept.push(vertices[*k as usize]);
            }
            *k = used[*k as usize];
        }
    }
    if kept.len() < o.min_vertices {
        return Err(CameraError::Skin(format!(
            "{} meshed skin points (at least {} needed): too little of the person has depth",
            kept.len(),
            o.min_vertices
        )));
    }
    let normals = vertex_normals(&kept, &triangles);
    Ok(Mesh {
        frame: Frame::Camera,
        vertices: kept
            .iter()
            .map(|p| [p.x as f32, p.y as f32, p.z as f32])
            .collect(),
        triangles,
        normals: Some(
            normals
                .iter()
                .map(|n| [n.x as f32, n.y as f32, n.z as f32])
                .collect(),
        ),
    })
}
