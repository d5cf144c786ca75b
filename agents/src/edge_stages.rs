//! The edge agent's stages, wired in order and nothing more: an observation is fitted by the
//! body model, ARI instantiates the anatomy on the fitted rig, and ATI turns the grounded
//! target into probe initialization poses. Geometry lives in `same-edge`.

use std::sync::Mutex;
use std::time::Instant;

use same_edge::ari::{Options as AriOptions, Prior};
use same_edge::ati::{Ati, AtiConfig, AtiInput, AtiRequest, CameraToRobotBase};
use same_edge::body::BodyModel;
use same_edge::body::fit::{FitOptions, fit_observation};
use same_schemas::{
    AnatomyState, AssetKind, AssetRef, BodyObservation, BodyState, Envelope, Frame, GroundedTarget,
    MessageId, ProbeInitialization, Producer, SCHEMA_VERSION, StageLatency, Transform,
};
use serde::Deserialize;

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

/// What one bed's configuration says about its robot (a JSON5 file, `same edge --bed-config`;
/// example in `deploy/edge/bed.json5`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BedConfig {
    /// The pose of `camera` in `robot_base` (`parent: robot_base`, `child: camera`). With it,
    /// every candidate computed from a camera observation also carries its `robot_base` pose.
    #[serde(default)]
    pub camera_to_robot_base: Option<Transform>,
    /// Distance from the flange to the probe tip along the probe axis, metres.
    #[serde(default)]
    pub tcp_offset_m: Option<f64>,
    /// Observations older than this when a target arrives are refused as stale, seconds.
    #[serde(default = "default_max_observation_age_s")]
    pub max_observation_age_s: f64,
    /// The bed camera's ROS 2 topics as `zenoh-bridge-ros2dds` maps them to keys, when a
    /// ROS 2 driver streams it.
    #[serde(default)]
    pub ros_camera: Option<crate::edge_camera::RosCameraKeys>,
}

fn default_max_observation_age_s() -> f64 {
    120.0
}

impl Default for BedConfig {
    /// No robot extrinsic, no TCP offset, observations valid for 120 s.
    fn default() -> Self {
        Self {
            camera_to_robot_base: None,
            tcp_offset_m: None,
            max_observation_age_s: default_max_observation_age_s(),
            ros_camera: None,
        }
    }
}

impl BedConfig {
    /// Reads and checks a bed configuration file.
    pub fn load(path: &std::path::Path) -> anyhow::Result<Self> {
        use anyhow::Context as _;
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading the bed config {}", path.display()))?;
        let config: Self = json5::from_str(&text)
            .with_context(|| format!("parsing the bed config {}", path.display()))?;
        anyhow::ensure!(
            config.max_observation_age_s.is_finite() && config.max_observation_age_s > 0.0,
            "{}: max_observation_age_s must be a positive number of seconds",
            path.display()
        );
        Ok(config)
    }
}

/// The loaded edge stages: the committed body model and prior, and ATI's configuration.
#[derive(Debug)]
pub struct EdgeStages {
    model: BodyModel,
    prior: Prior,
    ati: Ati,
    robot_base: Option<CameraToRobotBase>,
    assets: Vec<AssetRef>,
    /// The body state of the last observation fitted, by its message id: every target of a
    /// session reuses its observation, and the fit (a third of a second) is deterministic.
    last_fit: Mutex<Option<(MessageId, BodyState)>>,
}

pub(crate) fn manifest_asset(kind: AssetKind, manifest: &str) -> anyhow::Result<AssetRef> {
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
                same_edge::ari::instantiate::PRIOR_MANIFEST,
            )?,
        ];
        Ok(Self {
            model: BodyModel::committed()?,
            prior: Prior::committed()?,
            ati: Ati::default(),
            robot_base: None,
            assets,
            last_fit: Mutex::new(None),
        })
    }

    /// Applies a bed's robot configuration: its extrinsic and the probe's TCP offset.
    pub fn with_bed(mut self, bed: &BedConfig) -> anyhow::Result<Self> {
        if let Some(t) = &bed.camera_to_robot_base {
            self.robot_base = Some(CameraToRobotBase::from_transform(t)?);
        }
        if let Some(offset) = bed.tcp_offset_m {
            self.ati = Ati::new(AtiConfig::default().with_tcp_offset_m(offset)?);
        }
        Ok(self)
    }

    /// The assets every output is computed with.
    pub fn assets(&self) -> &[AssetRef] {
        &self.assets
    }

    /// The body state of `observation` (its envelope a placeholder), fitted once per
    /// observation message.
    fn fit(&self, observation: &BodyObservation) -> Result<BodyState, StageError> {
        let id = &observation.envelope.message_id;
        let cached = |slot: &Option<(MessageId, BodyState)>| {
            slot.as_ref()
                .filter(|(m, _)| m == id)
                .map(|(_, b)| b.clone())
        };
        if let Some(body) = cached(&self.last_fit.lock().unwrap_or_else(|p| p.into_inner())) {
            return Ok(body);
        }
        let body = fit_observation(&self.model, observation, &FitOptions::default())?.body_state(
            observation.envelope.clone(),
            Some(id.clone()),
            observation.synthetic,
        )?;
        *self.last_fit.lock().unwrap_or_else(|p| p.into_inner()) = Some((id.clone(), body.clone()));
        Ok(body)
    }

    /// Runs fit, ARI and ATI. Envelopes, stamped by `producer`, name both inputs as parents
    /// and carry stage latencies.
    pub fn run(
        &self,
        producer: &Producer,
        observation: &BodyObservation,
        target: &GroundedTarget,
    ) -> Result<EdgeOutputs, StageError> {
        let route = target.envelope.route.clone();
        let parents = [
            observation.envelope.message_id.clone(),
            target.envelope.message_id.clone(),
        ];
        let envelope = |latencies: Vec<StageLatency>| -> Envelope {
            let mut e = Envelope::new(route.clone(), producer.clone())
                .with_parents(parents.clone())
                .with_assets(self.assets.iter().cloned());
            e.latencies = latencies;
            e
        };
        let timed = |stage: &str, t: Instant| StageLatency {
            stage: stage.to_owned(),
            duration_ns: u64::try_from(t.elapsed().as_nanos()).unwrap_or(u64::MAX),
        };

        let t = Instant::now();
        let mut body = self.fit(observation)?;
        let fit_latency = timed("body.fit", t);
        body.envelope = envelope(vec![fit_latency.clone()]);
        let (skin, posed_rig) = (body.skin.clone(), body.posed_rig.clone());

        let t = Instant::now();
        let instance = self
            .prior
            .instantiate_rig(&posed_rig, AriOptions { meshes: true })?;
        let ari_latency = timed("ari", t);
        let anatomy = AnatomyState {
            schema_version: SCHEMA_VERSION,
            envelope: envelope(vec![fit_latency.clone(), ari_latency.clone()]),
            acs: instance.acs,
            organs: instance.organs,
            bones: instance.bones,
            synthetic: observation.synthetic,
        };

        let t = Instant::now();
        let mut input = AtiInput::from_anatomy(&anatomy, &skin)?;
        if let (Some(extrinsic), Frame::Camera) = (self.robot_base, observation.frame) {
            input = input.with_robot_base(extrinsic);
        }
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
