//! `same train <asset>`: train a committed asset. `same train prior --cohort DIR` trains the
//! ARI prior with the committed recipe (`same_edge::ari::recipe`) from a cohort directory
//! (format: `docs/cohort.md`), caching the registrations so that a retraining after a
//! regression change only fits.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use indicatif::{ProgressBar, ProgressStyle};
use same_edge::ari::import::ImportConfig;
use same_edge::ari::prior;
use same_edge::ari::recipe;
use same_edge::ari::regress::Method;
use same_edge::ari::training::{Step, TrainOptions, train_cohort};
use same_schemas::digest::sha256_hex;

/// Options of `same train`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub asset: Asset,
}

/// What to train.
#[derive(Debug, clap::Subcommand)]
pub enum Asset {
    /// The ARI prior (organs, skeleton prior, keypoint baseline) from a cohort directory.
    Prior(PriorArgs),
    /// The ARI organ templates (HuBMAP and TotalSegmentator meshes, remeshed) from
    /// `data/anatomy`.
    Templates(TemplatesArgs),
}

/// Options of `same train templates`.
#[derive(Debug, clap::Args)]
pub struct TemplatesArgs {
    /// The `data/anatomy` folder (with `hubmap_vh_male/` and `totalsegmentator_example/`).
    #[arg(long, default_value = "../shared/data/anatomy")]
    pub anatomy: PathBuf,
    /// Output file; the manifest is written beside it (`<stem>.manifest.json`).
    #[arg(long, default_value = "edge/assets/ari_templates_v1.bin")]
    pub out: PathBuf,
}

/// Options of `same train prior`.
#[derive(Debug, clap::Args)]
pub struct PriorArgs {
    /// The cohort directory; the manifest's relative paths start here.
    #[arg(long)]
    pub cohort: PathBuf,
    /// The cohort manifest (default `DIR/cohort.tsv`).
    #[arg(long)]
    pub manifest: Option<PathBuf>,
    /// Virtual subjects per real subject with a complete skeleton.
    #[arg(long = "virtual", default_value_t = recipe::VIRTUAL_PER_SUBJECT)]
    pub virtual_per_subject: usize,
    /// Seed of the virtual population.
    #[arg(long, default_value_t = recipe::POPULATION_SEED)]
    pub seed: u64,
    /// The reference subject (default: the first with a complete skeleton).
    #[arg(long)]
    pub reference: Option<String>,
    /// Ridge penalty on ‖W‖².
    #[arg(long, default_value_t = recipe::RIDGE_LAMBDA, conflicts_with = "ols")]
    pub ridge: f64,
    /// Ordinary least squares instead of ridge.
    #[arg(long)]
    pub ols: bool,
    /// A provenance line for the asset (repeatable); the population's line is appended.
    #[arg(long = "source")]
    pub sources: Vec<String>,
    /// Output file; the manifest is written beside it (`<stem>.manifest.json`).
    #[arg(long, default_value = "edge/assets/ari_prior_v3.json")]
    pub out: PathBuf,
    /// Registration cache folder (default `~/.cache/same/ari`).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Do not read or write the registration cache.
    #[arg(long)]
    pub no_cache: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Writes `manifest` as pretty JSON beside the asset `out`, named `<stem>.manifest.json`;
/// returns its path.
fn write_manifest(out: &Path, manifest: &impl serde::Serialize) -> anyhow::Result<PathBuf> {
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "asset".into());
    let path = out.with_file_name(format!("{stem}.manifest.json"));
    let mut text = serde_json::to_string_pretty(manifest)?;
    text.push('\n');
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

fn default_cache() -> Option<PathBuf> {
    Some(same_schemas::local::cache_dir().join("ari"))
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    match &args.asset {
        Asset::Prior(a) => run_prior(a),
        Asset::Templates(a) => run_templates(a),
    }
}

fn run_templates(args: &TemplatesArgs) -> anyhow::Result<ExitCode> {
    use same_edge::ari::template::library;
    let started = Instant::now();
    let spinner = super::progress::spinner();
    let built = library::build(&args.anatomy, |organ| {
        spinner.set_message(format!("remeshing {organ}"));
    })?;
    spinner.finish_and_clear();
    if let Some(parent) = args.out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).with_context(|| format!("{}", parent.display()))?;
    }
    std::fs::write(&args.out, &built.bytes)
        .with_context(|| format!("writing {}", args.out.display()))?;
    let mut manifest = built.manifest;
    manifest.file = args
        .out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let manifest_path = write_manifest(&args.out, &manifest)?;
    for t in &manifest.templates {
        println!(
            "{:<20} {:<10} {:>5} vertices {:>5} faces",
            t.organ, t.kind, t.vertices, t.faces
        );
    }
    println!(
        "wrote {} ({} bytes, sha256 {}) and {} in {:.1} s",
        args.out.display(),
        manifest.bytes,
        manifest.sha256,
        manifest_path.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}

