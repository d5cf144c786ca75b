//! `same audit FILE [--json]`: re-run CSG, body fit, ARI and ATI from a recording's inputs
//! with the recorded asset versions, compare every output's content, and exit non-zero on
//! any mismatch or output that cannot be reproduced (see [`crate::audit`]).

use std::path::PathBuf;
use std::process::ExitCode;

use crate::audit::{self, AuditOptions, ToleranceChoice};

/// Options of `same audit`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The MCAP recording.
    pub file: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// The CSG method to re-run (default: the one the recorded assets name, else dense).
    #[arg(long, value_enum)]
    pub method: Option<super::ground::Method>,
    /// How numbers are compared.
    #[arg(long, value_enum, default_value_t = ToleranceChoice::Auto)]
    pub tolerance: ToleranceChoice,
    /// Content-addressed asset directory (files named by SHA-256) holding older asset versions.
    #[arg(long)]
    pub assets: Option<PathBuf>,
    /// The bed configuration the edge agent ran with (`same edge --bed-config`).
    #[arg(long)]
    pub bed_config: Option<PathBuf>,
    /// Models directory (default `$SAME_MODELS_DIR`, else `~/.cache/same/models`).
    #[arg(long)]
    pub models_dir: Option<PathBuf>,
}

pub async fn run(args: Args) -> anyhow::Result<ExitCode> {
    let producer = crate::producer("same-audit");
    let options = AuditOptions {
        method: args.method,
        tolerance: args.tolerance,
        assets_dir: args.assets,
        models_dir: args.models_dir,
        bed_config: args.bed_config,
    };
    let file = args.file.clone();
    let report =
        tokio::task::spawn_blocking(move || audit::audit(&file, &producer, &options)).await??;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.to_text());
    }
    Ok(if report.passed() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
