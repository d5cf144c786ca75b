//! `same anatomy (--observation obs.json | --skin MESH [--units m|mm]) [--organs ...] [--json]
//! [--out DIR]`: body fit, then ARI (organs and the skeleton prior) offline. Prints, per organ,
//! the centroid, the bounding-box extent, the landmarks and the uncertainty, in the input's
//! frame (`world`) and metres; `--out DIR` writes the organ and bone meshes as PLY.
//!
//! The body input ([`BodyInput`]) and the instantiation ([`instantiate`]) are shared with
//! `same probe`.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use same_edge::ari::{Options, Prior, Skeleton};
use same_edge::ati::SkinIndex;
use same_edge::body::BodyModel;
use same_edge::body::fit::{FitOptions, fit_observation, fit_skin};
use same_edge::mesh_io::{self, Units};
use same_schemas::{
    AnatomyState, BodyObservation, Envelope, Landmark, Mat3, Mesh, OrganKey, Route, SCHEMA_VERSION,
    Transform, Vec3,
};
use serde::Serialize;

use super::report::ReportHeader;

/// Where the body comes from: an observation file or a skin mesh.
#[derive(Debug, Clone, clap::Args)]
pub struct BodyInput {
    /// A `BodyObservation` JSON file (3D keypoints, optionally a skin mesh).
    #[arg(long, conflicts_with = "skin", required_unless_present = "skin")]
    pub observation: Option<PathBuf>,
    /// A closed skin mesh (GLB, OBJ, PLY, STL); its frame is `world`.
    #[arg(long)]
    pub skin: Option<PathBuf>,
    /// Length unit of the skin mesh file: `m` or `mm`.
    #[arg(long, default_value = "m", requires = "skin")]
    pub units: Units,
    /// Mark a `--skin` input as synthetic (an observation says so itself).
    #[arg(long, requires = "skin")]
    pub synthetic: bool,
}

/// Which skin ATI uses: the input's own, or the fitted body model's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SkinSource {
    /// The `--skin` mesh itself (closed and outward-wound).
    Input,
    /// The fitted body model's skin (an observation, or a `--skin` mesh ATI cannot use).
    Fitted,
}

/// A body instantiated by fit and ARI, in `world`.
#[derive(Debug)]
pub struct Instantiated {
    pub prior: Prior,
    /// The closed skin ATI works on, `world`.
    pub skin: Mesh,
    pub skin_source: SkinSource,
    /// The whitelist keypoints of the fitted rig (the keypoint baseline's input), `world`.
    pub skeleton: Skeleton,
    pub anatomy: AnatomyState,
}

fn read_observation(path: &Path) -> anyhow::Result<BodyObservation> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: not an observation", path.display()))
}

/// Fits the committed body model to `input` (an observation through the one observation fit,
/// [`fit_observation`]) and instantiates the committed prior on the fitted rig (organ meshes
/// included).
pub fn instantiate(input: &BodyInput) -> anyhow::Result<Instantiated> {
    let model = BodyModel::committed()?;
    let options = FitOptions::default();
    let (fitted, input_skin, synthetic) = match (&input.observation, &input.skin) {
        (Some(path), _) => {
            let obs = read_observation(path)?;
            let fitted = fit_observation(&model, &obs, &options)
                .with_context(|| format!("{}: invalid observation", path.display()))?;
            (fitted, None, obs.synthetic)
        }
        (None, Some(path)) => {
            let mesh = mesh_io::read_skin(path, input.units)?;
            let fitted = fit_skin(&model, &mesh, &options)?;
            (fitted, Some(mesh.to_schema()), input.synthetic)
        }
        (None, None) => anyhow::bail!("give --observation or --skin"),
    };
    let rig = fitted.posed_rig()?;
    let prior = Prior::committed()?;
    let instance = prior.instantiate_rig(&rig, Options { meshes: true })?;
    let skeleton = Skeleton::from_rig(&rig)?;
    let (skin, skin_source) = match input_skin {
        Some(mesh) if SkinIndex::new(&mesh).is_ok() => (mesh, SkinSource::Input),
        _ => (fitted.skin()?, SkinSource::Fitted),
    };
    let anatomy = AnatomyState {
        schema_version: SCHEMA_VERSION,
        envelope: Envelope::new(
            Route {
                site: same_schemas::SiteId::na(),
                bed: same_schemas::BedId::na(),
                session: same_schemas::SessionId::na(),
            },
            crate::producer("same-anatomy"),
        ),
        acs: instance.acs,
        organs: instance.organs,
        bones: instance.bones,
        synthetic,
    };
    Ok(Instantiated {
        prior,
        skin,
        skin_source,
        skeleton,
        anatomy,
    })
}

/// Options of `same anatomy`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub input: BodyInput,
    /// Organs to print (organ keys, comma-separated; default: every organ of the prior).
    #[arg(long, value_delimiter = ',')]
    pub organs: Vec<OrganKey>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Write `<organ>.ply` and `<bone>.ply` meshes (metres, `world`) into this directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// One organ as printed.
