//! Opening a Zenoh session from a json5 config file, environment variables or flags.
//!
//! Precedence: flags over environment variables (`SAME_ZENOH_*`) over the config file
//! (`--zenoh-config`, or `SAME_ZENOH_CONFIG`) over Zenoh's defaults. `--loopback` is the
//! one flag for tests and the demo: multicast scouting off, and unless other endpoints are
//! given, listening on `tcp/127.0.0.1:0` (an ephemeral port).
//!
//! Every session's `transport/link/rx/max_message_size` (the largest message Zenoh
//! reassembles) is [`MAX_MESSAGE_SIZE`], derived from `same_schemas::limits`, unless its
//! config file sets another value; a value below the largest valid message is refused.

use std::path::PathBuf;

use anyhow::Context as _;
use same_schemas::limits;

/// Zenoh's key for the largest message a link reassembles, bytes (Zenoh's default: 1 GiB).
pub const MAX_MESSAGE_SIZE_KEY: &str = "transport/link/rx/max_message_size";

/// Room for Zenoh's framing around a payload (key expression, encoding, timestamp, source
/// info, attachment), bytes.
pub const ZENOH_FRAMING_BYTES: usize = 64 * 1024;

/// SAMe's `transport/link/rx/max_message_size`: the largest valid message
/// ([`limits::MAX_MESSAGE_BYTES`], a camera frame with two 64 MiB compressed images as base64)
/// and Zenoh's framing, rounded up to a MiB: 175 MiB (183 500 800 bytes). Every config under
/// `deploy/zenoh` sets it, and `same deploy check` checks it.
pub const MAX_MESSAGE_SIZE: usize =
    (limits::MAX_MESSAGE_BYTES + ZENOH_FRAMING_BYTES).next_multiple_of(1024 * 1024);

/// Zenoh's own default `max_message_size`, which a config that does not set one has.
const ZENOH_DEFAULT_MAX_MESSAGE_SIZE: usize = 1 << 30;

/// The config's `transport/link/rx/max_message_size`, bytes.
pub fn max_message_size(config: &zenoh::Config) -> anyhow::Result<usize> {
    let text = config
        .get_json(MAX_MESSAGE_SIZE_KEY)
        .map_err(|e| anyhow::anyhow!("reading Zenoh `{MAX_MESSAGE_SIZE_KEY}`: {e}"))?;
    text.trim()
        .parse()
        .with_context(|| format!("Zenoh `{MAX_MESSAGE_SIZE_KEY}` is `{text}`, not a size"))
}

/// Refuses a `max_message_size` that would drop valid messages.
pub fn check_max_message_size(size: usize) -> anyhow::Result<()> {
    anyhow::ensure!(
        size >= limits::MAX_MESSAGE_BYTES,
        "Zenoh `{MAX_MESSAGE_SIZE_KEY}` is {size} bytes, less than the largest valid message \
         ({} bytes, same_schemas::limits::MAX_MESSAGE_BYTES): set it to {MAX_MESSAGE_SIZE}",
        limits::MAX_MESSAGE_BYTES
    );
    Ok(())
}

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
        match max_message_size(&config)? {
            ZENOH_DEFAULT_MAX_MESSAGE_SIZE => {
                config
                    .insert_json5(MAX_MESSAGE_SIZE_KEY, &MAX_MESSAGE_SIZE.to_string())
                    .map_err(|e| anyhow::anyhow!("setting Zenoh `{MAX_MESSAGE_SIZE_KEY}`: {e}"))?;
            }
            size => check_max_message_size(size)?,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_max_message_size_holds_the_largest_message_and_framing() {
        assert_eq!(MAX_MESSAGE_SIZE, 183_500_800);
        const {
            assert!(MAX_MESSAGE_SIZE >= limits::MAX_MESSAGE_BYTES + ZENOH_FRAMING_BYTES);
            // Smaller than Zenoh's default, which `to_config` takes for "not set".
            assert!(MAX_MESSAGE_SIZE < ZENOH_DEFAULT_MAX_MESSAGE_SIZE);
        }
    }

    #[test]
    fn sessions_get_the_max_message_size_unless_their_file_sets_one() {
        let config = ZenohArgs::loopback(Mode::Peer, &[], &[])
            .to_config()
            .expect("config");
        assert_eq!(max_message_size(&config).expect("size"), MAX_MESSAGE_SIZE);

        let dir = tempfile::tempdir().expect("tempdir");
        let file = |size: usize| {
            let path = dir.path().join(format!("z{size}.json5"));
            std::fs::write(
                &path,
                format!("{{ mode: \"peer\", transport: {{ link: {{ rx: {{ max_message_size: {size} }} }} }} }}"),
            )
            .expect("write");
            ZenohArgs {
                zenoh_config: Some(path),
                ..Default::default()
            }
            .to_config()
        };
        let larger = MAX_MESSAGE_SIZE + (1 << 20);
        let config = file(larger).expect("a larger limit is kept");
        assert_eq!(max_message_size(&config).expect("size"), larger);
        let err = file(64 * 1024 * 1024).expect_err("64 MiB would drop valid camera frames");
        assert!(
            format!("{err:#}").contains("less than the largest valid message"),
            "{err:#}"
        );
    }
}
