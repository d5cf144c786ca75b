//! The message types, one module per message.

mod anatomy;
mod body;
mod camera;
mod command;
mod complaint;
mod error_report;
mod observation;
mod outcome;
mod probe;
mod status;
mod target;

pub use anatomy::*;
pub use body::*;
pub use camera::*;
pub use command::*;
pub use complaint::*;
pub use error_report::*;
pub use observation::*;
pub use outcome::*;
pub use probe::*;
pub use status::*;
pub use target::*;
