//! `same fit (--observation obs.json | --skin MESH [--units m|mm]) --out body.json`: the body
//! model fitted to an observation or to a bare skin mesh, written as a `BodyState`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context as _;
use same_edge::body::BodyModel;
use same_edge::body::fit::{FitOptions, FittedBody, fit_observation, fit_skin};
use same_edge::mesh_io::{self, Units};
use same_schemas::{
    AssetKind, BedId, BodyObservation, Envelope, MessageId, Route, SessionId, SiteId, StageLatency,
    Validate,
};

use crate::edge_stages::manifest_asset;

/// Options of `same fit`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A `BodyObservation` JSON file (keypoints and/or skin).
    #[arg(long, required_unless_present = "skin", conflicts_with = "skin")]
    pub observation: Option<PathBuf>,
    /// A skin mesh (GLB, OBJ, PLY, STL) in `world`, fitted without keypoints.
    #[arg(long)]
    pub skin: Option<PathBuf>,
    /// Length unit of the skin mesh's coordinates.
    #[arg(long, default_value = "m", requires = "skin")]
    pub units: Units,
    /// Where to write the `BodyState` JSON.
    #[arg(long)]
    pub out: PathBuf,
    /// Print the fit quality as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let model = BodyModel::committed()?;
    let options = FitOptions::default();
    let started = Instant::now();
    let (fitted, route, parent, synthetic): (FittedBody<'_>, Route, Option<MessageId>, bool) =
        match (&args.observation, &args.skin) {
            (Some(path), _) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("reading {}", path.display()))?;
                let observation: BodyObservation = serde_json::from_str(&text)
                    .with_context(|| format!("{}: not a BodyObservation", path.display()))?;
                let fitted = fit_observation(&model, &observation, &options)
                    .with_context(|| format!("fitting {}", path.display()))?;
                (
                    fitted,
                    observation.envelope.route.clone(),
                    Some(observation.envelope.message_id.clone()),
                    observation.synthetic,
                )
            }
            (None, Some(path)) => {
                let skin = mesh_io::read_skin(path, args.units)?;
                let fitted = fit_skin(&model, &skin, &options)
                    .with_context(|| format!("fitting {}", path.display()))?;
                (
                    fitted,
                    Route {
                        site: SiteId::na(),
                        bed: BedId::na(),
                        session: SessionId::na(),
                    },
                    None,
                    false,
                )
            }
            (None, None) => anyhow::bail!("give --observation or --skin"),
        };
    let latency = StageLatency {
        stage: "body.fit".into(),
        duration_ns: u64::try_from(started.elapsed().as_nanos()).unwrap_or(u64::MAX),
    };
    let mut envelope =
        Envelope::new(route, crate::producer("same-fit")).with_assets([manifest_asset(
            AssetKind::BodyModel,
            include_str!("../../../edge/assets/body_model_v1.manifest.json"),
        )?]);
    envelope.parents.extend(parent.clone());
    envelope.latencies.push(latency);
    let body = fitted.body_state(envelope, parent, synthetic)?;
    body.validate().context("the fitted body")?;
    std::fs::write(&args.out, serde_json::to_vec(&body)?)
        .with_context(|| format!("writing {}", args.out.display()))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&body.fit)?);
    } else {
        let q = body.fit;
        println!(
            "wrote {}: macros gender {:.3} weight {:.3} height {:.3}; keypoint rmse {} skin rmse {} ({} iterations, {:.2} s){}",
            args.out.display(),
            body.macros.gender,
            body.macros.weight,
            body.macros.height,
            q.keypoint_rmse_m
                .map_or("-".into(), |v| format!("{:.1} mm", v * 1e3)),
            q.skin_rmse_m
                .map_or("-".into(), |v| format!("{:.1} mm", v * 1e3)),
            q.iterations,
            started.elapsed().as_secs_f64(),
            if synthetic { " [synthetic]" } else { "" },
        );
    }
    Ok(ExitCode::SUCCESS)
}
