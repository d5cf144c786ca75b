//! Actionable Target Initialization (ATI): from the instantiated anatomy `z_a` and the skin to
//! the control-facing state `zeta_k` (`same_schemas::ProbeInitialization`).
//!
//! For each ROI `r` of the grounded target (organ `o`, task `tau`):
//! 1. [`targets`]: `r` to the internal point `p_tar` (centroid or landmark);
//! 2. [`seed`]: the forward projection `p_proj`, first skin hit of `p_tar + lambda e_z`
//!    (and side entries for kidneys and spleen, [`views`]);
//! 3. [`candidates`]: the local forward-facing hemispherical candidate set `Q`;
//! 4. [`scores`]: `s_align = −nᵀr`, `s_skel = min(1, d_skel / delta_skel)`,
//!    `s = s_align · s_skel`, `TopK`;
//! 5. [`pose`]: the probe pose of each kept candidate, marker set by [`views`];
//! 6. [`search_region`]: the 95% ellipse of the target uncertainty on the skin.
//!
//! [`baseline`] is the paper's keypoint baseline (keypoint interpolation, probe along the
//! surface normal) and [`eval`] the simulated evaluation behind `same eval ati`.
//!
//! Geometry runs on parry3d BVHs built once per observation ([`SkinIndex`],
//! [`SkeletonIndex`]) and shared by every target, with closed-form `f64` leaf tests
//! ([`distance`]). Frames: everything is in `world` (the
//! skin's frame) unless named otherwise; metres and radians. The same inputs give
//! bit-identical outputs.
//!
//! ```no_run
//! # fn demo(anatomy: &same_schemas::AnatomyState, skin: &same_schemas::Mesh,
//! #         spec: &same_schemas::TargetSpec, envelope: same_schemas::Envelope)
//! #         -> Result<(), same_edge::ati::AtiError> {
//! use same_edge::ati::{Ati, AtiConfig, AtiInput, AtiRequest};
//! let input = AtiInput::from_anatomy(anatomy, skin)?;
//! let zeta = Ati::new(AtiConfig::default()).initialize(&input, &AtiRequest::from_spec(spec), envelope)?;
//! # let _ = zeta; Ok(()) }
//! ```

pub mod baseline;
pub mod candidates;
pub mod config;
pub mod distance;
pub mod error;
pub mod eval;
pub mod input;
mod pipeline;
pub mod pose;
pub mod scores;
pub mod search_region;
pub mod seed;
pub mod skeleton;
pub mod skin;
pub mod targets;
pub mod views;

pub use config::AtiConfig;
pub use error::AtiError;
pub use input::{AtiInput, AtiRequest, CameraToRobotBase, OrganView};
pub use pipeline::Ati;
pub use skeleton::SkeletonIndex;
pub use skin::{SkinHit, SkinIndex};
