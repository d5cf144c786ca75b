//! The fit's residuals: keypoints, bidirectional point-to-plane skin terms and priors.
//!
//! `E = Σ_m λ_j3d w_m ρ(‖J_m − p_m‖) + λ_surf (E_m2s + E_s2m) + λ_β Σ (β − ½)² + λ_θ Σ ‖ω_j‖²`
//! with the Huber loss `ρ` applied by iteratively reweighted least squares: the weights and
//! the closest-point correspondences are refreshed between LM solves
//! ([`Objective::update_correspondences`]) and fixed within one.
//!
//! * `E_m2s`: mean over a stride-subsample of model skin vertices `v_i` of
//!   `ρ(n_i · (v_i − c_i))`, `c_i` the closest point on the observed skin and `n_i` the
//!   observed face normal there;
//! * `E_s2m`: mean over a stride-subsample of observed vertices `o_k` of
//!   `ρ(n_k · (p_k − o_k))`, `p_k` the closest point on the posed model skin, kept as fixed
//!   barycentric coordinates of its model triangle, `n_k` that triangle's normal.
//!
//! Correspondences farther than [`FitOptions::max_correspondence_m`] are dropped. Under a
//! [`FitOptions::field_of_view`], `E_m2s` keeps only the model vertices inside it whose
//! closest observed point is off its caps, and `E_s2m` samples only observed vertices off
//! the caps ([`field_of_view`](super::field_of_view)).

use nalgebra::{DVector, Point3, Vector3};
use parry3d::query::PointQueryWithLocation;

use super::landmarks::ModelPoint;
use super::lm::Residuals;
use super::params::Layout;
use super::{FitError, FitOptions};
use crate::body::{BodyModel, ShapedBody};
use crate::convert;
use crate::mesh_io::{TriMesh, vertex_normals};

/// An observed keypoint with its model point and weight `λ_j3d · confidence`.
#[derive(Debug, Clone)]
pub(super) struct KeypointTerm {
    pub point: ModelPoint,
    pub observed: Point3<f64>,
    pub weight: f64,
    /// The observation is a point of the visible skin seen from
    /// [`FitOptions::camera_centre`] (measured depth), not the model point itself.
    pub surface: bool,
}

/// The observed skin and its query structure.
pub(super) struct ObservedSkin<'s> {
    pub mesh: &'s TriMesh,
    pub parry: parry3d::shape::TriMesh,
    /// Observed vertices sampled for `E_s2m`.
    pub samples: Vec<u32>,
}

impl std::fmt::Debug for ObservedSkin<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ObservedSkin")
            .field("vertices", &self.mesh.vertices().len())
            .field("samples", &self.samples.len())
            .finish()
    }
}

#[derive(Debug, Clone, Copy)]
struct M2s {
    /// Slot in `Objective::vertices`.
    slot: usize,
    target: Point3<f64>,
    normal: Vector3<f64>,
    weight: f64,
}

#[derive(Debug, Clone, Copy)]
struct S2m {
    slots: [usize; 3],
    bary: [f64; 3],
    target: Point3<f64>,
    normal: Vector3<f64>,
    weight: f64,
}

/// The residual function of one LM solve.
pub(super) struct Objective<'m, 's> {
    model: &'m BodyModel,
    layout: Layout,
    options: FitOptions,
    keypoints: Vec<KeypointTerm>,
    /// IRLS weight of each keypoint.
    keypoint_robust: Vec<f64>,
    /// Per keypoint, the model point minus its predicted observation: zero, or for a
    /// surface keypoint the stretch of the camera ray from the model's skin to the model
    /// point. Fixed within one LM solve.
    keypoint_offset: Vec<Vector3<f64>>,
    skin: Option<&'s ObservedSkin<'s>>,
    /// Model vertices sampled for `E_m2s`.
    model_samples: Vec<u32>,
    /// Skin vertices skinned at each evaluation: keypoint and correspondence vertices.
    vertices: Vec<u32>,
    m2s: Vec<M2s>,
    s2m: Vec<S2m>,
    /// The shapes of the last [`SHAPE_CACHE`] distinct macros and soft-tissue offsets
    /// evaluated, most recent first: a forward-difference Jacobian perturbs each free macro
    /// in turn and then returns to the base point, which must still be there.
    cache: Vec<(same_schemas::MacroParameters, f64, ShapedBody<'m>)>,
    skinned: Vec<Point3<f64>>,
    /// The posed model skin as a query structure: built once, then refitted to each new
    /// pose (same triangles), which is several times cheaper than a rebuild.
    posed_mesh: Option<parry3d::shape::TriMesh>,
}

impl std::fmt::Debug for Objective<'_, '_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Objective")
            .field("keypoints", &self.keypoints.len())
            .field("m2s", &self.m2s.len())
            .field("s2m", &self.s2m.len())
            .finish()
    }
}

