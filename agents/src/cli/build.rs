//! `same build <thing>`: build a committed asset from `../shared`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use same_cloud::db::{self, BuildOptions};

/// Options of `same build`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub thing: Thing,
}

/// What to build.
#[derive(Debug, clap::Subcommand)]
pub enum Thing {
    /// The CSG semantic prior database and its manifest (deterministic).
    Db {
        /// The semantic sources folder.
        #[arg(long, default_value = "../shared/data/semantic")]
        semantic: PathBuf,
        /// Output file; the manifest is written beside it.
        #[arg(long, default_value = "cloud/assets/semantic_db_v1.jsonl.zst")]
        out: PathBuf,
        /// Leave out the team's curated table of common clinical knowledge.
        #[arg(long)]
        no_curated: bool,
        /// Print the manifest as JSON.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    match &args.thing {
        Thing::Db {
            semantic,
            out,
            no_curated,
            json,
        } => {
            let started = Instant::now();
            let options = BuildOptions::default().with_curated(!no_curated);
            let built = db::build(semantic, &options)?;
            let manifest = db::write_with_manifest(&built, out)?;
            if *json {
                println!("{}", serde_json::to_string_pretty(&manifest)?);
            } else {
                println!("{}", serde_json::to_string_pretty(&manifest.stats)?);
                println!(
                    "wrote {} ({} bytes, sha256 {}) in {:.1} s",
                    out.display(),
                    manifest.output.bytes,
                    manifest.output.sha256,
                    started.elapsed().as_secs_f64()
                );
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}
