//! `same replay FILE [--rate X] [--loop] [--remap-session ID] [--all] [--live]`: republish a
//! recording over Zenoh with the original timing. By default only the pipeline's inputs are
//! published (complaints, camera frames, observations, commands, outcomes), under
//! `same/replay/v1/...`, so that a replay never drives a live robot; `--live` publishes on the
//! live keys (which the ACL can forbid). A remapped session is written into each envelope's
//! route as well as the key, so subscribers accept the messages. A corrupt recording (exit 3)
//! or one whose signature does not hold (exit 4) is not replayed.

use std::path::PathBuf;
use std::process::ExitCode;

use same_recordings::{RecordingReader, Replay, ReplayOptions, ReplayRate, ReplaySelection};
use same_schemas::{AgentId, AgentRole, Namespace, SessionId};

use crate::runtime::{Bus, ZenohArgs, liveliness, shutdown};

/// Options of `same replay`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The MCAP recording.
    pub file: PathBuf,
    /// Speed factor: 2 replays twice as fast; `inf` replays with no waiting.
    #[arg(long, default_value_t = 1.0)]
    pub rate: f64,
    /// Start again after the last message, until Ctrl-C.
    #[arg(long = "loop")]
    pub looping: bool,
    /// Publish under this session id instead of the recorded one.
    #[arg(long)]
    pub remap_session: Option<SessionId>,
    /// Publish every recorded message, outputs included (default: the inputs only).
    #[arg(long)]
    pub all: bool,
    /// Publish on the live keys (`same/v1/...`) instead of `same/replay/v1/...`.
    #[arg(long)]
    pub live: bool,
    /// Wait this long after connecting before the first message, so that subscribers are
    /// discovered, milliseconds.
    #[arg(long, default_value_t = 500)]
    pub start_after_ms: u64,
    /// This replayer's agent id (default: random).
    #[arg(long)]
    pub agent_id: Option<AgentId>,
}

pub async fn run(zenoh: &ZenohArgs, args: Args) -> anyhow::Result<ExitCode> {
    let rate = ReplayRate::new(args.rate)?;
    // Never replay a corrupt or tampered recording (exit 3 or 4, see `same audit`).
    if let Err(code) = super::audit::check_before_reading(&args.file)? {
        return Ok(code);
    }
    let messages = RecordingReader::open(&args.file)?.messages()?;
    let options = ReplayOptions {
        rate,
        selection: if args.all {
            ReplaySelection::All
        } else {
            ReplaySelection::Inputs
        },
        looping: args.looping,
        remap_session: args.remap_session,
        namespace: if args.live {
            Namespace::Live
        } else {
            Namespace::Replay
        },
    };
    let session = zenoh.open().await?;
    let bus = Bus::new(session.clone(), crate::producer("same-replay"));
    let agent = args.agent_id.unwrap_or_else(AgentId::random);
    let _token = liveliness::declare(&session, AgentRole::Replay, &agent).await?;
    let replay = Replay::new(&messages, options);
    tokio::time::sleep(std::time::Duration::from_millis(args.start_after_ms)).await;
    eprintln!(
        "replaying {} messages per pass ({} left out) from {}",
        replay.len(),
        replay.skipped(),
        args.file.display()
    );
    let published = tokio::select! {
        n = publish(&bus, replay) => n?,
        () = shutdown::signal() => None,
    };
    if let Some(n) = published {
        println!("published {n} messages");
    }
    crate::runtime::close(session).await?;
    Ok(ExitCode::SUCCESS)
}

/// Publishes every item after its delay; returns how many.
async fn publish(bus: &Bus, replay: Replay<'_>) -> anyhow::Result<Option<u64>> {
    let mut n = 0;
    for item in replay {
        if !item.delay.is_zero() {
            tokio::time::sleep(item.delay).await;
        }
        bus.put_raw(&item.key.to_string(), item.payload.into_owned())
            .await?;
        n += 1;
    }
    Ok(Some(n))
}
