//! `same record [--key KEYEXPR] --out DIR`: record live messages to MCAP until Ctrl-C, one
//! file per session (rotated by size, finished when the session goes quiet).

use std::path::PathBuf;
use std::process::ExitCode;

use same_schemas::{AgentId, KeyFilter};

use crate::recorder::{self, RecorderConfig};
use crate::runtime::{Bus, ZenohArgs, shutdown};

/// Options of `same record`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Key expression to record.
    #[arg(long = "key", default_value_t = KeyFilter::all().to_string())]
    pub keyexpr: String,
    /// Output directory of the MCAP files.
    #[arg(long)]
    pub out: PathBuf,
    /// File name prefix.
    #[arg(long, default_value = "same")]
    pub prefix: String,
    /// Rotate files past this size, MiB.
    #[arg(long, default_value_t = 512)]
    pub max_file_mib: u64,
    /// Finish a session's file once the session has been quiet this long, seconds.
    #[arg(long, default_value_t = crate::recorder::IDLE_CLOSE.as_secs())]
    pub idle_close_s: u64,
    /// Do not write Foxglove scene messages.
    #[arg(long)]
    pub no_scenes: bool,
    /// This recorder's agent id (default: random).
    #[arg(long)]
    pub agent_id: Option<AgentId>,
    /// The Ed25519 secret key to sign every file with (`same deploy keygen`; mode 0600).
    /// Without it the recordings are unsigned, and say so.
    #[arg(long, value_name = "FILE", env = "SAME_SIGNING_KEY")]
    pub signing_key: Option<PathBuf>,
}

pub async fn run(zenoh: &ZenohArgs, args: Args) -> anyhow::Result<ExitCode> {
    let signing_key = match &args.signing_key {
        Some(path) => Some(same_recordings::RecorderKey::load(path)?),
        None => None,
    };
    let session = zenoh.open().await?;
    let bus = Bus::new(session.clone(), crate::producer("same-recorder"));
    let config = RecorderConfig {
        keyexpr: args.keyexpr,
        out_dir: args.out,
        prefix: args.prefix,
        max_file_bytes: args.max_file_mib.saturating_mul(1024 * 1024),
        idle_close: std::time::Duration::from_secs(args.idle_close_s),
        scenes: !args.no_scenes,
        agent: args.agent_id.unwrap_or_else(AgentId::random),
        signing_key,
    };
    let report = recorder::run(&bus, &config, shutdown::signal()).await?;
    for file in &report.files {
        println!("{}", file.display());
    }
    eprintln!(
        "recorded {} messages ({} undecoded) in {} files",
        report.messages,
        report.undecoded,
        report.files.len()
    );
    crate::runtime::close(session).await?;
    Ok(ExitCode::SUCCESS)
}
