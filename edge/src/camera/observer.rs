//! The camera front end's one entry point: a received [`CameraFrame`] to a
//! [`BodyObservation`] in `camera`.

use std::path::Path;
use std::time::Instant;

use same_schemas::{
    AssetKind, AssetRef, BodyObservation, CameraFrame, Envelope, Frame, Intrinsics,
    ObservationSource, SCHEMA_VERSION, SkinSurface, StageLatency,
};

use super::blazepose::{self, BlazePose, Pose};
use super::image::RgbImage;
use super::rgbd::{DepthImage, LiftOptions, SurfaceOptions, lift, surface};
use super::{CameraError, frame};
use crate::synth::PinholeCamera;

/// Version of the BlazePose models (the wheel they come from).
pub const MODEL_VERSION: &str = "mediapipe-0.10.21";
/// Folder of the models in the models directory.
pub const MODEL_DIR_NAME: &str = "blazepose";

/// Options of the observer.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ObserveOptions {
    pub surface: SurfaceOptions,
    pub lift: LiftOptions,
}

/// BlazePose plus the RGB-D stages. Load once, observe every frame; `observe` takes `&self`
/// and is deterministic (same frame, same models: bit-identical content).
#[derive(Debug)]
pub struct Observer {
    blazepose: BlazePose,
    assets: Vec<AssetRef>,
    options: ObserveOptions,
}

fn sha256_file(path: &Path) -> Result<String, CameraError> {
    same_schemas::digest::sha256_file(path).map_err(|e| CameraError::File {
        path: path.display().to_string(),
        reason: e.to_string(),
    })
}

impl Observer {
    /// Loads the BlazePose models from `dir` (`<models>/blazepose`, see [`MODEL_DIR_NAME`])
    /// with the default options.
    pub fn load(dir: &Path) -> Result<Self, CameraError> {
        let blazepose = BlazePose::load(dir)?;
        let mut assets = Vec::new();
        for file in [blazepose::DETECTOR_FILE, blazepose::LANDMARK_FILE] {
            assets.push(AssetRef {
                kind: AssetKind::Model,
                name: format!("{MODEL_DIR_NAME}/{file}"),
                version: MODEL_VERSION.into(),
                sha256: sha256_file(&dir.join(file))?,
            });
        }
        Ok(Observer {
            blazepose,
            assets,
            options: ObserveOptions::default(),
        })
    }

    /// The same observer with other options.
    pub fn with_options(mut self, options: ObserveOptions) -> Self {
        self.options = options;
        self
    }

    /// The models.
    pub fn blazepose(&self) -> &BlazePose {
        &self.blazepose
    }

    /// The models as envelope assets.
    pub fn assets(&self) -> &[AssetRef] {
        &self.assets
    }

    /// The observation of a received frame. `envelope` gives the route and producer (as
    /// [`crate::synth::SyntheticFrame::to_observation`]); the frame's id becomes its parent
    /// and `camera_message`, the models its assets, and the stage times (`blazepose`,
    /// `rgbd`) its latencies. Source `synthetic` for a synthetic frame, else `camera`.
    pub fn observe(
        &self,
        frame: &CameraFrame,
        envelope: Envelope,
    ) -> Result<BodyObservation, CameraError> {
        let (rgb, depth) = frame::images(frame)?;
        let mut obs =
            self.observe_images(&rgb, &depth, &frame.intrinsics, frame.synthetic, envelope)?;
        obs.camera_message = Some(frame.envelope.message_id.clone());
        obs.envelope.parents.push(frame.envelope.message_id.clone());
        Ok(obs)
    }

    /// The observation of registered colour and depth images with their intrinsics.
    pub fn observe_images(
        &self,
        rgb: &RgbImage,
        depth: &DepthImage,
        intrinsics: &Intrinsics,
        synthetic: bool,
        mut envelope: Envelope,
    ) -> Result<BodyObservation, CameraError> {
        frame::check_sizes(rgb, depth, intrinsics)?;
        let t0 = Instant::now();
        let pose = self.blazepose.estimate(rgb)?.ok_or_else(|| {
            CameraError::NoPerson(" (BlazePose's detector and landmark model)".into())
        })?;
        envelope.latencies.push(StageLatency {
            stage: "blazepose".into(),
            duration_ns: t0.elapsed().as_nanos() as u64,
        });
        self.observe_pose(&pose, depth, intrinsics, synthetic, envelope)
    }

    /// The RGB-D stage alone: `pose` (found in the colour image registered to `depth`)
    /// lifted with depth, and the skin surface.
    pub fn observe_pose(
        &self,
        pose: &Pose,
        depth: &DepthImage,
        intrinsics: &Intrinsics,
        synthetic: bool,
        mut envelope: Envelope,
    ) -> Result<BodyObservation, CameraError> {
        let camera =
            PinholeCamera::new(*intrinsics).map_err(|e| CameraError::Intrinsics(e.to_string()))?;
        if (depth.width(), depth.height()) != (camera.width(), camera.height())
            || (pose.mask.width, pose.mask.height) != (camera.width(), camera.height())
        {
            return Err(CameraError::SizeMismatch(format!(
                "depth {}x{}, mask {}x{}, intrinsics {}x{}",
                depth.width(),
                depth.height(),
                pose.mask.width,
                pose.mask.height,
                camera.width(),
                camera.height()
            )));
        }
        let t1 = Instant::now();
        let (keypoints_2d, keypoints_3d) = lift::lift(pose, depth, &camera, &self.options.lift)?;
        let z = surface::person_depth(depth, &pose.mask, &self.options.surface);
        let cloud = surface::back_project(&camera, &z);
        let mesh =
            surface::grid_mesh(&cloud, depth.width(), depth.height(), &self.options.surface)?;
        envelope.assets.extend(self.assets.iter().cloned());
        envelope.latencies.push(StageLatency {
            stage: "rgbd".into(),
            duration_ns: t1.elapsed().as_nanos() as u64,
        });
        Ok(BodyObservation {
            schema_version: SCHEMA_VERSION,
            envelope,
            frame: Frame::Camera,
            source: if synthetic {
                ObservationSource::Synthetic
            } else {
                ObservationSource::Camera
            },
            camera_message: None,
            image_size: Some([intrinsics.width, intrinsics.height]),
            keypoints_2d,
            keypoints_3d,
            skin: Some(SkinSurface::Mesh { mesh }),
            synthetic,
        })
    }
}
