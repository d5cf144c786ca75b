//! `same inspect FILE [--json]`: the file's integrity (structure, CRCs, hash chain,
//! signature, session links), channels, counts, time span, sessions, metadata, and the
//! complaint -> target -> probe -> outcome chain of each session. Exits 3 on a corrupt or cut
//! file (which it does not read further) and 4 on an invalid signature
//! (see [`super::audit::exit`]).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

use same_recordings::RecordingReader;
use same_recordings::chain::{ComplaintChain, chains as pipeline_chains};
use same_recordings::integrity::{self, Verdict};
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

/// How many messages of each kind each session (of its key) holds.
fn kind_counts(
    decoded: &[(SessionId, AnyMessage)],
) -> BTreeMap<SessionId, BTreeMap<MessageKind, u64>> {
    let mut out: BTreeMap<SessionId, BTreeMap<MessageKind, u64>> = BTreeMap::new();
    for (session, message) in decoded {
        *out.entry(session.clone())
            .or_default()
            .entry(message.kind())
            .or_default() += 1;
    }
    out
}

/// One line per complaint: complaint -> target -> probe -> outcome.
fn chain_lines(chain: &ComplaintChain<'_>) -> Vec<String> {
    let text: String = chain.complaint.text.chars().take(48).collect();
    let mut line = format!("complaint {} \"{text}\"", chain.complaint.complaint_id);
    for e in &chain.errors {
        line.push_str(&format!(" -> refused: {}", e.text));
    }
    let mut lines = Vec::new();
    for t in &chain.targets {
        let p = &t.target.primary;
        let mut l = format!(
            "{line} -> target {} ({}) {:.2}",
            p.organ,
            p.task.as_str(),
            p.confidence
        );
        for e in &t.errors {
            l.push_str(&format!(
                " -> refused by {}: {}",
                e.stage.as_deref().unwrap_or("edge"),
                e.text
            ));
        }
        for probe in &t.probes {
            for target in &probe.probe.targets {
                let best = target.candidates.first();
                l.push_str(&format!(
                    " -> probe {}/{} {}",
                    probe.probe.organ,
                    target.location,
                    best.map_or_else(
                        || "no candidate".to_owned(),
                        |c| format!("#{} score {:.3}", c.rank, c.score)
                    )
                ));
            }
            for o in &probe.outcomes {
                l.push_str(&format!(
                    " -> outcome #{} organ seen: {}",
                    o.candidate_rank, o.verdict.organ_seen
                ));
            }
        }
        lines.push(l);
    }
    if lines.is_empty() {
        lines.push(line);
    }
    lines
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let check = integrity::check_file(&args.file, &[])?;
    let verdict = check.verdict();
    let code = match super::audit::exit_code(verdict) {
        Some(code) => ExitCode::from(code),
        None => ExitCode::SUCCESS,
    };
    if verdict == Verdict::Corrupt {
        if args.json {
            let value = serde_json::json!({ "file": args.file, "integrity": check.to_json() });
            println!("{}", serde_json::to_string_pretty(&value)?);
        } else {
            println!("{}", args.file.display());
            for line in check.lines() {
                println!("  {line}");
            }
        }
        return Ok(code);
    }
    let reader = RecordingReader::open(&args.file)?;
    let summary = reader.summary();
    let metadata = reader.metadata()?;
    let decoded: Vec<(SessionId, AnyMessage)> = reader
        .messages()?
        .iter()
        .filter_map(|m| Some((m.key.as_ref()?.session.clone(), m.decode().ok()?)))
        .collect();
    let chains = kind_counts(&decoded);
    let messages: Vec<AnyMessage> = decoded.into_iter().map(|(_, m)| m).collect();
    let pipeline = pipeline_chains(&messages);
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
            "chains": pipeline.iter().map(|(s, c)| (s.to_string(), c.iter().flat_map(chain_lines).collect::<Vec<_>>())).collect::<BTreeMap<_, _>>(),
            "sessions": chains.iter().map(|(s, k)| (s.to_string(), k.iter().map(|(k, n)| (k.as_str(), *n)).collect::<BTreeMap<_, _>>())).collect::<BTreeMap<_, _>>(),
            "metadata": { "same_version": metadata.same_version, "host": metadata.host, "assets": metadata.assets, "config": metadata.config },
            "integrity": check.to_json(),
        });
        println!("{}", serde_json::to_string_pretty(&value)?);
        return Ok(code);
    }
    println!("{}", args.file.display());
    for line in check.lines() {
        println!("  {line}");
    }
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
        for chain in pipeline.get(session).into_iter().flatten() {
            for line in chain_lines(chain) {
                println!("    {line}");
            }
        }
    }
    Ok(code)
}
