//! `same watch [KEYEXPR]`: pretty-print live messages as they arrive.

use std::io::Write as _;

use std::process::ExitCode;

use same_schemas::{AnyMessage, KeyFilter};

use crate::runtime::{Bus, ZenohArgs, shutdown};

/// Options of `same watch`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Key expression to watch (default: every live message, `same/v1/**`).
    pub keyexpr: Option<String>,
    /// Print each message as one line of JSON instead of a summary and pretty JSON.
    #[arg(long)]
    pub json: bool,
    /// Exit after this many messages.
    #[arg(long)]
    pub count: Option<u64>,
}

pub async fn run(zenoh: &ZenohArgs, args: Args) -> anyhow::Result<ExitCode> {
    let keyexpr = args
        .keyexpr
        .clone()
        .unwrap_or_else(|| KeyFilter::all().to_string());
    let session = zenoh.open().await?;
    let bus = Bus::new(session.clone(), crate::producer("same-watch"));
    let sub = bus.subscribe_keyexpr::<AnyMessage>(&keyexpr).await?;
    eprintln!("watching {keyexpr} (Ctrl-C to stop)");
    let mut seen = 0u64;
    let stop = shutdown::signal();
    tokio::pin!(stop);
    loop {
        tokio::select! {
            () = &mut stop => break,
            received = sub.recv() => {
                let Some(r) = received else { break };
                let mut out = std::io::stdout().lock();
                if args.json {
                    writeln!(out, "{}", serde_json::json!({ "key": r.key.to_string(), "message": r.message }))?;
                } else {
                    let env = r.message.envelope();
                    writeln!(out, "── {} · {} · {} · {}", r.key, r.message.kind().type_name(), env.message_id, env.producer.name)?;
                    writeln!(out, "{}", serde_json::to_string_pretty(&r.message)?)?;
                }
                out.flush()?;
                seen += 1;
                if args.count.is_some_and(|n| seen >= n) {
                    break;
                }
            }
        }
    }
    crate::runtime::close(session).await?;
    Ok(ExitCode::SUCCESS)
}
