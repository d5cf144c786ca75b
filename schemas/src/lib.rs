//! SAMe message types, key expressions, validation, JSON Schema and ROS 2 CDR interop.
//!
//! Every message of the system is a serde type with a `schema_version`, an [`Envelope`], a
//! generated JSON Schema and a [`Validate::validate`] method. Decoding ([`codec::decode`])
//! never panics: an invalid payload becomes a [`DecodeError`] naming the field.
//!
//! Conventions (see `docs/conventions.md`): metres, nanoseconds since the Unix epoch,
//! radians; frames `camera`, `world`, `body` (ACS: +x left, +y superior, +z anterior) and
//! `robot_base`; quaternions `(x, y, z, w)`.

pub mod bytes;
pub mod cdr;
pub mod codec;
pub mod digest;
pub mod envelope;
pub mod error;
pub mod examples;
pub mod geometry;
pub mod ids;
pub mod keys;
pub mod kind;
pub mod limits;
pub mod local;
pub mod message;
pub mod messages;
pub mod ros_camera;
pub mod schema;
pub mod stats;
pub mod validate;
pub mod vocab;

pub use bytes::Bytes;
pub use envelope::{AssetKind, AssetRef, Envelope, Producer, Route, StageLatency, now_ns};
pub use error::{DecodeError, KeyError, ValidationError, Violation};
pub use geometry::{BlobRef, Frame, FramedPose, Mat3, Mesh, Pose, Quaternion, Transform, Vec3};
pub use ids::{AgentId, BedId, ComplaintId, MessageId, SessionId, SiteId};
pub use keys::{KeyFilter, MessageKey, Namespace};
pub use kind::MessageKind;
pub use message::{AnyMessage, Decoded, Message, SCHEMA_VERSION, decode_for_key};
pub use messages::*;
pub use validate::Validate;
pub use vocab::{LabelSource, LocationKey, OrganKey};
