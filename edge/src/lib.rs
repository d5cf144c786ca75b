//! SAMe edge stages: the parametric body model, Anatomical Representation Instantiation (ARI)
//! and Actionable Target Initialization (ATI).

pub mod ari;
pub mod ati;
pub mod body;
pub mod camera;
pub mod convert;
pub mod mesh_io;
pub mod synth;
