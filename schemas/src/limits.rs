//! Size and range limits that `validate()` enforces. They bound memory per message and
//! reject values no real patient or robot produces.

use crate::kind::MessageKind;

/// Largest absolute coordinate of any point, in metres.
pub const MAX_COORD_M: f64 = 100.0;
/// Tolerance on the norm of unit vectors and quaternions.
pub const UNIT_TOL: f64 = 1e-3;
/// Longest complaint text, in bytes.
pub const MAX_COMPLAINT_BYTES: usize = 16 * 1024;
/// Longest short text (names, reasons, excerpts), in bytes.
pub const MAX_TEXT_BYTES: usize = 4 * 1024;
/// Most vertices of one mesh.
pub const MAX_MESH_VERTICES: usize = 1_000_000;
/// Most triangles of one mesh.
pub const MAX_MESH_TRIANGLES: usize = 2_000_000;
/// Most pixels of one image (a 4K frame).
pub const MAX_IMAGE_PIXELS: usize = 3840 * 2160;
/// Most bytes of inline image data.
pub const MAX_IMAGE_BYTES: usize = 64 * 1024 * 1024;
/// Most keypoints in one observation.
pub const MAX_KEYPOINTS: usize = 128;
/// Most organs in one anatomy state.
pub const MAX_ORGANS: usize = 64;
/// Most bones in one anatomy state.
pub const MAX_BONES: usize = 128;
/// Most rig joints.
pub const MAX_JOINTS: usize = 256;
/// Most landmarks per organ.
pub const MAX_LANDMARKS: usize = 64;
/// Most targets per probe initialization.
pub const MAX_TARGETS: usize = 32;
/// Most candidates per target.
pub const MAX_CANDIDATES: usize = 64;
/// Most ranked items (organs, locations, evidence) in a grounded target.
pub const MAX_RANKED: usize = 64;
/// Most parent message ids, asset references, latencies or warnings in one list.
pub const MAX_LIST: usize = 64;

// Payload lengths. A message's JSON payload must fit its kind's limit: `codec::decode`
// refuses a longer payload before it parses a byte, and `codec::encode` refuses to produce
// one, so the limit is part of the schema and the largest valid message is at most
// [`MAX_MESSAGE_BYTES`] long. Each limit is derived from the field limits above, with the
// JSON sizes of numbers and texts bounded as below.

/// Length of `n` bytes as standard (padded) base64, as [`crate::Bytes`] serializes them.
pub const fn base64_len(n: usize) -> usize {
    n.div_ceil(3) * 4
}

/// Longest JSON text of one `f32` (`serde_json` writes the shortest round-trip form, at most
/// 9 significant digits with a sign, a point and an exponent such as `-1.2345679e-38`: 15).
pub const F32_JSON_BYTES: usize = 16;
/// Longest JSON text of one `u32` (`4294967295`).
pub const U32_JSON_BYTES: usize = 10;
/// Worst-case growth of a text escaped into JSON (a control character becomes `\u001f`).
pub const JSON_ESCAPE_FACTOR: usize = 6;

/// Budget for everything in a message that is not an image or a mesh: the envelope (at most
/// 64 parents, 64 asset references and 64 latencies) and the kind's bounded lists of bounded
/// texts and numbers, escaped. 4 MiB.
pub const MESSAGE_OVERHEAD_BYTES: usize = 4 * 1024 * 1024;

/// Longest JSON of one mesh at the vertex and triangle caps, with normals:
/// `[x,y,z],` per vertex (twice with normals) and `[i,j,k],` per triangle. About 164 MiB.
pub const MAX_MESH_JSON_BYTES: usize = 2 * MAX_MESH_VERTICES * (3 * F32_JSON_BYTES + 4)
    + MAX_MESH_TRIANGLES * (3 * U32_JSON_BYTES + 4);

