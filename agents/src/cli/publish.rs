//! `same publish <kind> FILE.json`: validate a message file, then put it on its key.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context as _;
use same_schemas::{AnyMessage, MessageKey, MessageKind, Namespace, now_ns};

use crate::runtime::{Bus, ZenohArgs};

/// Options of `same publish`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The message kind (`complaint`, `target`, `camera`, ..., `error`).
    pub kind: MessageKind,
    /// The message, as JSON (`-` for standard input).
    pub file: PathBuf,
    /// Publish under `same/replay/...` instead of the live keys.
    #[arg(long)]
    pub replay: bool,
    /// How long to wait for a matching subscriber before putting.
    #[arg(long, default_value = "2s", value_parser = humantime_secs)]
    pub wait: Duration,
}

fn humantime_secs(s: &str) -> Result<Duration, String> {
    let (n, unit) = s
        .find(|c: char| !c.is_ascii_digit() && c != '.')
        .map_or((s, "s"), |i| s.split_at(i));
    let n: f64 = n
        .parse()
        .map_err(|_| format!("`{s}` is not a duration like 500ms or 2s"))?;
    let secs = match unit {
        "ms" => n / 1000.0,
        "s" => n,
        "m" => n * 60.0,
        _ => return Err(format!("`{s}`: use ms, s or m")),
    };
    Duration::try_from_secs_f64(secs).map_err(|e| e.to_string())
}

pub async fn run(zenoh: &ZenohArgs, args: Args) -> anyhow::Result<ExitCode> {
    let bytes = if args.file.as_os_str() == "-" {
        let mut buf = Vec::new();
        std::io::Read::read_to_end(&mut std::io::stdin(), &mut buf)
            .context("reading standard input")?;
        buf
    } else {
        std::fs::read(&args.file).with_context(|| format!("reading {}", args.file.display()))?
    };
    let mut message = match AnyMessage::decode(args.kind, &bytes) {
        Ok(m) => m,
        Err(e) => {
            eprintln!(
                "invalid {} message in {}: {e}",
                args.kind,
                args.file.display()
            );
            eprintln!("field: {}", e.field());
            return Ok(ExitCode::from(2));
        }
    };
    message.envelope_mut().publish_time_ns = now_ns();
    let namespace = if args.replay {
        Namespace::Replay
    } else {
        Namespace::Live
    };
    let key = MessageKey::for_route(&message.envelope().route, args.kind).in_namespace(namespace);
    let session = zenoh.open().await?;
    let bus = Bus::new(session.clone(), crate::producer("same-publish"));
    let qos = crate::runtime::qos::of_kind(args.kind);
    let publisher = session
        .declare_publisher(key.to_string())
        .congestion_control(qos.congestion)
        .priority(qos.priority)
        .await
        .map_err(|e| anyhow::anyhow!("declaring a publisher on {key}: {e}"))?;
    let deadline = tokio::time::Instant::now() + args.wait;
    let mut matched = false;
    while tokio::time::Instant::now() < deadline {
        if publisher
            .matching_status()
            .await
            .is_ok_and(|s| s.matching())
        {
            matched = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    if !matched {
        eprintln!(
            "warning: no subscriber matched {key} within {:?}; publishing anyway",
            args.wait
        );
    }
    let payload = message.encode()?;
    bus.put_raw(&key.to_string(), payload).await?;
    println!(
        "published {} {} on {key}",
        args.kind,
        message.envelope().message_id
    );
    drop(publisher);
    crate::runtime::close(session).await?;
    Ok(ExitCode::SUCCESS)
}