/// Huber IRLS weight of a residual of magnitude `r` with threshold `delta`.
fn huber(r: f64, delta: f64) -> f64 {
    if r <= delta { 1.0 } else { delta / r }
}

impl<'m, 's> Objective<'m, 's> {
    pub fn new(
        model: &'m BodyModel,
        layout: Layout,
        options: FitOptions,
        keypoints: Vec<KeypointTerm>,
        skin: Option<&'s ObservedSkin<'s>>,
    ) -> Self {
        let stride = options.model_stride.max(1);
        let model_samples = (0..model.skin_vertex_count() as u32)
            .step_by(stride)
            .collect();
        let mut objective = Objective {
            model,
            layout,
            options,
            keypoint_robust: vec![1.0; keypoints.len()],
            keypoint_offset: vec![Vector3::zeros(); keypoints.len()],
            keypoints,
            skin,
            model_samples,
            vertices: Vec::new(),
            m2s: Vec::new(),
            s2m: Vec::new(),
            cache: Vec::new(),
            skinned: Vec::new(),
            posed_mesh: None,
        };
        objective.vertices = objective.keypoint_vertices();
        objective
    }

    /// Hands this stage's posed-skin query structure to the next stage (same model, same
    /// triangles), so that it is refitted rather than rebuilt.
    pub fn pass_posed_mesh(&mut self, next: &mut Objective<'m, '_>) {
        next.posed_mesh = self.posed_mesh.take();
    }

    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    pub fn has_skin(&self) -> bool {
        self.skin.is_some()
    }

    fn keypoint_vertices(&self) -> Vec<u32> {
        self.keypoints
            .iter()
            .filter_map(|k| match k.point {
                ModelPoint::Vertex(v) => Some(v),
                _ => None,
            })
            .collect()
    }

    fn slot(&mut self, v: u32) -> usize {
        match self.vertices.iter().position(|&u| u == v) {
            Some(s) => s,
            None => {
                self.vertices.push(v);
                self.vertices.len() - 1
            }
        }
    }

