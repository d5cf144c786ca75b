//! SAMe recordings: every session recorded to MCAP for audit and the posterior-update loop,
//! readable in Foxglove or Lichtblick with no plugin.
//!
//! # What a recording holds
//! - **Channels.** One per (key expression, message kind): topic = the Zenoh key
//!   (`same/v1/<site>/<bed>/<session>/<kind>`), message encoding `json`, schema
//!   `same.<TypeName>` in `jsonschema` encoding. Payloads are kept exactly as received.
//!   Payloads that did not decode (bad key, malformed JSON, invalid content) go to a
//!   schema-less `json` channel of their key with channel metadata `same.undecoded = true`,
//!   so bad inputs are on record too. Visualisation channels carry `foxglove.SceneUpdate`
//!   ([`scene::SCENE_TOPIC`]) and `foxglove.FrameTransform` ([`scene::TRANSFORM_TOPIC`]).
//! - **Times.** Each message has its MCAP `publish_time` (the envelope's `publish_time_ns`)
//!   and `log_time` (receive time, or the Zenoh timestamp), both ns since the Unix epoch.
//! - **Metadata** ([`metadata`]): `same.recording` (SAMe version, host, schema version), one
//!   `same.asset` per asset (kind, name, version, SHA-256) and `same.config`.
//! - **Attachments** ([`attachment`]): the configuration file (`config/<name>`) and small
//!   assets keyed by content hash (`assets/<sha256>/<name>`).
//! - **Layout.** zstd chunks written whole, message indexes, a summary with statistics and
//!   chunk, attachment and metadata indexes. A file cut off by a crash keeps every completed
//!   chunk; [`recover::recover`] turns it into a valid file.
//!
//! - **Files** ([`rotate`]): one open file per session, so interleaved sessions each get
//!   their own; rotated past a size limit, finished when the session goes idle.
//! - **Integrity** ([`hashchain`], [`signing`], [`integrity`]): a SHA-256 hash chain over
//!   every record, checkpointed and finally signed with the recorder's Ed25519 key; files
//!   of a session chain to each other. [`integrity::verify`] checks the MCAP CRCs and the
//!   chain.
//! - **Chains** ([`chain`]): complaint -> target -> probe initialization -> outcome, followed
//!   through message ids, for `same inspect` and `same export`.
//!
//! # Retention
//! Recordings carry pseudonymous ids only (site, bed, session, message and agent ids are
//! random or pseudonymous; no schema carries a patient name or other direct identifier). The
//! key that links a session id to a patient lives outside SAMe; deleting it, or the
//! recording, ends the link. Camera frames inside `camera` messages are images of the patient
//! and must be retained under the site's policy for clinical images. What to keep for how
//! long: `docs/recordings.md`.
//!
//! # Determinism
//! The same calls with the same inputs give bit-identical files: single-threaded compression,
//! ordered maps throughout, and no clock read inside the library (every time is passed in).

pub mod attachment;
pub mod bounds;
pub mod chain;
pub mod channel;
pub mod compare;
pub mod foxglove;
pub mod hashchain;
pub mod integrity;
pub mod metadata;
pub mod reader;
pub mod recover;
pub mod replay;
pub mod rotate;
pub mod scene;
pub mod session_chain;
pub mod signing;
pub mod writer;

pub use attachment::AttachmentRole;
pub use channel::ChannelKind;
pub use compare::{Comparison, Difference, Tolerance, compare_content, compare_values};
pub use metadata::{MetadataError, RecordingMetadata};
pub use reader::{
    MessageStream, ReadError, ReadOptions, RecordedAttachment, RecordedMessage, RecordingReader,
    Summary,
};
pub use recover::{RecoverError, RecoverReport, recover, recover_file, recover_stream};
pub use replay::{Replay, ReplayItem, ReplayOptions, ReplayRate, ReplaySelection};
pub use rotate::{ConfigAttachment, RotatingWriter, RotationPolicy};
pub use scene::{SceneMessage, SceneOptions, SceneRecorder, anatomy_scene, body_frame};
pub use signing::{KeyError, PublicKey, RecorderKey};
pub use writer::{
    Received, RecordingWriter, Signing, Undecoded, WriteError, WriteStats, WriterOptions,
};
