//! `same probe (--observation obs.json | --skin MESH [--units m|mm]) --organ ORGAN
//! [--targets centroid,porta_hepatis,...] [--k 3] [--method same|keypoint-baseline] [--json]`:
//! body fit, ARI and ATI offline. Prints the candidates in the input's frame (`world`) and
//! metres, best first, each with q, n, r, the pose, s_align, s_skel and the score.

use std::process::ExitCode;

use same_edge::ati::{Ati, AtiConfig, AtiInput, AtiRequest};
use same_schemas::{
    AccessRoute, Candidate, Pose, SearchRegion, TargetFlags, TargetInit, TaskType, Vec3, ViewPlane,
};
use serde::Serialize;

use super::anatomy::{BodyInput, instantiate};
use super::report::ReportHeader;

/// How the probe is initialized.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// ATI: candidates around the forward projection, ranked by `s_align · s_skel`.
    Same,
    /// The keypoint baseline: an interpolation of the body keypoints, probe along the
    /// surface normal (liver and kidneys).
    KeypointBaseline,
}

/// Options of `same probe`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub input: BodyInput,
    /// The target organ (an organ key).
    #[arg(long)]
    pub organ: same_schemas::OrganKey,
    /// Targets (location keys, comma-separated; `centroid` is `whole`). Default: the centroid
    /// and every landmark ARI carries for the organ.
    #[arg(long, value_delimiter = ',')]
    pub targets: Vec<String>,
    /// Candidates kept per target.
    #[arg(long, default_value_t = 3)]
    pub k: usize,
    #[arg(long, value_enum, default_value_t = Method::Same)]
    pub method: Method,
    /// The task type, snake_case (`localization`, `fast_exam`, ...).
    #[arg(long, default_value = "localization", value_parser = parse_task)]
    pub task: TaskType,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

fn parse_task(s: &str) -> Result<TaskType, String> {
    TaskType::ALL
        .into_iter()
        .find(|t| t.as_str() == s)
        .ok_or_else(|| format!("unknown task `{s}`"))
}

/// One candidate as printed.
#[derive(Debug, Serialize)]
struct CandidateReport {
    rank: u32,
    /// The skin contact, metres.
    q: Vec3,
    /// Outward unit normal at `q`.
    n: Vec3,
    /// Unit ray from `q` toward the target.
    r: Vec3,
    /// The probe TCP at `q` (+z into the patient, +x toward the marker), `world`.
    pose: Pose,
    #[serde(skip_serializing_if = "Option::is_none")]
    pose_robot_base: Option<Pose>,
    tilt_rad: f64,
    s_align: f64,
    s_skel: f64,
    score: f64,
    access: AccessRoute,
    view: ViewPlane,
}

impl From<&Candidate> for CandidateReport {
    fn from(c: &Candidate) -> Self {
        CandidateReport {
            rank: c.rank,
            q: c.contact,
            n: c.normal,
            r: c.ray,
            pose: c.pose,
            pose_robot_base: c.pose_robot_base,
            tilt_rad: c.tilt_rad,
            s_align: c.s_align,
            s_skel: c.s_skel,
            score: c.score,
            access: c.access,
            view: c.view,
        }
    }
}

#[derive(Debug, Serialize)]
struct TargetReport {
    location: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    requested: Option<String>,
    p_tar: Vec3,
    flags: TargetFlags,
    candidates: Vec<CandidateReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    search_region: Option<SearchRegion>,
}

impl From<&TargetInit> for TargetReport {
    fn from(t: &TargetInit) -> Self {
        TargetReport {
            location: t.location.as_str().to_owned(),
            requested: t.requested.clone(),
            p_tar: t.p_tar,
            flags: t.flags,
            candidates: t.candidates.iter().map(CandidateReport::from).collect(),
            search_region: t.search_region.clone(),
        }
    }
}

#[derive(Debug, Serialize)]
struct Report {
    #[serde(flatten)]
    header: ReportHeader,
    organ: same_schemas::OrganKey,
    task: TaskType,
    method: Method,
    bones: usize,
    targets: Vec<TargetReport>,
}

/// Runs `same probe`.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let config = AtiConfig::default().with_k_cand(args.k)?;
    let body = instantiate(&args.input)?;
    let input = AtiInput::from_anatomy(&body.anatomy, &body.skin)?;
    let targets: Vec<TargetInit> = match args.method {
        Method::Same => {
            let rois = if args.targets.is_empty() {
                let organ = body
                    .anatomy
                    .organs
                    .iter()
                    .find(|o| o.organ == args.organ)
                    .ok_or_else(|| {
                        anyhow::anyhow!("organ `{}` is not in the prior", args.organ.as_str())
                    })?;
                organ
                    .landmarks
                    .iter()
                    .map(|l| l.location.as_str().to_owned())
                    .collect()
            } else {
                args.targets.clone()
            };
            let request = AtiRequest {
                organ: args.organ,
                task: args.task,
                rois,
            };
            let envelope = body.anatomy.envelope.clone();
            Ati::new(config)
                .initialize(&input, &request, envelope)?
                .targets
        }
        Method::KeypointBaseline => {
            anyhow::ensure!(
                args.targets.iter().all(|t| t == "whole" || t == "centroid"),
                "the keypoint baseline estimates the organ centroid only"
            );
            let model = body.prior.keypoint_baseline(args.organ).ok_or_else(|| {
                anyhow::anyhow!(
                    "the keypoint baseline has no model for `{}` (it has liver and kidneys)",
                    args.organ.as_str()
                )
            })?;
            vec![model.initialize(&input, &body.skeleton, args.task, &config)]
        }
    };
    let report = Report {
        header: ReportHeader::of(&body),
        organ: args.organ,
        task: args.task,
        method: args.method,
        bones: body.anatomy.bones.len(),
        targets: targets.iter().map(TargetReport::from).collect(),
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "probe {} ({:?}; {})",
            args.organ.as_str(),
            args.method,
            report.header.context()
        );
        for t in &report.targets {
            println!(
                "  {} p_tar [{:+.3} {:+.3} {:+.3}]{}",
                t.location,
                t.p_tar[0],
                t.p_tar[1],
                t.p_tar[2],
                if t.flags.no_access { "  no access" } else { "" }
            );
            for c in &t.candidates {
                println!(
                    "    #{} q [{:+.3} {:+.3} {:+.3}] s_align {:.3} s_skel {:.3} score {:.3} {:?}/{:?}",
                    c.rank, c.q[0], c.q[1], c.q[2], c.s_align, c.s_skel, c.score, c.access, c.view
                );
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