    /// The shape of `macros` with the soft-tissue offset `inflation` (metres), from the
    /// cache when it holds them.
    fn shaped(
        &mut self,
        macros: &same_schemas::MacroParameters,
        inflation: f64,
    ) -> Result<&ShapedBody<'m>, FitError> {
        match self
            .cache
            .iter()
            .position(|(m, d, _)| m == macros && *d == inflation)
        {
            Some(i) => self.cache[..=i].rotate_right(1),
            None => {
                let shaped = inflate(self.model.shape(macros)?, inflation)?;
                self.cache.truncate(SHAPE_CACHE - 1);
                self.cache.insert(0, (*macros, inflation, shaped));
            }
        }
        self.cache
            .first()
            .map(|(_, _, s)| s)
            .ok_or(FitError::Diverged)
    }

    /// Refreshes the closest points and the robust weights at `x`; returns the RMS keypoint
    /// distance and the RMS bidirectional skin distance there, metres.
    pub fn update_correspondences(
        &mut self,
        x: &DVector<f64>,
    ) -> Result<(Option<f64>, Option<f64>), FitError> {
        let macros = self.layout.macros(x);
        let pose = self.layout.pose(x);
        let inflation = self.layout.inflation(x);
        let shaped = self.shaped(&macros, inflation)?.clone();
        let posed = shaped.pose(&pose)?;
        let heads: Vec<Point3<f64>> = posed
            .joint_transforms()
            .iter()
            .map(|g| Point3::from(*g.translation()))
            .collect();
        let model_point = |p: ModelPoint| match p {
            ModelPoint::Joint(j) => heads[j],
            ModelPoint::Midpoint(a, b) => nalgebra::center(&heads[a], &heads[b]),
            ModelPoint::Vertex(v) => posed.skin()[v as usize],
        };
        let triangles = self.model.skin_triangles();
        let camera = self.options.camera_centre;
        let needs_mesh =
            self.skin.is_some() || (camera.is_some() && self.keypoints.iter().any(|k| k.surface));
        let model_mesh = if needs_mesh {
            let vertices: Vec<_> = posed.skin().iter().map(convert::point_to_parry).collect();
            match self.posed_mesh.take() {
                Some(mut mesh) => {
                    mesh.set_vertices(&vertices);
                    Some(mesh)
                }
                None => Some(
                    parry3d::shape::TriMesh::new(vertices, triangles.to_vec()).map_err(|e| {
                        FitError::Body(crate::body::BodyError::Rig(format!("posed skin: {e}")))
                    })?,
                ),
            }
        } else {
            None
        };
        let mut kp_sq = 0.0;
        for ((k, robust), offset) in self
            .keypoints
            .iter()
            .zip(&mut self.keypoint_robust)
            .zip(&mut self.keypoint_offset)
        {
            let point = model_point(k.point);
            *offset = match (camera, &model_mesh) {
                (Some(c), Some(mesh)) if k.surface => surface_offset(mesh, &c, &point),
                _ => Vector3::zeros(),
            };
            let d = (point - *offset - k.observed).norm();
            kp_sq += d * d;
            *robust = huber(d, self.options.keypoint_huber_m);
        }
        let keypoint_rmse =
            (!self.keypoints.is_empty()).then(|| (kp_sq / self.keypoints.len() as f64).sqrt());

        self.vertices = self.keypoint_vertices();
        self.m2s.clear();
        self.s2m.clear();
        let Some(skin) = self.skin else {
            self.posed_mesh = model_mesh;
            return Ok((keypoint_rmse, None));
        };
        let Some(model_mesh) = model_mesh else {
            return Ok((keypoint_rmse, None));
        };
        // Seen by one camera: model vertices facing it, with their normals.
        let facing = camera.map(|c| (c, vertex_normals(posed.skin(), triangles)));
        let max_d = self.options.max_correspondence_m;
        let delta = self.options.surface_huber_m;
        let mut sq = 0.0;
        let mut count = 0usize;
        // Model to scan.
        let mut m2s = Vec::new();
        let fov = self.options.field_of_view.as_ref();
        for &v in &self.model_samples {
            let p = posed.skin()[v as usize];
            // A partial field of view: only model vertices inside it, off its caps.
            if fov.is_some_and(|f| !f.interior(&p)) {
                continue;
            }
            let (proj, (tri, _)) = skin
                .parry
                .project_local_point_and_get_location(convert::point_to_parry(&p), false);
            let target = convert::point_from_parry(proj.point);
            if fov.is_some_and(|f| !f.interior(&target)) {
                continue;
            }
            let d = (p - target).norm();
            sq += d * d;
            count += 1;
            if d > max_d {
                continue;
            }
            let t = skin.mesh.triangles()[tri as usize];
            let [a, b, c] = t.map(|i| skin.mesh.vertices()[i as usize]);
            let Some(normal) = (b - a).cross(&(c - a)).try_normalize(f64::MIN_POSITIVE) else {
                continue;
            };
            if let Some((centre, normals)) = &facing
                && !visible_pair(centre, &p, &normals[v as usize], &target, &normal)
            {
                continue;
            }
            m2s.push((v, target, normal, huber(d, delta)));
        }
        // Scan to model.
        let mut s2m = Vec::new();
        for &o in &skin.samples {
            let q = skin.mesh.vertices()[o as usize];
            let (proj, (tri, location)) =
                model_mesh.project_local_point_and_get_location(convert::point_to_parry(&q), false);
            let p = convert::point_from_parry(proj.point);
            let d = (p - q).norm();
            sq += d * d;
            count += 1;
            if d > max_d {
                continue;
            }
            let Some(bary) = location.barycentric_coordinates() else {
                continue;
            };
            let t = triangles[tri as usize];
            let [a, b, c] = t.map(|i| posed.skin()[i as usize]);
            let Some(normal) = (b - a).cross(&(c - a)).try_normalize(f64::MIN_POSITIVE) else {
                continue;
            };
            s2m.push((t, bary.map(f64::from), q, normal, huber(d, delta)));
        }
        self.posed_mesh = Some(model_mesh);
        let skin_rmse = (count > 0).then(|| (sq / count as f64).sqrt());
        let w_m2s = self.options.surface_weight / m2s.len().max(1) as f64;
        let w_s2m = self.options.surface_weight / s2m.len().max(1) as f64;
        for (v, target, normal, robust) in m2s {
            let slot = self.slot(v);
            self.m2s.push(M2s {
                slot,
                target,
                normal,
                weight: w_m2s * robust,
            });
        }
        for (t, bary, target, normal, robust) in s2m {
            let slots = t.map(|v| self.slot(v));
            self.s2m.push(S2m {
                slots,
                bary,
                target,
                normal,
                weight: w_s2m * robust,
            });
        }
        Ok((keypoint_rmse, skin_rmse))
    }
}

/// Distinct shapes kept by [`Objective::shaped`]: the base point, one per free macro
/// (four by default, the soft-tissue offset a fifth) and the trial step.
const SHAPE_CACHE: usize = 7;

/// The soft-tissue offset that costs as much prior as a macro parameter 1 from ½, metres.
const INFLATION_SCALE_M: f64 = 0.02;

