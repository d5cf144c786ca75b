//! The edge agent's camera input over real Zenoh sessions on loopback, with the fetched
//! BlazePose models and a **synthetic** RGB-D frame rendered from the body model:
//! - a `CameraFrame` message on a session's key becomes that session's observation (published,
//!   so recorded), which the session's target then uses;
//! - a ROS 2 camera's `sensor_msgs/Image` (colour, depth) and `CameraInfo`, as CDR on the keys
//!   `zenoh-bridge-ros2dds` gives them, become a `CameraFrame` on the key of the session whose
//!   target needs an observation, and then its observation.

mod support;

use std::sync::Arc;
use std::time::Duration;

use same_agents::edge_agent::{EdgeAgent, EdgeConfig};
use same_agents::edge_camera::{CameraFront, RosCameraKeys};
use same_agents::edge_stages::EdgeStages;
use same_agents::runtime::{Bus, Mode, TypedSubscriber};
use same_edge::body::BodyModel;
use same_edge::synth::{SceneOptions, Sex, SubjectSpec, render, shape_subject};
use same_schemas::cdr::{self, CameraInfo, Header, Image, Time};
use same_schemas::{
    AgentId, AnyMessage, CameraFrame, ImageData, KeyFilter, MessageId, ObservationSource, Route,
    SessionId, examples, now_ns,
};
use support::{endpoint, free_port, open};

const ROS: &str = "same/ros/site_c/bed_1/camera";

fn models_root() -> Option<std::path::PathBuf> {
    use same_schemas::local::{FETCH_MODELS, models_dir, require};
    let root = models_dir();
    require(
        root.join("blazepose/pose_landmark_full.tflite"),
        FETCH_MODELS,
    )?;
    Some(root)
}

fn route(session: &str) -> Route {
    Route {
        site: "site-c".parse().expect("id"),
        bed: "bed-1".parse().expect("id"),
        session: session.parse().expect("id"),
    }
}

/// The example target, re-addressed to `route`, stamped now, and aimed at the right kidney
/// (an organ of the committed prior) as a whole.
fn target(bus: &Bus, route: &Route) -> AnyMessage {
    let mut t = examples::all(route)
        .into_iter()
        .find_map(|m| match m {
            AnyMessage::Target(t) => Some(t),
            _ => None,
        })
        .expect("a target example");
    t.envelope = bus.envelope(route.clone(), []);
    t.primary.organ = "kidney_right".parse().expect("organ key");
    t.primary.locations = vec![same_schemas::RankedLocation {
        location: same_schemas::LocationKey::WHOLE,
        score: 1.0,
    }];
    t.secondary.clear();
    AnyMessage::Target(t)
}

/// Waits for the first message of `session` that `pick` accepts.
async fn first<T>(
    sub: &TypedSubscriber<AnyMessage>,
    session: &SessionId,
    mut pick: impl FnMut(AnyMessage) -> Option<T>,
) -> T {
    let wait = async {
        loop {
            let r = sub.recv().await.expect("subscriber open");
            if &r.key.session == session
                && let Some(t) = pick(r.message)
            {
                return t;
            }
        }
    };
    tokio::time::timeout(Duration::from_secs(120), wait)
        .await
        .expect("in time")
}

/// The edge's answer to a session's target, computed from the camera observation: a probe
/// initialization, or the error report of a stage (then the test fails with its text).
fn answer(m: AnyMessage) -> Option<Result<same_schemas::ProbeInitialization, String>> {
    match m {
        AnyMessage::ProbeInit(p) => Some(Ok(*p)),
        AnyMessage::Error(e) => {
            assert_ne!(e.stage.as_deref(), Some("camera"), "{}", e.text);
            assert!(
                e.message_id.is_some(),
                "the report names the refused target"
            );
            Some(Err(format!("{:?}: {}", e.stage, e.text)))
        }
        _ => None,
    }
}