fn run_prior(args: &PriorArgs) -> anyhow::Result<ExitCode> {
    let started = Instant::now();
    let options = TrainOptions {
        manifest: args
            .manifest
            .clone()
            .unwrap_or_else(|| args.cohort.join("cohort.tsv")),
        cohort_dir: args.cohort.clone(),
        import: ImportConfig::default(),
        virtual_per_subject: args.virtual_per_subject,
        seed: args.seed,
        reference: args.reference.clone(),
        method: if args.ols {
            Method::Ols
        } else {
            Method::Ridge { lambda: args.ridge }
        },
        sources: args.sources.clone(),
        cache_dir: if args.no_cache {
            None
        } else {
            args.cache.clone().or_else(default_cache)
        },
    };
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("{elapsed:>4} [{bar:30}] {pos}/{len} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.enable_steady_tick(Duration::from_millis(200));
    let trained = train_cohort(&options, |step| match step {
        Step::Plan {
            subjects,
            structures,
        } => bar.set_length((2 * subjects + 1 + structures) as u64),
        Step::Importing(id) => {
            bar.inc(1);
            bar.set_message(format!("importing {id}"));
        }
        Step::FittingBody(id) => {
            bar.inc(1);
            bar.set_message(format!("fitting the body model to {id}"));
        }
        Step::Population => {
            bar.inc(1);
            bar.set_message("virtual population");
        }
        Step::Registering(name) => {
            bar.inc(1);
            bar.set_message(format!("registering {name}"));
        }
        Step::CacheHit(file) => {
            bar.set_message(format!("cached registrations {}", file.display()));
        }
        Step::Fitting => bar.set_message("fitting"),
    })?;
    bar.finish_and_clear();
    if let Some(parent) = args.out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).with_context(|| format!("{}", parent.display()))?;
    }
    std::fs::write(&args.out, &trained.bytes)
        .with_context(|| format!("writing {}", args.out.display()))?;
    let file = args
        .out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let manifest = serde_json::json!({
        "name": "ari_prior",
        "format_version": prior::FORMAT_VERSION,
        "file": file,
        "bytes": trained.bytes.len(),
        "sha256": sha256_hex(&trained.bytes),
        "citation": prior::ICRP_CITATION,
        "organs": trained.asset.organs.len(),
        "bones": trained.asset.bones.iter().map(|b| b.bone.as_str()).collect::<Vec<_>>(),
    });
    let manifest_path = write_manifest(&args.out, &manifest)?;
    let r = &trained.registration;
    let summary = serde_json::json!({
        "out": args.out.display().to_string(),
        "sha256": sha256_hex(&trained.bytes),
        "bytes": trained.bytes.len(),
        "real_subjects": r.real_subjects,
        "usable_real_subjects": r.usable_real_subjects,
        "virtual_subjects": r.virtual_subjects,
        "organs": trained.asset.organs.iter().map(|o| o.organ.as_str()).collect::<Vec<_>>(),
        "omitted_organs": r.omitted_organs.iter().map(|o| o.as_str()).collect::<Vec<_>>(),
        "bones": trained.asset.bones.iter().map(|b| b.bone.as_str()).collect::<Vec<_>>(),
        "omitted_bones": r.omitted_bones,
        "cache": trained.cache_file.as_ref().map(|f| f.display().to_string()),
        "cache_hit": trained.cache_hit,
        "timings_s": trained.timings.iter().map(|(l, d)| (l.clone(), d.as_secs_f64())).collect::<Vec<_>>(),
        "total_s": started.elapsed().as_secs_f64(),
        "notes": r.notes,
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        for n in &r.notes {
            println!("{n}");
        }
        println!(
            "trained {} organs and {} bone groups on {} real subjects ({} usable) and {} virtual subjects{}",
            trained.asset.organs.len(),
            trained.asset.bones.len(),
            r.real_subjects.len(),
            r.usable_real_subjects.len(),
            r.virtual_subjects,
            if trained.cache_hit {
                " (cached registrations)"
            } else {
                ""
            }
        );
        for (label, d) in &trained.timings {
            println!("  {label}: {:.2} s", d.as_secs_f64());
        }
        println!(
            "wrote {} ({} bytes, sha256 {}) and {} in {:.1} s",
            args.out.display(),
            trained.bytes.len(),
            sha256_hex(&trained.bytes),
            manifest_path.display(),
            started.elapsed().as_secs_f64()
        );
    }
    Ok(ExitCode::SUCCESS)
}