#[derive(Debug, Serialize)]
struct OrganReport {
    organ: OrganKey,
    centroid: Vec3,
    /// Axis-aligned bounding-box extent of the predicted mesh, `world` axes, metres.
    bbox_extent_m: Vec3,
    landmarks: Vec<Landmark>,
    /// `sqrt(sigma2_pos)`, ACS axes, metres.
    sigma_pos_m: Vec3,
    sigma2_pos: Vec3,
    sigma_dc: Mat3,
    log_scale: Vec3,
    sigma2_scale: Vec3,
    prior_real_subjects: u32,
    single_subject_prior: bool,
}

/// One bone group as printed.
#[derive(Debug, Serialize)]
struct BoneReport {
    bone: String,
    vertices: usize,
    triangles: usize,
    bbox_min: Vec3,
    bbox_max: Vec3,
}

#[derive(Debug, Serialize)]
struct Report {
    #[serde(flatten)]
    header: ReportHeader,
    acs: Transform,
    organs: Vec<OrganReport>,
    bones: Vec<BoneReport>,
}

fn bbox(mesh: &Mesh) -> (Vec3, Vec3) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for v in &mesh.vertices {
        for a in 0..3 {
            lo[a] = lo[a].min(f64::from(v[a]));
            hi[a] = hi[a].max(f64::from(v[a]));
        }
    }
    (lo, hi)
}

/// Writes `mesh` as binary little-endian PLY (float vertices, int faces).
fn write_ply(path: &Path, mesh: &Mesh) -> anyhow::Result<()> {
    let mut out = Vec::with_capacity(64 + mesh.vertices.len() * 12 + mesh.triangles.len() * 13);
    write!(
        out,
        "ply\nformat binary_little_endian 1.0\ncomment SAMe ARI prediction, metres, frame world\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        mesh.vertices.len(),
        mesh.triangles.len()
    )?;
    for v in &mesh.vertices {
        for c in v {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    for t in &mesh.triangles {
        out.push(3);
        for &i in t {
            let i = i32::try_from(i).context("vertex index beyond PLY's int")?;
            out.extend_from_slice(&i.to_le_bytes());
        }
    }
    std::fs::write(path, out).with_context(|| format!("{}", path.display()))
}

/// Runs `same anatomy`.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let body = instantiate(&args.input)?;
    let known: Vec<OrganKey> = body.prior.organs().collect();
    if let Some(missing) = args.organs.iter().find(|o| !known.contains(o)) {
        anyhow::bail!(
            "organ `{}` is not in the prior (it has: {})",
            missing.as_str(),
            known
                .iter()
                .map(|k| k.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let wanted = |o: &OrganKey| args.organs.is_empty() || args.organs.contains(o);
    let organs: Vec<OrganReport> = body
        .anatomy
        .organs
        .iter()
        .filter(|o| wanted(&o.organ))
        .map(|o| {
            let (lo, hi) = o.mesh.as_ref().map_or(([0.0; 3], [0.0; 3]), bbox);
            OrganReport {
                organ: o.organ,
                centroid: o.centroid,
                bbox_extent_m: std::array::from_fn(|a| hi[a] - lo[a]),
                landmarks: o.landmarks.clone(),
                sigma_pos_m: o.sigma2_pos.map(f64::sqrt),
                sigma2_pos: o.sigma2_pos,
                sigma_dc: o.sigma_dc,
                log_scale: o.log_scale,
                sigma2_scale: o.sigma2_scale,
                prior_real_subjects: o.prior_real_subjects,
                single_subject_prior: o.single_subject_prior,
            }
        })
        .collect();
    let bones: Vec<BoneReport> = body
        .anatomy
        .bones
        .iter()
        .map(|b| {
            let (bbox_min, bbox_max) = bbox(&b.mesh);
            BoneReport {
                bone: b.bone.clone(),
                vertices: b.mesh.vertices.len(),
                triangles: b.mesh.triangles.len(),
                bbox_min,
                bbox_max,
            }
        })
        .collect();
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("{}", dir.display()))?;
        for o in body.anatomy.organs.iter().filter(|o| wanted(&o.organ)) {
            if let Some(mesh) = &o.mesh {
                write_ply(&dir.join(format!("{}.ply", o.organ.as_str())), mesh)?;
            }
        }
        for b in &body.anatomy.bones {
            write_ply(&dir.join(format!("{}.ply", b.bone)), &b.mesh)?;
        }
    }
    let report = Report {
        header: ReportHeader::of(&body),
        acs: body.anatomy.acs,
        organs,
        bones,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!("anatomy ({})", report.header.context());
        for o in &report.organs {
            println!(
                "  {:<20} centroid [{:+.3} {:+.3} {:+.3}]  extent [{:.3} {:.3} {:.3}]  sigma_pos [{:.3} {:.3} {:.3}]{}",
                o.organ.as_str(),
                o.centroid[0],
                o.centroid[1],
                o.centroid[2],
                o.bbox_extent_m[0],
                o.bbox_extent_m[1],
                o.bbox_extent_m[2],
                o.sigma_pos_m[0],
                o.sigma_pos_m[1],
                o.sigma_pos_m[2],
                if o.single_subject_prior {
                    "  (single-subject prior)"
                } else {
                    ""
                }
            );
        }
        for b in &report.bones {
            println!("  bone {:<15} {} triangles", b.bone, b.triangles);
        }
    }
    Ok(ExitCode::SUCCESS)
}
