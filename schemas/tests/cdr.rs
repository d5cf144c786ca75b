//! ROS 2 CDR round trips, with the encapsulation header and known byte layouts.

use same_schemas::cdr::{
    self, CameraInfo, CdrError, Header, Image, Point, Pose, PoseArray, Quaternion, Time,
};

fn header() -> Header {
    Header {
        stamp: Time {
            sec: 1_765_000_000,
            nanosec: 42,
        },
        frame_id: "robot_base".into(),
    }
}

#[test]
fn pose_array_round_trips_with_header() {
    let msg = PoseArray {
        header: header(),
        poses: vec![
            Pose {
                position: Point {
                    x: 0.1,
                    y: -0.2,
                    z: 0.3,
                },
                orientation: Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: 0.0,
                    w: 1.0,
                },
            },
            Pose {
                position: Point {
                    x: 1.0,
                    y: 2.0,
                    z: 3.0,
                },
                orientation: Quaternion {
                    x: 1.0,
                    y: 0.0,
                    z: 0.0,
                    w: 0.0,
                },
            },
        ],
    };
    let bytes = cdr::encode(&msg).expect("encodes");
    assert_eq!(
        &bytes[..4],
        &[0x00, 0x01, 0x00, 0x00],
        "CDR_LE encapsulation"
    );
    // stamp (8) + frame_id: u32 length 11 incl. NUL + "robot_base\0" (11) + pad to 4 (1)
    assert_eq!(
        u32::from_le_bytes(bytes[12..16].try_into().expect("4 bytes")),
        11
    );
    assert_eq!(&bytes[16..27], b"robot_base\0");
    // Sequence length 2 at body offset 24; the doubles are 8-aligned from body offset 32.
    assert_eq!(
        u32::from_le_bytes(bytes[28..32].try_into().expect("4 bytes")),
        2
    );
    assert_eq!(
        f64::from_le_bytes(bytes[36..44].try_into().expect("8 bytes")),
        0.1
    );
    assert_eq!(bytes.len(), 4 + 32 + 2 * 7 * 8);
    assert_eq!(cdr::decode::<PoseArray>(&bytes).expect("decodes"), msg);
}

#[test]
fn image_round_trips_and_checks_its_size() {
    let img = Image {
        header: header(),
        height: 2,
        width: 3,
        encoding: "16UC1".into(),
        is_bigendian: 0,
        step: 6,
        data: (0..12).collect(),
    };
    let bytes = cdr::encode(&img).expect("encodes");
    assert_eq!(cdr::decode::<Image>(&bytes).expect("decodes"), img);

    let bad = Image {
        data: vec![0; 5],
        ..img
    };
    assert!(matches!(
        cdr::encode(&bad),
        Err(CdrError::Invalid { field: "data", .. })
    ));
}

#[test]
fn camera_info_round_trips() {
    let info = CameraInfo {
        header: header(),
        height: 480,
        width: 640,
        distortion_model: "plumb_bob".into(),
        d: vec![0.1, -0.05, 0.0, 0.0, 0.0],
        k: [600.0, 0.0, 320.0, 0.0, 600.0, 240.0, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [
            600.0, 0.0, 320.0, 0.0, 0.0, 600.0, 240.0, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
        binning_x: 0,
        binning_y: 0,
        roi: Default::default(),
    };
    let bytes = cdr::encode(&info).expect("encodes");
    let back = cdr::decode::<CameraInfo>(&bytes).expect("decodes");
    assert_eq!(back, info);
    let k = back.intrinsics();
    assert_eq!((k.fx, k.cy, k.width), (600.0, 240.0, 640));
}

#[test]
fn bad_headers_are_typed_errors() {
    assert_eq!(
        cdr::decode::<PoseArray>(&[0, 1]),
        Err(CdrError::TooShort(2))
    );
    assert_eq!(
        cdr::decode::<PoseArray>(&[0, 7, 0, 0, 0, 0, 0, 0]),
        Err(CdrError::Encapsulation(0, 7))
    );
    let mut bytes = cdr::encode(&PoseArray::default()).expect("encodes");
    bytes.extend_from_slice(&[0; 8]);
    assert!(matches!(
        cdr::decode::<PoseArray>(&bytes),
        Err(CdrError::Trailing { .. })
    ));
}

#[test]
fn time_converts_nanoseconds() {
    let t = Time::from_ns(1_765_000_000_123_456_789);
    assert_eq!((t.sec, t.nanosec), (1_765_000_000, 123_456_789));
    assert_eq!(t.to_ns(), 1_765_000_000_123_456_789);
}
