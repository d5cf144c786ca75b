//! Builds the committed body-model asset: `cargo run -p same-edge --example build_body_asset
//! [SHARED_DIR] [OUT_DIR]` (defaults `../shared` and `edge/assets`, relative to the repository
//! root).

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut args = std::env::args_os().skip(1);
    let shared = args
        .next()
        .map_or_else(|| root.join("../shared"), PathBuf::from);
    let out = args
        .next()
        .map_or_else(same_edge::body::asset::committed_dir, PathBuf::from);
    match same_edge::body::asset::build(&shared, &out) {
        Ok(m) => {
            println!(
                "{} ({} bytes, sha256 {})",
                out.join(&m.file).display(),
                m.bytes,
                m.sha256
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("build_body_asset: {e}");
            ExitCode::FAILURE
        }
    }
}
