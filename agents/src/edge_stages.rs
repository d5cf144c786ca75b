//! The edge agent's stages, wired in order and nothing more: an observation is fitted by the
//! body model, ARI instantiates the anatomy on the fitted rig, and ATI turns the grounded
//! target into probe initialization poses. Geometry lives in `same-edge`.

use std::time::Instant;

use same_edge::ari::{Options as AriOptions, Prior};
use same_edge::ati::{Ati, AtiInput, AtiRequest};
use same_edge::body::BodyModel;
use same_edge::body::fit::{FitOptions, fit_keypoints};
use same_schemas::{
    AnatomyState, AssetKind, AssetRef, BodyObservation, BodyState, Envelope, GroundedTarget,
    ProbeInitialization, SCHEMA_VERSION, StageLatency,
};

use crate::runtime::Bus;

/// Why a stage refused its input.
#[derive(Debug, thiserror::Error)]
pub enum StageError {
    #[error("body fit: {0}")]
    Fit(#[from] same_edge::body::fit::FitError),
    #[error("ARI: {0}")]
    Ari(#[from] same_edge::ari::AriError),
    #[error("ATI: {0}")]
    Ati(#[from] same_edge::ati::AtiError),
}

impl StageError {
    /// The stage that failed, as named in `ErrorReport.stage`.
    pub fn stage(&self) -> &'static str {
        match self {
            StageError::Fit(_) => "body.fit",
            StageError::Ari(_) => "ari",
            StageError::Ati(_) => "ati",
        }
    }
}

/// What the edge computes for one (observation, target) pair.
#[derive(Debug, Clone)]
pub struct EdgeOutputs {
    pub body: BodyState,
    pub anatomy: AnatomyState,
    pub probe: ProbeInitialization,
}

/// The loaded edge stages: the committed body model and prior, and ATI's configuration.
#[derive(Debug)]
pub struct EdgeStages {
    model: BodyModel,
    prior: Prior,
    ati: Ati,
    assets: Vec<AssetRef>,
}

fn manifest_asset(kind: AssetKind, manifest: &str) -> anyhow::Result<AssetRef> {
    let v: serde_json::Value = serde_json::from_str(manifest)?;
    let field = |k: &str| {
        v.get(k).and_then(|x| {
            x.as_str()
                .map(str::to_owned)
                .or_else(|| Some(x.to_string()))
        })
    };
    Ok(AssetRef {
        kind,
        name: field("name").ok_or_else(|| anyhow::anyhow!("asset manifest without a name"))?,
        version: field("format_version").unwrap_or_else(|| "1".into()),
        sha256: field("sha256")
            .ok_or_else(|| anyhow::anyhow!("asset manifest without a sha256"))?,
    })
}

impl EdgeStages {
    /// The stages with the committed assets.
    pub fn committed() -> anyhow::Result<Self> {
        let assets = vec![
            manifest_asset(
                AssetKind::BodyModel,
                include_str!("../../edge/assets/body_model_v1.manifest.json"),
            )?,
            manifest_asset(
                AssetKind::Prior,
                same_edge::ari::instantiate::PRIOR_V1_MANIFEST,
            )?,
        ];
        Ok(Self {
            model: BodyModel::committed()?,
            prior: Prior::v1()?,
            ati: Ati::default(),
            assets,
        })
    }

    /// The assets every output is computed with.
    pub fn assets(&self) -> &[AssetRef] {
        &self.assets
    }

    /// Runs fit, ARI and ATI. Envelopes name both inputs as parents and carry stage latencies.
    pub fn run(
        &self,
        bus: &Bus,
        observation: &BodyObservation,
        target: &GroundedTarget,
    ) -> Result<EdgeOutputs, StageError> {
        let route = target.envelope.route.clone();
        let parents = [
            observation.envelope.message_id.clone(),
            target.envelope.message_id.clone(),
        ];
        let envelope = |latencies: Vec<StageLatency>| -> Envelope {
            let mut e = bus
                .envelope(route.clone(), parents.clone())
                .with_assets(self.assets.iter().cloned());
            e.latencies = latencies;
            e
        };
        let timed = |stage: &str, t: Instant| StageLatency {
            stage: stage.to_owned(),
            duration_ns: u64::try_from(t.elapsed().as_nanos()).unwrap_or(u64::MAX),
        };

        let t = Instant::now();
        let fitted = fit_keypoints(
            &self.model,
            &observation.keypoints_3d,
            &FitOptions::default(),
        )?;
        let skin = fitted.skin()?;
        let posed_rig = fitted.posed_rig()?;
        let fit_latency = timed("body.fit", t);
        let body = BodyState {
            schema_version: SCHEMA_VERSION,
            envelope: envelope(vec![fit_latency.clone()]),
            observation_message: Some(observation.envelope.message_id.clone()),
            macros: fitted.macros(),
            rest_rig: fitted.rest_rig(),
            posed_rig: posed_rig.clone(),
            skin: skin.clone(),
            acs: fitted.acs()?,
            fit: fitted.quality(),
            synthetic: observation.synthetic,
        };

        let t = Instant::now();
        let (acs, organs) = self
            .prior
            .instantiate_rig(&posed_rig, AriOptions { meshes: true })?;
        let ari_latency = timed("ari", t);
        let anatomy = AnatomyState {
            schema_version: SCHEMA_VERSION,
            envelope: envelope(vec![fit_latency.clone(), ari_latency.clone()]),
            acs,
            organs,
            bones: Vec::new(),
            synthetic: observation.synthetic,
        };

        let t = Instant::now();
        let input = AtiInput::from_anatomy(&anatomy, &skin)?;
        let mut probe = self.ati.initialize(
            &input,
            &AtiRequest::from_spec(&target.primary),
            envelope(Vec::new()),
        )?;
        probe.envelope.latencies = vec![fit_latency, ari_latency, timed("ati", t)];
        Ok(EdgeOutputs {
            body,
            anatomy,
            probe,
        })
    }
}
