//! RGB-D to body observation: depth images, the skin surface and the lifted landmarks.

pub mod depth;
pub mod lift;
pub mod surface;

pub use depth::DepthImage;
pub use lift::LiftOptions;
pub use surface::SurfaceOptions;
