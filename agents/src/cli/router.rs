//! `same router`: an in-process Zenoh router, until Ctrl-C or SIGTERM.

use std::process::ExitCode;

use crate::runtime::{Mode, ZenohArgs, shutdown};

/// Options of `same router`.
#[derive(Debug, clap::Args)]
pub struct Args {}

pub async fn run(zenoh: &ZenohArgs, _args: Args) -> anyhow::Result<ExitCode> {
    let mut zenoh = zenoh.clone();
    zenoh.mode = Some(Mode::Router);
    let session = zenoh.open().await?;
    let locators = session.info().locators().await;
    tracing::info!(zid = %session.zid(), ?locators, "router up");
    println!(
        "router {} listening on {:?}",
        session.zid(),
        locators.iter().map(ToString::to_string).collect::<Vec<_>>()
    );
    shutdown::signal().await;
    session
        .close()
        .await
        .map_err(|e| anyhow::anyhow!("closing the router: {e}"))?;
    Ok(ExitCode::SUCCESS)
}
