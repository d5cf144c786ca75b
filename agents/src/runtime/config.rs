//! Opening a Zenoh session from a json5 config file, environment variables or flags.
//!
//! Precedence: flags over environment variables (`SAME_ZENOH_*`) over the config file
//! (`--zenoh-config`, or `SAME_ZENOH_CONFIG`) over Zenoh's defaults. `--loopback` is the
//! one flag for tests and the demo: multicast scouting off, and unless other endpoints are
//! given, listening on `tcp/127.0.0.1:0` (an ephemeral port).

use std::path::PathBuf;

use anyhow::Context as _;

/// The Zenoh session modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Mode {
    #[default]
    Peer,
    Client,
    Router,
}

impl Mode {
    fn as_str(self) -> &'static str {
        match self {
            Mode::Peer => "peer",
            Mode::Client => "client",
            Mode::Router => "router",
        }
    }
}

/// Session options shared by every `same` subcommand that talks Zenoh.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ZenohArgs {
    /// Zenoh json5 configuration file.
    #[arg(long, env = "SAME_ZENOH_CONFIG", value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// Session mode (overrides the file).
    #[arg(long, env = "SAME_ZENOH_MODE", value_enum)]
    pub mode: Option<Mode>,
    /// Endpoint to connect to, e.g. `tcp/127.0.0.1:7447` (repeatable).
    #[arg(long, env = "SAME_ZENOH_CONNECT", value_delimiter = ',')]
    pub connect: Vec<String>,
    /// Endpoint to listen on, e.g. `tcp/0.0.0.0:7447` (repeatable).
    #[arg(long, env = "SAME_ZENOH_LISTEN", value_delimiter = ',')]
    pub listen: Vec<String>,
    /// Turn multicast scouting off (peers then meet only through `--connect`).
    #[arg(long, env = "SAME_ZENOH_NO_MULTICAST")]
    pub no_multicast: bool,
    /// Loopback only: multicast scouting off and, without `--listen`, listen on
    /// `tcp/127.0.0.1:0`.
    #[arg(long, env = "SAME_ZENOH_LOOPBACK")]
    pub loopback: bool,
}

impl ZenohArgs {
    /// Loopback options that connect to `connect` (if any) in `mode`.
    pub fn loopback(mode: Mode, connect: &[String], listen: &[String]) -> Self {
        Self {
            zenoh_config: None,
            mode: Some(mode),
            connect: connect.to_vec(),
            listen: listen.to_vec(),
            no_multicast: true,
            loopback: true,
        }
    }

    /// The Zenoh configuration these options describe.
    pub fn to_config(&self) -> anyhow::Result<zenoh::Config> {
        let mut config = match &self.zenoh_config {
            Some(path) => zenoh::Config::from_file(path)
                .map_err(|e| anyhow::anyhow!("{e}"))
                .with_context(|| format!("reading Zenoh config {}", path.display()))?,
            None => zenoh::Config::default(),
        };
        let mut set = |key: &str, value: String| {
            config
                .insert_json5(key, &value)
                .map_err(|e| anyhow::anyhow!("setting Zenoh `{key}` to {value}: {e}"))
        };
        if let Some(mode) = self.mode {
            set("mode", format!("\"{}\"", mode.as_str()))?;
        }
        if !self.connect.is_empty() {
            set("connect/endpoints", serde_json::to_string(&self.connect)?)?;
        }
        let listen = if self.listen.is_empty() && self.loopback {
            vec!["tcp/127.0.0.1:0".to_owned()]
        } else {
            self.listen.clone()
        };
        if !listen.is_empty() {
            set("listen/endpoints", serde_json::to_string(&listen)?)?;
        }
        if self.no_multicast || self.loopback {
            set("scouting/multicast/enabled", "false".into())?;
        }
        Ok(config)
    }

    /// Opens a session.
    pub async fn open(&self) -> anyhow::Result<zenoh::Session> {
        let config = self.to_config()?;
        zenoh::open(config)
            .await
            .map_err(|e| anyhow::anyhow!("opening the Zenoh session: {e}"))
    }
}

/// Closes a session, flushing what it still holds.
pub async fn close(session: zenoh::Session) -> anyhow::Result<()> {
    session
        .close()
        .await
        .map_err(|e| anyhow::anyhow!("closing the Zenoh session: {e}"))
}
