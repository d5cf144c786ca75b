//! `same synth --out DIR [--sex S] [--height M] [--bmi B] [--seed N] [--hard]`: one synthetic
//! RGB-D frame of the body model, for the demo and the camera front end. Synthetic.
//!
//! Writes into `DIR`: `observation.json` (`BodyObservation` in `camera`, source
//! `synthetic`), `camera_frame.json` (`CameraFrame`, raw `rgb8` and `depth16_mm`),
//! `depth.png` (16-bit millimetres, 0 = missing), `rgb.png`, `mask.png` (0 nothing, 1 bed,
//! 2 body, 3 occluder), `intrinsics.json` and `truth.json` (macros, stature, BMI and the
//! true joint heads, `camera`, metres).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use same_edge::body::BodyModel;
use same_edge::synth::{SceneOptions, Sex, Side, SubjectSpec, render, shape_subject};
use same_schemas::{BedId, Envelope, Route, SessionId, SiteId, Validate};

/// Options of `same synth`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output folder (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// `female` or `male`.
    #[arg(long, default_value = "female")]
    pub sex: Sex,
    /// Stature, metres.
    #[arg(long, default_value_t = 1.65)]
    pub height: f64,
    /// Body-mass index, kg/m².
    #[arg(long, default_value_t = 23.0)]
    pub bmi: f64,
    /// Seed of every random draw.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The hard condition: 10 mm keypoint noise, 20 % missing depth, left arm occluded.
    #[arg(long)]
    pub hard: bool,
    /// Hide this arm under an occluder (`left` or `right`).
    #[arg(long)]
    pub occlude_arm: Option<ArmSide>,
    /// Share of depth pixels to remove, overriding the condition's.
    #[arg(long)]
    pub missing_depth: Option<f64>,
}

/// A side on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ArmSide {
    Left,
    Right,
}

fn write_json(dir: &Path, name: &str, value: &impl serde::Serialize) -> anyhow::Result<()> {
    let path = dir.join(name);
    std::fs::write(&path, serde_json::to_vec_pretty(value)?)
        .with_context(|| format!("writing {}", path.display()))
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let model = BodyModel::committed()?;
    let subject = shape_subject(&model, &SubjectSpec::new(args.sex, args.height, args.bmi))?;
    let mut options = if args.hard {
        SceneOptions::hard(args.seed)
    } else {
        SceneOptions {
            seed: args.seed,
            ..SceneOptions::default()
        }
    };
    if let Some(side) = args.occlude_arm {
        options.occlude_arm = Some(match side {
            ArmSide::Left => Side::Left,
            ArmSide::Right => Side::Right,
        });
    }
    if let Some(m) = args.missing_depth {
        options.missing_depth = m;
    }
    let frame = render(&model, &subject, &options)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let route = Route {
        site: SiteId::na(),
        bed: BedId::na(),
        session: SessionId::na(),
    };
    let producer = crate::producer("same-synth");
    let camera = frame.to_camera_frame(
        Envelope::new(route.clone(), producer.clone()),
        same_schemas::now_ns(),
    );
    camera.validate().context("the synthetic camera frame")?;
    let mut observation = frame.to_observation(Envelope::new(route, producer));
    observation.camera_message = Some(camera.envelope.message_id.clone());
    observation
        .envelope
        .parents
        .push(camera.envelope.message_id.clone());
    observation
        .validate()
        .context("the synthetic observation")?;
    write_json(&args.out, "observation.json", &observation)?;
    write_json(&args.out, "camera_frame.json", &camera)?;
    write_json(&args.out, "intrinsics.json", &frame.intrinsics)?;
    let t = &frame.truth;
    write_json(
        &args.out,
        "truth.json",
        &serde_json::json!({
            "synthetic": true,
            "frame": "camera",
            "macros": t.macros,
            "effective_weight": t.effective_weight,
            "height_m": t.height_m,
            "bmi": t.bmi,
            "joints": model
                .joint_names()
                .zip(&t.joint_heads)
                .map(|(n, p)| serde_json::json!({"name": n, "head": [p.x, p.y, p.z]}))
                .collect::<Vec<_>>(),
        }),
    )?;
    frame.write_images(&args.out)?;
    println!(
        "wrote a synthetic frame to {}: {} {:.3} m, BMI {:.1}, {}x{} px, {} keypoints, {:.0} % of body pixels with depth",
        args.out.display(),
        args.sex.as_str(),
        t.height_m,
        t.bmi,
        frame.intrinsics.width,
        frame.intrinsics.height,
        frame.keypoints_3d.len(),
        frame.body_depth_coverage() * 100.0
    );
    Ok(ExitCode::SUCCESS)
}
