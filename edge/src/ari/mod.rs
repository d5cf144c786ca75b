//! Anatomical Representation Instantiation (ARI): a population prior of organ placement,
//! scale and orientation conditioned on the skeleton, learned offline from a cohort and
//! instantiated online for one patient (paper, Methods "Canonical anatomical representation
//! and prior learning").
//!
//! Offline: [`cohort`] reads a cohort directory and [`import`]s each subject (NIfTI label
//! maps meshed by marching cubes, or organ meshes) into the cohort frame with skeletal
//! keypoints; [`cohort::virtual_population`] adds labelled virtual subjects; [`prior::train`]
//! decomposes every organ ([`canonical`], [`decompose`]), featurises the skeleton
//! ([`features`]), fits the regressors ([`regress`]) and writes a [`prior::PriorAsset`].
//! The skeleton prior is learned the same way from the cohort's bone labels, on parametric
//! templates ([`bones`]).
//! Online: [`instantiate::Prior`] turns a rest-rig [`skeleton::Skeleton`] into
//! [`same_schemas::OrganState`]s and [`same_schemas::BoneState`]s in `world`.
//!
//! Frames: the cohort frame is metres with body axes (+x the subject's left, +y superior,
//! +z anterior) and the scanner's origin; `body` is the subject's ACS built from hips and
//! shoulders exactly as [`crate::body::Acs`]; the prior's statistics live in ACS axes.

pub mod bones;
pub mod canonical;
pub mod cohort;
pub mod correspondence;
pub mod decompose;
pub mod error;
pub mod eval;
pub mod features;
pub mod import;
pub mod instantiate;
pub mod prior;
pub mod recipe;
pub mod regress;
pub mod skeleton;
pub mod template;
pub mod training;

pub use error::AriError;
pub use instantiate::{Instance, Options, Prior};
pub use skeleton::{Joint, PartialSkeleton, Skeleton};
