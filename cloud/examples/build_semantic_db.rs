//! Builds the semantic prior database and its manifest.
//!
//! `cargo run --release -p same-cloud --example build_semantic_db -- [SEMANTIC_DIR] [OUT] [--no-curated]`
//!
//! Defaults: `../shared/data/semantic` (from the workspace root) and
//! `cloud/assets/semantic_db_v1.jsonl.zst`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use same_cloud::db::{self, BuildOptions};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let include_curated = !args.iter().any(|a| a == "--no-curated");
    let mut positional = args.iter().filter(|a| !a.starts_with("--"));
    let semantic = PathBuf::from(
        positional
            .next()
            .map(String::as_str)
            .unwrap_or("../shared/data/semantic"),
    );
    let out = PathBuf::from(
        positional
            .next()
            .map(String::as_str)
            .unwrap_or("cloud/assets/semantic_db_v1.jsonl.zst"),
    );
    let started = Instant::now();
    let options = BuildOptions::default().with_curated(include_curated);
    let built = match db::build(&semantic, &options) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("build failed: {e}");
            return ExitCode::FAILURE;
        }
    };
    let manifest = match db::write_with_manifest(&built, &out) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("write failed: {e}");
            return ExitCode::FAILURE;
        }
    };
    match serde_json::to_string_pretty(&manifest.stats) {
        Ok(s) => println!("{s}"),
        Err(e) => eprintln!("stats: {e}"),
    }
    println!(
        "wrote {} ({} bytes, sha256 {}) in {:.1} s",
        out.display(),
        manifest.output.bytes,
        manifest.output.sha256,
        started.elapsed().as_secs_f64()
    );
    ExitCode::SUCCESS
}
