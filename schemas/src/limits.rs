//! Size and range limits that `validate()` enforces. They bound memory per message and
//! reject values no real patient or robot produces.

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