/// Longest payload of the kinds made of bounded texts only (`complaint`, `command`,
/// `error`): the complaint text, escaped, and a few short texts fit in 1 MiB with the
/// envelope.
pub const MAX_TEXT_MESSAGE_BYTES: usize = 1024 * 1024;

/// Longest payload of a `CameraFrame`: a colour and a depth image, each at most
/// [`MAX_IMAGE_BYTES`] of compressed data as base64 (about 85.3 MiB each; raw images at
/// [`MAX_IMAGE_PIXELS`] are smaller), and the rest. About 174.7 MiB.
pub const MAX_CAMERA_MESSAGE_BYTES: usize =
    2 * base64_len(MAX_IMAGE_BYTES) + MESSAGE_OVERHEAD_BYTES;

/// Longest payload of the mesh-carrying kinds (`observation`, `body`, `anatomy`): the
/// meshes (or organized point cloud) of one message together within one mesh at the caps
/// ([`MAX_MESH_JSON_BYTES`]), and the rest. About 168 MiB. An anatomy state's organs and
/// bones share this budget; an organized cloud fits up to about 3.3 M points.
pub const MAX_MESH_MESSAGE_BYTES: usize = MAX_MESH_JSON_BYTES + MESSAGE_OVERHEAD_BYTES;

/// Longest JSON payload of one message of `kind`, in bytes.
pub const fn max_payload_bytes(kind: MessageKind) -> usize {
    match kind {
        MessageKind::Complaint | MessageKind::Command | MessageKind::Error => {
            MAX_TEXT_MESSAGE_BYTES
        }
        MessageKind::Target
        | MessageKind::ProbeInit
        | MessageKind::Outcome
        | MessageKind::Status => MESSAGE_OVERHEAD_BYTES,
        MessageKind::Camera => MAX_CAMERA_MESSAGE_BYTES,
        MessageKind::Observation | MessageKind::Body | MessageKind::Anatomy => {
            MAX_MESH_MESSAGE_BYTES
        }
    }
}

/// The longest valid message of any kind, in bytes: a transport (Zenoh's
/// `transport/link/rx/max_message_size`) must accept at least this much payload.
pub const MAX_MESSAGE_BYTES: usize = {
    let mut max = 0;
    let mut i = 0;
    while i < MessageKind::ALL.len() {
        let n = max_payload_bytes(MessageKind::ALL[i]);
        if n > max {
            max = n;
        }
        i += 1;
    }
    max
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_lengths_match_the_encoder() {
        use base64::Engine as _;
        for n in [0, 1, 2, 3, 4, 5, 6, 1000, 1001, 1002] {
            let encoded = base64::engine::general_purpose::STANDARD.encode(vec![0xa5_u8; n]);
            assert_eq!(encoded.len(), base64_len(n), "{n} bytes");
        }
    }

    #[test]
    fn number_bounds_hold_for_extreme_values() {
        let floats = [
            -1.234_567_9e-38_f32,
            -f32::MIN_POSITIVE,
            -99.999_99,
            -0.000_123_456_79,
            f32::MIN,
            -1.0e-45,
        ];
        for x in floats {
            let s = serde_json::to_string(&x).expect("json");
            assert!(s.len() <= F32_JSON_BYTES, "{x}: `{s}`");
        }
        assert_eq!(
            serde_json::to_string(&u32::MAX).expect("json").len(),
            U32_JSON_BYTES
        );
    }

    #[test]
    fn the_camera_frame_is_the_largest_message_and_holds_two_64_mib_images() {
        // The figure: one 64 MiB compressed image is about 85.3 MiB of base64.
        assert_eq!(base64_len(MAX_IMAGE_BYTES), 89_478_488);
        assert_eq!(MAX_MESSAGE_BYTES, MAX_CAMERA_MESSAGE_BYTES);
        assert!(MAX_MESSAGE_BYTES > 2 * base64_len(MAX_IMAGE_BYTES));
        for kind in MessageKind::ALL {
            assert!(max_payload_bytes(kind) <= MAX_MESSAGE_BYTES, "{kind}");
        }
    }
}
