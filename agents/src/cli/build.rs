//! `same build <thing>`: build a committed asset from `../shared`; `same build --check`
//! rebuilds the committed assets in memory and compares them with the committed bytes.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use same_cloud::db::{self, BuildOptions, Database};
use same_edge::ari::instantiate::PRIOR;
use same_edge::ari::recipe;
use same_edge::ari::template::library::{self, TEMPLATES_V1};
use same_edge::ari::training::{TrainOptions, train_cohort};
use same_schemas::digest::sha256_hex;

/// Options of `same build`.
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_required = false)]
pub struct Args {
    #[command(subcommand)]
    pub thing: Option<Thing>,
    /// Rebuild the committed assets from `../shared` in memory and compare each with the
    /// committed file, bit for bit; exit 1 naming the regeneration command of any that
    /// differs. Writes nothing.
    #[arg(long)]
    pub check: bool,
    /// With `--check`: only these assets (default: all).
    #[arg(long, value_enum, value_delimiter = ',', requires = "check")]
    pub only: Vec<Asset>,
    /// With `--check`: the shared data folder.
    #[arg(long, default_value = "../shared", requires = "check")]
    pub shared: PathBuf,
    /// With `--check`: the prior's registration cache folder (default `~/.cache/same/ari`;
    /// a hit skips the import, body fits and registrations, and only refits).
    #[arg(long, requires = "check")]
    pub cache: Option<PathBuf>,
    /// With `--check`: retrain the prior from the cohort, cold (no registration cache).
    #[arg(long, requires = "check")]
    pub no_cache: bool,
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

/// A committed asset that `same build --check` rebuilds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Asset {
    /// `cloud/assets/semantic_db_v1.jsonl.zst`, from `../shared/data/semantic`.
    Db,
    /// `edge/assets/ari_templates_v1.bin`, from `../shared/data/anatomy`.
    Templates,
    /// `edge/assets/ari_prior_v3.json`, retrained from the shipped cohort.
    Prior,
}

impl Asset {
    const ALL: [Asset; 3] = [Asset::Db, Asset::Templates, Asset::Prior];

    fn file(self) -> &'static str {
        match self {
            Asset::Db => "cloud/assets/semantic_db_v1.jsonl.zst",
            Asset::Templates => "edge/assets/ari_templates_v1.bin",
            Asset::Prior => "edge/assets/ari_prior_v3.json",
        }
    }

    /// The command that regenerates the committed file (and its manifest).
    fn regenerate(self) -> String {
        match self {
            Asset::Db => "same build db".into(),
            Asset::Templates => "same train templates".into(),
            Asset::Prior => {
                let sources: String = recipe::COMMITTED_PRIOR_SOURCES
                    .iter()
                    .map(|s| format!(" --source {s:?}"))
                    .collect();
                format!(
                    "same train prior --cohort ../shared/data/anatomy --manifest {}{sources} --out {}",
                    recipe::SHIPPED_MANIFEST,
                    self.file()
                )
            }
        }
    }

    /// The sha256 of the asset rebuilt from `shared`.
    fn rebuild(self, args: &Args) -> anyhow::Result<String> {
        let anatomy = args.shared.join("data/anatomy");
        Ok(match self {
            Asset::Db => {
                let built =
                    db::build(&args.shared.join("data/semantic"), &BuildOptions::default())?;
                built.database.digest()?.sha256
            }
            Asset::Templates => sha256_hex(library::build(&anatomy, |_| {})?.bytes),
            Asset::Prior => {
                let options = TrainOptions {
                    cache_dir: if args.no_cache {
                        None
                    } else {
                        args.cache
                            .clone()
                            .or_else(|| Some(same_schemas::local::cache_dir().join("ari")))
                    },
                    ..TrainOptions::committed_prior(
                        PathBuf::from(recipe::SHIPPED_MANIFEST),
                        anatomy,
                    )
                };
                sha256_hex(train_cohort(&options, |_| {})?.bytes)
            }
        })
    }

    /// The sha256 of the committed asset (compiled into this binary).
    fn committed(self) -> anyhow::Result<String> {
        Ok(match self {
            Asset::Db => Database::committed()?.digest()?.sha256,
            Asset::Templates => sha256_hex(TEMPLATES_V1),
            Asset::Prior => sha256_hex(PRIOR),
        })
    }
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    if args.check {
        return check(args);
    }
    match &args.thing {
        None => anyhow::bail!("name what to build (`same build db`) or give --check"),
        Some(Thing::Db {
            semantic,
            out,
            no_curated,
            json,
        }) => {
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

/// `same build --check`: one line per asset, then the regeneration commands of those that
/// differ.
fn check(args: &Args) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        Path::new(recipe::SHIPPED_MANIFEST).is_file(),
        "run `same build --check` from the repository root (no {} here)",
        recipe::SHIPPED_MANIFEST
    );
    let assets: &[Asset] = if args.only.is_empty() {
        &Asset::ALL
    } else {
        &args.only
    };
    let mut stale = Vec::new();
    let spinner = super::progress::spinner();
    for &asset in assets {
        spinner.set_message(format!("rebuilding {}", asset.file()));
        let started = Instant::now();
        let committed = asset.committed()?;
        let rebuilt = asset.rebuild(args)?;
        let same = rebuilt == committed;
        // Printed on stdout, also when the spinner is hidden (not a terminal).
        spinner.suspend(|| {
            println!(
                "{:<40} {} (rebuilt sha256 {rebuilt}, committed {committed}) in {:.1} s",
                asset.file(),
                if same { "reproduces" } else { "DIFFERS" },
                started.elapsed().as_secs_f64()
            );
        });
        if !same {
            stale.push(asset);
        }
    }
    spinner.finish_and_clear();
    if stale.is_empty() {
        return Ok(ExitCode::SUCCESS);
    }
    eprintln!(
        "error: {} committed asset(s) are not what ../shared and this code build; regenerate \
         from the repository root and commit the files and their manifests:",
        stale.len()
    );
    for asset in stale {
        eprintln!("  {}: {}", asset.file(), asset.regenerate());
    }
    Ok(ExitCode::FAILURE)
}
