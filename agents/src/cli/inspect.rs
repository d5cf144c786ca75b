//! `same inspect FILE [--json]`: channels, counts, time span, sessions, metadata, and the
//! complaint -> target -> probe -> outcome chain of each session.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

use same_recordings::RecordingReader;
use same_schemas::{AnyMessage, MessageKind, SessionId};

/// Options of `same inspect`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The MCAP file.
    pub file: PathBuf,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The pipeline chain of one session: how many messages of each kind it holds, in order.
fn chains(
    reader: &RecordingReader,
) -> anyhow::Result<BTreeMap<SessionId, BTreeMap<MessageKind, u64>>> {
    let mut out: BTreeMap<SessionId, BTreeMap<MessageKind, u64>> = BTreeMap::new();
    for m in reader.messages()? {
        if let (Some(key), Ok(message)) = (&m.key, m.decode()) {
            let kind = match &message {
                AnyMessage::Complaint(_) => MessageKind::Complaint,
                other => other.kind(),
            };
            *out.entry(key.session.clone())
                .or_default()
                .entry(kind)
                .or_default() += 1;
        }
    }
    Ok(out)
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let reader = RecordingReader::open(&args.file)?;
    let summary = reader.summary();
    let metadata = reader.metadata()?;
    let chains = chains(&reader)?;
    let chain_line = |kinds: &BTreeMap<MessageKind, u64>| {
        [
            MessageKind::Complaint,
            MessageKind::Target,
            MessageKind::Anatomy,
            MessageKind::ProbeInit,
            MessageKind::Outcome,
        ]
        .iter()
        .map(|k| format!("{} {}", k, kinds.get(k).copied().unwrap_or(0)))
        .collect::<Vec<_>>()
        .join(" -> ")
    };
    if args.json {
        let value = serde_json::json!({
            "file": args.file,
            "messages": summary.messages,
            "chunks": summary.chunks,
            "attachments": summary.attachments,
            "time_span_ns": summary.time_span_ns,
            "topics": summary.messages_per_topic(),
            "sessions": chains.iter().map(|(s, k)| (s.to_string(), k.iter().map(|(k, n)| (k.as_str(), *n)).collect::<BTreeMap<_, _>>())).collect::<BTreeMap<_, _>>(),
            "metadata": { "same_version": metadata.same_version, "host": metadata.host, "assets": metadata.assets, "config": metadata.config },
        });
        println!("{}", serde_json::to_string_pretty(&value)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!("{}", args.file.display());
    println!(
        "  recorded by SAMe {} on {}",
        metadata.same_version, metadata.host
    );
    for a in &metadata.assets {
        println!(
            "  asset {:?} {} {} sha256 {}",
            a.kind, a.name, a.version, a.sha256
        );
    }
    println!(
        "  {} messages in {} chunks, {} attachments",
        summary.messages, summary.chunks, summary.attachments
    );
    if let Some((first, last)) = summary.time_span_ns {
        println!("  time span {:.3} s", (last - first) as f64 / 1e9);
    }
    for (topic, n) in summary.messages_per_topic() {
        println!("  {n:6}  {topic}");
    }
    for (session, kinds) in &chains {
        println!("  session {session}: {}", chain_line(kinds));
    }
    Ok(ExitCode::SUCCESS)
}
