//! SAMe agents over Zenoh and the `same` command-line interface.
//!
//! The agents are thin: they wire the stage libraries (`same-cloud`, `same-edge`,
//! `same-recordings`) to typed Zenoh publish and subscribe ([`runtime`]).

pub mod acl;
pub mod audit;
pub mod cli;
pub mod cloud_agent;
pub mod demo;
pub mod edge_agent;
pub mod edge_camera;
pub mod edge_stages;
pub mod fuzz;
pub mod memory;
pub mod models;
pub mod recorder;
pub mod robot;
pub mod runtime;

/// This build's producer name and version, stamped on every envelope it creates.
pub fn producer(name: &str) -> same_schemas::Producer {
    same_schemas::Producer {
        name: name.to_owned(),
        version: env!("CARGO_PKG_VERSION").to_owned(),
    }
}
