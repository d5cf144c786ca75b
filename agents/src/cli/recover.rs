//! `same recover FILE [--out FILE]`: rewrite a truncated recording into a valid one. Never
//! writes over its input (a temporary file renamed into place; `--out FILE` naming the input
//! is refused), refuses a file that is not MCAP or holds no complete header (non-zero exit),
//! and reports what it kept, including where the signed prefix of the hash chain ends.

use std::path::PathBuf;
use std::process::ExitCode;

/// Options of `same recover`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The truncated MCAP file.
    pub file: PathBuf,
    /// Output file (default: `<file>.recovered.mcap`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.file.with_extension("recovered.mcap"));
    let r = same_recordings::recover_file(&args.file, &out)?;
    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "output": out,
                "messages_kept": r.messages_kept,
                "messages_dropped": r.messages_dropped,
                "chunks_kept": r.chunks_kept,
                "chunks_dropped": r.chunks_dropped,
                "metadata_kept": r.metadata_kept,
                "attachments_kept": r.attachments_kept,
                "bytes_in": r.bytes_in,
                "bytes_dropped": r.bytes_dropped,
                "input_complete": r.input_complete,
                "chain_records": r.chain_records,
                "signed_records": r.chain_checked_records,
            })
        );
    } else {
        println!(
            "{}: kept {} messages in {} chunks ({} chunks, {} bytes dropped; input {}) -> {}",
            args.file.display(),
            r.messages_kept,
            r.chunks_kept,
            r.chunks_dropped,
            r.bytes_dropped,
            if r.input_complete {
                "complete"
            } else {
                "truncated"
            },
            out.display()
        );
        println!(
            "  hash chain: records 1..{} covered by a checkpoint that still matches (the signed prefix, when signed); {} records after it are marked unsigned",
            r.chain_checked_records,
            r.chain_records.saturating_sub(r.chain_checked_records)
        );
    }
    Ok(ExitCode::SUCCESS)
}
