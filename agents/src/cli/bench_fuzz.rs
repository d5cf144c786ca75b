//! `same bench fuzz --target T --iterations N --seed S`: the decoders on mutated valid seeds,
//! in child processes under `RLIMIT_AS` and a watchdog ([`crate::fuzz`]). Reports inputs/s,
//! panics, aborts, timeouts and the workers' peak RSS; exits non-zero when any was found.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use crate::fuzz::{FuzzOptions, FuzzReport, Target, harness};

/// Options of `same bench fuzz`.
#[derive(Debug, clap::Args)]
pub struct FuzzArgs {
    /// What to fuzz: png, mcap, glb, nifti, ply, obj, stl, tflite, cdr, json-<kind>, or all.
    #[arg(long)]
    pub target: String,
    /// Inputs per target.
    #[arg(long, default_value_t = 10_000)]
    pub iterations: u64,
    /// RNG seed (the same seed gives the same inputs).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Watchdog: an input taking longer is a timeout, ms.
    #[arg(long, default_value_t = 1_000)]
    pub timeout_ms: u64,
    /// Each worker's address-space limit (RLIMIT_AS), MiB.
    #[arg(long, default_value_t = 1_024)]
    pub memory_limit_mib: u64,
    /// Where crashing and hanging inputs are saved (default: `same-fuzz-crashes` in the
    /// temporary directory).
    #[arg(long)]
    pub crash_dir: Option<PathBuf>,
    /// Models directory, for the TFLite seeds (default `$SAME_MODELS_DIR`, else
    /// `~/.cache/same/models`; a generated model is always a seed).
    #[arg(long)]
    pub models_dir: Option<PathBuf>,
    /// Print one JSON report per target.
    #[arg(long)]
    pub json: bool,
}

/// Options of the hidden `same bench fuzz-worker`, which the supervisor starts.
#[derive(Debug, clap::Args)]
pub struct WorkerArgs {
    #[arg(long)]
    pub target: Target,
    #[arg(long)]
    pub memory_limit_bytes: u64,
}

pub fn run(args: &FuzzArgs) -> anyhow::Result<ExitCode> {
    let targets = if args.target == "all" {
        Target::all()
    } else {
        vec![args.target.parse::<Target>()?]
    };
    let mut clean = true;
    for target in targets {
        let options = FuzzOptions {
            target,
            iterations: args.iterations,
            seed: args.seed,
            timeout: Duration::from_millis(args.timeout_ms),
            memory_limit_bytes: args.memory_limit_mib << 20,
            crash_dir: args
                .crash_dir
                .clone()
                .unwrap_or_else(harness::default_crash_dir),
            models_dir: args
                .models_dir
                .clone()
                .unwrap_or_else(same_schemas::local::models_dir),
            worker_exe: std::env::current_exe()?,
        };
        let report = harness::run(&options, |_| {})?;
        clean &= report.panics == 0 && report.aborts == 0 && report.timeouts == 0;
        print(&report, args.json)?;
    }
    Ok(if clean {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

pub fn run_worker(args: &WorkerArgs) -> anyhow::Result<ExitCode> {
    harness::worker(args.target, args.memory_limit_bytes)?;
    Ok(ExitCode::SUCCESS)
}

fn print(r: &FuzzReport, json: bool) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string(r)?);
        return Ok(());
    }
    println!(
        "{}: {} inputs (seed {}, {} seeds) in {:.1} s, {:.0} inputs/s; {} accepted, {} refused; \
         {} panics, {} aborts, {} timeouts; slowest {:.1} ms; peak RSS {:.1} MiB; {} workers",
        r.target,
        r.iterations,
        r.seed,
        r.seeds,
        r.seconds,
        r.inputs_per_second,
        r.accepted,
        r.refused,
        r.panics,
        r.aborts,
        r.timeouts,
        r.slowest_ms,
        r.peak_rss_bytes as f64 / f64::from(1 << 20),
        r.workers_started,
    );
    for path in &r.saved {
        println!("  saved {}", path.display());
    }
    Ok(())
}