fn image(frame: &ImageData, encoding: &str, stamp_ns: u64) -> Image {
    let ImageData::Raw {
        width,
        height,
        data,
        encoding: e,
    } = frame
    else {
        panic!("the renderer writes raw images")
    };
    Image {
        header: Header {
            stamp: Time::from_ns(stamp_ns),
            frame_id: "camera_color_optical_frame".into(),
        },
        width: *width,
        height: *height,
        encoding: encoding.into(),
        is_bigendian: 0,
        step: width * e.bytes_per_pixel() as u32,
        data: data.0.clone(),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn camera_frames_and_ros_camera_topics_become_observations() {
    let Some(models) = models_root() else { return };
    let port = free_port();
    let edge_bus = open(Mode::Peer, &[], &[endpoint(port)]).await;
    let bus = open(Mode::Peer, &[endpoint(port)], &[]).await;
    let keys = RosCameraKeys {
        color: format!("{ROS}/color/image_raw"),
        depth: format!("{ROS}/aligned_depth_to_color/image_raw"),
        info: format!("{ROS}/color/camera_info"),
        max_skew_s: 0.02,
        // The test's camera is the body-model renderer: synthetic.
        synthetic: true,
    };
    let agent = EdgeAgent::new(
        edge_bus,
        Arc::new(EdgeStages::committed().expect("stages")),
        "site-c".parse().expect("id"),
        "bed-1".parse().expect("id"),
        AgentId::new("edge-c-1").expect("id"),
        EdgeConfig::default(),
    )
    .await
    .expect("edge agent")
    .with_camera(
        CameraFront::load(&models).expect("camera"),
        Some(keys.clone()),
    );
    let support::InProcess {
        stop: stop_tx,
        task: edge,
    } = support::run_edge(agent).await;
    let seen = bus
        .subscribe::<AnyMessage>(&KeyFilter::all())
        .await
        .expect("subscribe");
    tokio::time::sleep(Duration::from_millis(500)).await;

    // Synthetic: the body model under the ceiling camera.
    let model = BodyModel::committed().expect("body model");
    let subject =
        shape_subject(&model, &SubjectSpec::new(Sex::Female, 1.62, 22.0)).expect("subject");
    let rendered = render(&model, &subject, &SceneOptions::default()).expect("render");

    // 1. A CameraFrame message.
    let r = route("s-frame");
    let frame: CameraFrame = rendered.to_camera_frame(bus.envelope(r.clone(), []), now_ns());
    bus.publish(&frame).await.expect("publish frame");
    let observation = first(&seen, &r.session, |m| match m {
        AnyMessage::Observation(o) => Some(o),
        _ => None,
    })
    .await;
    assert_eq!(
        observation.camera_message,
        Some(frame.envelope.message_id.clone())
    );
    assert!(
        observation
            .envelope
            .parents
            .contains(&frame.envelope.message_id)
    );
    assert_eq!(observation.source, ObservationSource::Synthetic);
    assert!(observation.synthetic);
    assert!(
        observation.keypoints_3d.len() >= 20,
        "BlazePose landmarks lifted"
    );
    assert!(observation.skin.is_some(), "a skin surface");
    let AnyMessage::Target(t) = target(&bus, &r) else {
        unreachable!()
    };
    bus.publish(t.as_ref()).await.expect("publish target");
    let probe = first(&seen, &r.session, answer)
        .await
        .expect("the camera-frame session gets a probe initialization");
    assert!(
        probe
            .envelope
            .parents
            .contains(&observation.envelope.message_id)
    );
    assert!(probe.synthetic, "computed from a synthetic frame");
    assert!(
        probe.targets.iter().any(|t| !t.candidates.is_empty()),
        "candidates on the observed skin"
    );

    // 2. A ROS 2 camera: colour, registered depth and info as CDR on the bridge's keys.
    let stamp = now_ns();
    let color = image(&frame.rgb, "rgb8", stamp);
    let depth = image(&frame.depth, "16UC1", stamp + 3_000_000);
    let k = &frame.intrinsics;
    let info = CameraInfo {
        width: k.width,
        height: k.height,
        k: [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
        ..CameraInfo::default()
    };
    let session = bus.session();
    session
        .put(&keys.info, cdr::encode(&info).expect("cdr"))
        .await
        .expect("put info");
    session
        .put(&keys.depth, cdr::encode(&depth).expect("cdr"))
        .await
        .expect("put depth");
    session
        .put(&keys.color, cdr::encode(&color).expect("cdr"))
        .await
        .expect("put colour");
    tokio::time::sleep(Duration::from_millis(500)).await;
    let r = route("s-ros");
    let AnyMessage::Target(t) = target(&bus, &r) else {
        unreachable!()
    };
    bus.publish(t.as_ref()).await.expect("publish target");
    let ros_frame = first(&seen, &r.session, |m| match m {
        AnyMessage::Camera(f) => Some(f),
        _ => None,
    })
    .await;
    assert_eq!(ros_frame.capture_time_ns, stamp, "the colour image's stamp");
    assert!(
        ros_frame.synthetic,
        "a simulated ROS camera's frames are synthetic"
    );
    assert_eq!(ros_frame.rgb, frame.rgb, "the same pixels");
    assert_eq!(ros_frame.depth, frame.depth);
    let observation = first(&seen, &r.session, |m| match m {
        AnyMessage::Observation(o) => Some(o),
        _ => None,
    })
    .await;
    let ros_id: MessageId = ros_frame.envelope.message_id.clone();
    assert_eq!(observation.camera_message, Some(ros_id));
    assert_eq!(observation.source, ObservationSource::Synthetic);
    let probe = first(&seen, &r.session, answer)
        .await
        .expect("the ROS-camera session gets a probe initialization");
    assert!(
        probe
            .envelope
            .parents
            .contains(&observation.envelope.message_id)
    );

    let _ = stop_tx.send(());
    edge.await.expect("edge task").expect("edge agent");
}
