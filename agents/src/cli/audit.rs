//! `same audit FILE [--trust PUBKEY...] [--json]`: first verify the recording's structure,
//! CRCs, hash chain, signature and session links
//! ([`same_recordings::integrity::check_file`]); then re-run CSG, body fit, ARI and ATI from
//! its inputs with the recorded asset versions, compare every output's content, and exit
//! non-zero on any mismatch or output that cannot be reproduced (see [`crate::audit`]).
//!
//! Exit codes ([`exit`]), shared by `same inspect`, `same replay` and `same export` for the
//! integrity part: 0 pass; 1 not reproducible (or the command could not run); 2 usage;
//! 3 corrupt (a CRC or the structure fails, or the file is cut off: `same recover`); 4
//! signature invalid (the chain breaks, a signature does not verify, or a file of the session
//! is missing); 5 not signed by a trusted key (only with `--trust`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use same_recordings::PublicKey;
use same_recordings::integrity::{self, Verdict};

use crate::audit::{self, AuditOptions, ToleranceChoice};

/// The exit codes of the integrity checks (see the module documentation).
pub mod exit {
    /// An output is not reproducible (or the command could not run at all).
    pub const NOT_REPRODUCIBLE: u8 = 1;
    /// A CRC or the file's structure fails, or the file is cut off.
    pub const CORRUPT: u8 = 3;
    /// The hash chain or a signature does not hold, or a file of the session is missing.
    pub const SIGNATURE_INVALID: u8 = 4;
    /// Not signed (wholly) by a key given with `--trust`.
    pub const UNTRUSTED: u8 = 5;
}

/// The exit code of an integrity verdict; `None` for a pass.
pub fn exit_code(verdict: Verdict) -> Option<u8> {
    match verdict {
        Verdict::Pass => None,
        Verdict::Corrupt => Some(exit::CORRUPT),
        Verdict::SignatureInvalid => Some(exit::SIGNATURE_INVALID),
        Verdict::Untrusted => Some(exit::UNTRUSTED),
    }
}

/// The keys of `--trust`: `recorder.pub` files or 64 hex digits.
pub fn trusted_keys(args: &[String]) -> anyhow::Result<Vec<PublicKey>> {
    args.iter()
        .map(|a| PublicKey::from_file_or_hex(a).map_err(anyhow::Error::from))
        .collect()
}

/// Checks `file` as `inspect`, `replay` and `export` do before reading it: structure, CRCs,
/// chain and signature. Prints the findings that are not a pass to stderr; `Err` with the
/// exit code when the file is corrupt or its signature is invalid.
pub fn check_before_reading(file: &Path) -> anyhow::Result<Result<(), ExitCode>> {
    let check = integrity::check_file(file, &[])?;
    let verdict = check.verdict();
    if verdict == Verdict::Pass {
        return Ok(Ok(()));
    }
    eprintln!("{}:", file.display());
    for line in check.lines() {
        eprintln!("  {line}");
    }
    Ok(Err(ExitCode::from(
        exit_code(verdict).unwrap_or(exit::CORRUPT),
    )))
}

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
    /// A recorder public key to trust (a `recorder.pub` file or 64 hex digits); repeatable.
    /// With it, a file not wholly signed by one of these keys fails (exit 5).
    #[arg(long = "trust", value_name = "PUBKEY")]
    pub trust: Vec<String>,
}

pub async fn run(args: Args) -> anyhow::Result<ExitCode> {
    // Integrity and signature before anything is re-run.
    let trusted = trusted_keys(&args.trust)?;
    let check = integrity::check_file(&args.file, &trusted)?;
    if let Some(code) = exit_code(check.verdict()) {
        if args.json {
            let value = serde_json::json!({ "integrity": check.to_json(), "audit": null });
            println!("{}", serde_json::to_string_pretty(&value)?);
        } else {
            println!("audit of {}", args.file.display());
            for line in check.lines() {
                println!("  {line}");
            }
            println!("  FAIL: not re-run");
        }
        return Ok(ExitCode::from(code));
    }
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
        let mut value = serde_json::to_value(&report)?;
        if let Some(map) = value.as_object_mut() {
            map.insert("integrity".into(), check.to_json());
        }
        println!("{}", serde_json::to_string_pretty(&value)?);
    } else {
        let text = report.to_text();
        let mut lines = text.lines();
        if let Some(first) = lines.next() {
            println!("{first}");
        }
        for line in check.lines() {
            println!("  {line}");
        }
        for line in lines {
            println!("{line}");
        }
    }
    Ok(if report.passed() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(exit::NOT_REPRODUCIBLE)
    })
}