/// `shaped` with every rest skin vertex moved by `inflation` metres along its rest normal.
pub(super) fn inflate<'m>(
    shaped: ShapedBody<'m>,
    inflation: f64,
) -> Result<ShapedBody<'m>, FitError> {
    if inflation == 0.0 {
        return Ok(shaped);
    }
    let normals = vertex_normals(shaped.skin(), shaped.model().skin_triangles());
    let offsets: Vec<Vector3<f64>> = normals.iter().map(|n| n * inflation).collect();
    Ok(shaped.displaced(&offsets)?)
}

/// Least cosine between a model vertex normal and the scan normal of its correspondence,
/// for an observation seen by one camera.
const MIN_NORMAL_AGREEMENT: f64 = 0.5;
/// Least share of a correspondence's offset along the scan normal (beyond 5 mm): pairs
/// whose closest scan point lies on the scan's border, sideways, are dropped.
const MIN_NORMAL_OFFSET: f64 = 0.7;

/// Whether a model-to-scan pair is usable for a scan seen from `camera`: the model vertex
/// faces the camera, its normal agrees with the scan's, and the scan point is not a
/// border point beside it.
fn visible_pair(
    camera: &Point3<f64>,
    model: &Point3<f64>,
    model_normal: &Vector3<f64>,
    target: &Point3<f64>,
    scan_normal: &Vector3<f64>,
) -> bool {
    let offset = model - target;
    let d = offset.norm();
    model_normal.dot(&(camera - model)) > 0.0
        && model_normal.dot(scan_normal) > MIN_NORMAL_AGREEMENT
        && (d < 0.005 || scan_normal.dot(&offset).abs() > MIN_NORMAL_OFFSET * d)
}

/// The model point minus the point where the ray from `camera` to it first meets the posed
/// model skin `mesh` (zero when the ray meets nothing before the point).
fn surface_offset(
    mesh: &parry3d::shape::TriMesh,
    camera: &Point3<f64>,
    point: &Point3<f64>,
) -> Vector3<f64> {
    use parry3d::query::RayCast;
    let to_point = point - camera;
    let length = to_point.norm();
    let Some(dir) = to_point.try_normalize(f64::MIN_POSITIVE) else {
        return Vector3::zeros();
    };
    let ray = parry3d::query::Ray::new(convert::point_to_parry(camera), convert::to_parry(&dir));
    match mesh.cast_local_ray(&ray, length as f32, false) {
        Some(t) => dir * (length - f64::from(t)).max(0.0),
        None => Vector3::zeros(),
    }
}

impl Residuals for Objective<'_, '_> {
    fn residuals(&mut self, x: &DVector<f64>) -> Result<DVector<f64>, FitError> {
        let macros = self.layout.macros(x);
        let pose = self.layout.pose(x);
        let mut skinned = std::mem::take(&mut self.skinned);
        let vertices = std::mem::take(&mut self.vertices);
        let inflation = self.layout.inflation(x);
        let shaped = self.shaped(&macros, inflation)?;
        let global = shaped.forward_kinematics(&pose)?;
        shaped.skin_vertices_into(&global, &vertices, &mut skinned)?;
        let head = |j: usize| Point3::from(*global[j].translation());
        let slot_of = |v: u32| vertices.iter().position(|&u| u == v).unwrap_or(0);
        let mut r = Vec::with_capacity(
            3 * self.keypoints.len() + self.m2s.len() + self.s2m.len() + x.len(),
        );
        for ((k, robust), offset) in self
            .keypoints
            .iter()
            .zip(&self.keypoint_robust)
            .zip(&self.keypoint_offset)
        {
            let p = match k.point {
                ModelPoint::Joint(j) => head(j),
                ModelPoint::Midpoint(a, b) => nalgebra::center(&head(a), &head(b)),
                ModelPoint::Vertex(v) => skinned[slot_of(v)],
            } - *offset;
            let s = (k.weight * robust).sqrt();
            r.extend((p - k.observed).iter().map(|d| s * d));
        }
        for m in &self.m2s {
            r.push(m.weight.sqrt() * m.normal.dot(&(skinned[m.slot] - m.target)));
        }
        for s in &self.s2m {
            let p = s
                .slots
                .iter()
                .zip(s.bary)
                .map(|(&i, b)| skinned[i].coords * b)
                .sum::<Vector3<f64>>();
            r.push(s.weight.sqrt() * s.normal.dot(&(p - s.target.coords)));
        }
        let beta = self.options.shape_prior.sqrt();
        for i in 0..self.layout.macros.len() {
            r.push(beta * (x[i] - 0.5));
        }
        let theta = self.options.pose_prior.sqrt();
        for i in self.layout.joint_offset()..self.layout.joint_end() {
            r.push(theta * x[i]);
        }
        if self.layout.inflation {
            r.push(beta * inflation / INFLATION_SCALE_M);
        }
        self.skinned = skinned;
        self.vertices = vertices;
        Ok(DVector::from_vec(r))
    }
}
