//! The edge agent's camera input, wired and nothing more: SAMe `CameraFrame` messages, and a
//! ROS 2 RGB-D camera's topics as `zenoh-bridge-ros2dds` maps them to keys, become body
//! observations through `same_edge::camera`.
//!
//! A ROS 2 camera streams at its own rate and knows nothing of sessions. The agent keeps only
//! the latest synchronised colour, depth and camera-info triple of its bed
//! ([`RosCameraAssembler`], cheap), and turns it into a `CameraFrame` on a session's key when
//! that session has a target and no observation. The frame is published, so it is recorded,
//! and it comes back through the agent's own camera subscriber like any other frame: one
//! path from frame to observation.

use std::path::Path;
use std::sync::Arc;

use same_edge::camera::Observer;
use same_schemas::cdr::{self, CameraInfo, CdrError, Image};
use same_schemas::ros_camera::{self, RosCameraError};
use same_schemas::{BodyObservation, CameraFrame, Envelope, ErrorCause, ErrorReport, Producer};
use serde::Deserialize;

/// The Zenoh keys of a ROS 2 camera's topics, as `zenoh-bridge-ros2dds` maps them: the ROS
/// topic without its leading `/`, under the bridge's namespace if it has one. For a
/// RealSense driver: `camera/color/image_raw`, `camera/aligned_depth_to_color/image_raw`,
/// `camera/color/camera_info`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RosCameraKeys {
    /// `sensor_msgs/msg/Image`, colour (`rgb8`, `bgr8` or `mono8`).
    pub color: String,
    /// `sensor_msgs/msg/Image`, depth registered to the colour image (`16UC1` mm or `32FC1` m).
    pub depth: String,
    /// `sensor_msgs/msg/CameraInfo` of the colour camera.
    pub info: String,
    /// The largest difference between the colour and depth stamps of one frame, seconds.
    #[serde(default = "default_max_skew_s")]
    pub max_skew_s: f64,
    /// True for a simulated camera (Gazebo, Isaac Sim): its frames and everything computed
    /// from them are labelled synthetic.
    #[serde(default)]
    pub synthetic: bool,
}

fn default_max_skew_s() -> f64 {
    0.02
}

/// Which topic a sample came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RosPart {
    Color,
    Depth,
    Info,
}

impl RosCameraKeys {
    /// The topic that `key` carries, if it is one of these.
    pub fn part(&self, key: &str) -> Option<RosPart> {
        if key == self.color {
            Some(RosPart::Color)
        } else if key == self.depth {
            Some(RosPart::Depth)
        } else if key == self.info {
            Some(RosPart::Info)
        } else {
            None
        }
    }
}

/// The latest colour image, depth image and camera info of a ROS camera.
#[derive(Debug)]
pub struct RosCameraAssembler {
    keys: RosCameraKeys,
    color: Option<Image>,
    depth: Option<Image>,
    info: Option<CameraInfo>,
}

impl RosCameraAssembler {
    pub fn new(keys: RosCameraKeys) -> Self {
        Self {
            keys,
            color: None,
            depth: None,
            info: None,
        }
    }

    /// The keys listened to.
    pub fn keys(&self) -> &RosCameraKeys {
        &self.keys
    }

    /// Takes one CDR sample of `part`; a sample that does not decode is refused and changes
    /// nothing.
    pub fn take(&mut self, part: RosPart, bytes: &[u8]) -> Result<(), CdrError> {
        match part {
            RosPart::Color => self.color = Some(cdr::decode(bytes)?),
            RosPart::Depth => self.depth = Some(cdr::decode(bytes)?),
            RosPart::Info => self.info = Some(cdr::decode(bytes)?),
        }
        Ok(())
    }

    /// The capture time of the latest synchronised pair (the colour stamp), nanoseconds since
    /// the Unix epoch; `None` until colour, depth and info have arrived with stamps within
    /// the skew limit.
    pub fn latest_ns(&self) -> Option<u64> {
        let (color, depth, _) = self.triple()?;
        let (c, d) = (color.header.stamp.to_ns(), depth.header.stamp.to_ns());
        let skew_ns = (self.keys.max_skew_s * 1e9).max(0.0) as u64;
        (c.abs_diff(d) <= skew_ns).then_some(c)
    }

    /// The latest synchronised frame, in `envelope`.
    pub fn frame(&self, envelope: Envelope) -> Option<Result<CameraFrame, RosCameraError>> {
        self.latest_ns()?;
        let (color, depth, info) = self.triple()?;
        Some(ros_camera::camera_frame(
            envelope,
            color,
            depth,
            info,
            self.keys.synthetic,
        ))
    }

    fn triple(&self) -> Option<(&Image, &Image, &CameraInfo)> {
        Some((
            self.color.as_ref()?,
            self.depth.as_ref()?,
            self.info.as_ref()?,
        ))
    }
}

/// The camera front end of an edge agent: the BlazePose observer, when its models are there.
#[derive(Debug, Clone, Default)]
pub struct CameraFront {
    observer: Option<Arc<Observer>>,
}

impl CameraFront {
    /// The front end with the BlazePose models of `models_dir` (`<models>/blazepose`), or
    /// without a camera model when they have not been fetched: frames are then refused with
    /// an error that says so. A model that is there but does not load is an error.
    pub fn load(models_dir: &Path) -> anyhow::Result<Self> {
        let dir = models_dir.join(same_edge::camera::MODEL_DIR_NAME);
        if !dir.exists() {
            tracing::warn!(
                dir = %dir.display(),
                "no BlazePose models: camera frames will be refused (run `same models fetch`)"
            );
            return Ok(Self::default());
        }
        let observer = Observer::load(&dir)
            .map_err(|e| anyhow::anyhow!("loading BlazePose from {}: {e}", dir.display()))?;
        Ok(Self {
            observer: Some(Arc::new(observer)),
        })
    }

    /// The observation of `frame`, on the frame's route, stamped by `producer`; or the
    /// `ErrorReport` about the frame that says why there is none.
    pub async fn observe(
        &self,
        producer: &Producer,
        frame: CameraFrame,
    ) -> Result<BodyObservation, Box<ErrorReport>> {
        let input_envelope = frame.envelope.clone();
        let refuse = |cause, text: String| {
            Box::new(
                ErrorReport::answering(&input_envelope, producer.clone(), cause, text)
                    .in_stage("camera"),
            )
        };
        let Some(observer) = self.observer.clone() else {
            return Err(refuse(
                ErrorCause::MissingInput,
                "this edge agent has no camera model (BlazePose): run `same models fetch` and \
                 restart it"
                    .into(),
            ));
        };
        let envelope = Envelope::new(frame.envelope.route.clone(), producer.clone());
        let observed =
            tokio::task::spawn_blocking(move || observer.observe(&frame, envelope)).await;
        match observed {
            Ok(Ok(observation)) => Ok(observation),
            Ok(Err(e)) => Err(refuse(ErrorCause::Stage, e.to_string())),
            Err(e) => Err(refuse(ErrorCause::Internal, format!("camera stage: {e}"))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use same_schemas::cdr::{Header, Time};

    fn keys() -> RosCameraKeys {
        RosCameraKeys {
            color: "camera/color/image_raw".into(),
            depth: "camera/aligned_depth_to_color/image_raw".into(),
            info: "camera/color/camera_info".into(),
            max_skew_s: default_max_skew_s(),
            synthetic: false,
        }
    }

    fn image(encoding: &str, bpp: u32, stamp_ns: u64) -> Vec<u8> {
        cdr::encode(&Image {
            header: Header {
                stamp: Time::from_ns(stamp_ns),
                frame_id: "camera_color_optical_frame".into(),
            },
            width: 4,
            height: 2,
            encoding: encoding.into(),
            is_bigendian: 0,
            step: 4 * bpp,
            data: vec![1; (8 * bpp) as usize],
        })
        .expect("encode")
    }

    fn info() -> Vec<u8> {
        cdr::encode(&CameraInfo {
            width: 4,
            height: 2,
            k: [300.0, 0.0, 2.0, 0.0, 300.0, 1.0, 0.0, 0.0, 1.0],
            ..CameraInfo::default()
        })
        .expect("encode")
    }

    #[test]
    fn a_frame_needs_all_three_topics_within_the_skew() {
        let k = keys();
        let mut a = RosCameraAssembler::new(k.clone());
        let t = 1_700_000_000_000_000_000;
        a.take(k.part(&k.color).expect("colour key"), &image("rgb8", 3, t))
            .expect("colour");
        a.take(RosPart::Depth, &image("16UC1", 2, t + 50_000_000))
            .expect("depth");
        assert_eq!(a.latest_ns(), None, "no camera info yet");
        a.take(RosPart::Info, &info()).expect("info");
        assert_eq!(a.latest_ns(), None, "50 ms apart: not one frame");
        a.take(RosPart::Depth, &image("16UC1", 2, t + 5_000_000))
            .expect("depth");
        assert_eq!(a.latest_ns(), Some(t));
        let envelope = Envelope::new(
            same_schemas::examples::route(),
            same_schemas::examples::producer(),
        );
        let frame = a.frame(envelope).expect("a frame").expect("valid");
        assert_eq!(frame.capture_time_ns, t);
        assert!(!frame.synthetic);
    }

    #[test]
    fn a_bad_sample_is_refused_and_keeps_the_last_good_one() {
        let mut a = RosCameraAssembler::new(keys());
        let t = 1_700_000_000_000_000_000;
        a.take(RosPart::Color, &image("rgb8", 3, t))
            .expect("colour");
        a.take(RosPart::Depth, &image("16UC1", 2, t))
            .expect("depth");
        a.take(RosPart::Info, &info()).expect("info");
        assert!(a.take(RosPart::Color, &[0, 1, 0, 0, 9]).is_err());
        assert_eq!(a.latest_ns(), Some(t));
        assert_eq!(keys().part("camera/other"), None);
    }
}
