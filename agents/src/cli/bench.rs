//! `same bench <what>`: benchmarks that need the agents (Zenoh, the recorder). Each reports
//! ratios against a baseline measured in the same run.
//!
//! - `same bench record [--seconds S] [--json]`: recorder throughput with depth-sized camera
//!   frames (640x480 16-bit depth, 614,400 bytes, at 30 Hz) plus one of each pipeline message
//!   per second, all **synthetic**. Three figures: raw file-write speed of the same payload
//!   bytes (the baseline); the recorder's write path (decode, validate, zstd, file) as fast
//!   as it goes, as a ratio to the baseline, unsigned and signed (hash chain and Ed25519
//!   checkpoints), interleaved over [`SIGNING_ROUNDS`] rounds each in the same run (which goes
//!   first alternates), with the signed/unsigned throughput ratio and the hash chain's own
//!   speed over the same payloads; and the recorder agent over real loopback Zenoh
//!   at 30 Hz for S seconds, with the messages published and recorded (zero loss expected).
//! - `same bench fuzz --target T --iterations N --seed S`: see [`super::bench_fuzz`].

use std::fs::File;
use std::io::{BufWriter, Write as _};
use std::path::Path;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use same_recordings::{
    RecorderKey, RecordingReader, RotatingWriter, RotationPolicy, WriterOptions,
};
use same_schemas::{
    AgentId, AnyMessage, Bytes, CameraFrame, ImageData, ImageFormat, KeyFilter, MessageId,
    MessageKey, MessageKind, PixelEncoding, examples,
};

use crate::recorder::{self, RecorderConfig};
use crate::runtime::{Bus, Mode, ZenohArgs};

/// Options of `same bench`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub what: BenchCommand,
}

/// The benchmarks.
#[derive(Debug, clap::Subcommand)]
pub enum BenchCommand {
    /// Recorder throughput with depth-sized camera frames (synthetic).
    Record(RecordArgs),
    /// Complaint-to-probe latency over loopback with the agents as processes, and their memory.
    E2e(super::bench_e2e::E2eArgs),
    /// The decoders on mutated valid inputs, in child processes under RLIMIT_AS.
    Fuzz(super::bench_fuzz::FuzzArgs),
    /// One fuzz worker (started by `same bench fuzz`).
    #[command(hide = true)]
    FuzzWorker(super::bench_fuzz::WorkerArgs),
}

/// Options of `same bench record`.
#[derive(Debug, clap::Args)]
pub struct RecordArgs {
    /// Seconds of 30 Hz camera frames over Zenoh.
    #[arg(long, default_value_t = 10)]
    pub seconds: u64,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Rounds of the unsigned and the signed write path, interleaved; each figure is the median.
pub const SIGNING_ROUNDS: usize = 7;

/// Depth frame size: 640x480 pixels, 16-bit.
const WIDTH: u32 = 640;
const HEIGHT: u32 = 480;
/// Camera rate, frames per second.
const HZ: u64 = 30;

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    match &args.what {
        BenchCommand::Record(a) => record(a),
        BenchCommand::E2e(a) => super::bench_e2e::run(a),
        BenchCommand::Fuzz(a) => super::bench_fuzz::run(a),
        BenchCommand::FuzzWorker(a) => super::bench_fuzz::run_worker(a),
    }
}

/// The payloads of `seconds` of traffic, in order: 30 camera frames and one of each pipeline
/// message per second, as (key, JSON bytes).
fn traffic(seconds: u64) -> anyhow::Result<Vec<(String, Vec<u8>)>> {
    let route = examples::route();
    let AnyMessage::Camera(template) = examples::example(MessageKind::Camera, &route) else {
        anyhow::bail!("the camera example is not a camera frame");
    };
    let camera_key = MessageKey::for_route(&route, MessageKind::Camera).to_string();
    let pipeline: Vec<AnyMessage> = examples::all(&route)
        .into_iter()
        .filter(|m| m.kind() != MessageKind::Camera)
        .collect();
    let mut out = Vec::new();
    for s in 0..seconds {
        for f in 0..HZ {
            let i = s * HZ + f;
            let mut frame: CameraFrame = (*template).clone();
            frame.envelope.message_id = MessageId::new(format!("cam-{i}"))?;
            frame.envelope.publish_time_ns += i * 1_000_000_000 / HZ;
            frame.intrinsics.width = WIDTH;
            frame.intrinsics.height = HEIGHT;
            frame.intrinsics.cx = f64::from(WIDTH) / 2.0;
            frame.intrinsics.cy = f64::from(HEIGHT) / 2.0;
            // A synthetic depth ramp (mm), different in every frame.
            let depth: Vec<u8> = (0..WIDTH * HEIGHT)
                .flat_map(|p| (((p as u64 + i) % 4000) as u16 + 500).to_le_bytes())
                .collect();
            frame.depth = ImageData::Raw {
                encoding: PixelEncoding::Depth16Mm,
                width: WIDTH,
                height: HEIGHT,
                data: Bytes(depth),
            };
            frame.rgb = ImageData::Compressed {
                format: ImageFormat::Jpeg,
                data: Bytes(vec![0xff; 1024]),
            };
            out.push((camera_key.clone(), AnyMessage::from(frame).encode()?));
        }
        for m in &pipeline {
            let mut m = m.clone();
            m.envelope_mut().message_id = MessageId::new(format!("{}-{s}", m.kind()))?;
            let key = MessageKey::for_route(&route, m.kind()).to_string();
            out.push((key, m.encode()?));
        }
    }
    Ok(out)
}

/// MB (1e6 bytes) per second.
fn mb_per_s(bytes: u64, elapsed: Duration) -> f64 {
    bytes as f64 / 1e6 / elapsed.as_secs_f64().max(1e-9)
}

fn record(args: &RecordArgs) -> anyhow::Result<ExitCode> {
    let seconds = args.seconds.max(1);
    let traffic = traffic(seconds)?;
    let bytes: u64 = traffic.iter().map(|(_, p)| p.len() as u64).sum();
    let dir = std::env::temp_dir().join(format!("same-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;

    // Baseline: the same bytes straight to a file, synced.
    let t = Instant::now();
    {
        let mut f = BufWriter::new(File::create(dir.join("raw.bin"))?);
        for (_, p) in &traffic {
            f.write_all(p)?;
        }
        f.into_inner().map_err(|e| e.into_error())?.sync_all()?;
    }
    let raw = t.elapsed();

    // The recorder's write path, as fast as it goes: unsigned and signed, interleaved so
    // that both see the same machine load.
    let key = RecorderKey::generate()?;
    let mut unsigned_times = Vec::new();
    let mut signed_times = Vec::new();
    for round in 0..SIGNING_ROUNDS {
        // Alternate which goes first, so that neither always runs on a warmer machine.
        let order = if round % 2 == 0 {
            [false, true]
        } else {
            [true, false]
        };
        for signed in order {
            let sub = dir.join(format!("direct-{round}-{signed}"));
            let t = Instant::now();
            let files = write_path(&sub, &traffic, signed.then(|| key.clone()))?;
            let elapsed = t.elapsed();
            anyhow::ensure!(
                count(&files)? == traffic.len() as u64,
                "the write path lost messages"
            );
            if signed {
                for f in &files {
                    let check = same_recordings::integrity::check_file(f, &[key.public()])?;
                    anyhow::ensure!(
                        check.verdict() == same_recordings::integrity::Verdict::Pass,
                        "the signed bench recording does not verify: {:?}",
                        check.lines()
                    );
                }
                signed_times.push(elapsed);
            } else {
                unsigned_times.push(elapsed);
            }
            std::fs::remove_dir_all(&sub)?;
        }
    }
    let direct = median(&mut unsigned_times);
    let signed = median(&mut signed_times);
    // The hash chain alone over the same payloads: what signing adds to the CPU work.
    let t = Instant::now();
    let mut chain = same_recordings::hashchain::HashChain::new();
    for (i, (_, payload)) in traffic.iter().enumerate() {
        chain.push(&same_recordings::hashchain::ChainRecord::Message {
            channel_id: 1,
            sequence: i as u32,
            log_time: i as u64,
            publish_time: i as u64,
            data: payload,
        });
    }
    std::hint::black_box(chain.head());
    let hashing = t.elapsed();
    let signed_ratio = direct.as_secs_f64() / signed.as_secs_f64().max(1e-9);

    // The recorder agent over loopback Zenoh at 30 Hz.
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let (published, recorded, live) = runtime.block_on(over_zenoh(
        &dir.join("zenoh"),
        &traffic,
        traffic.len() as u64 / seconds,
    ))?;
    std::fs::remove_dir_all(&dir)?;

    let result = serde_json::json!({
        "data": "synthetic: 640x480 16-bit depth frames (614400 bytes raw, base64 in JSON) at 30 Hz, plus one of each pipeline message per second",
        "seconds": seconds,
        "messages": traffic.len(),
        "payload_mb": bytes as f64 / 1e6,
        "raw_write_mb_s": mb_per_s(bytes, raw),
        "write_path_mb_s": mb_per_s(bytes, direct),
        "write_path_ratio_to_raw": raw.as_secs_f64() / direct.as_secs_f64().max(1e-9),
        "signing_rounds": SIGNING_ROUNDS,
        "signed_write_path_mb_s": mb_per_s(bytes, signed),
        "signed_to_unsigned_throughput": signed_ratio,
        "signing_cost_percent": (1.0 - signed_ratio) * 100.0,
        "hash_chain_alone_mb_s": mb_per_s(bytes, hashing),
        "zenoh_published": published,
        "zenoh_recorded": recorded,
        "zenoh_lost": published.saturating_sub(recorded),
        "zenoh_sustained_mb_s": mb_per_s(bytes, live),
        "zenoh_offered_mb_s": bytes as f64 / 1e6 / seconds as f64,
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&result)?);
    } else {
        println!(
            "recorder bench (synthetic depth frames), {} s, {} messages, {:.1} MB of JSON",
            seconds,
            traffic.len(),
            bytes as f64 / 1e6
        );
        println!(
            "  raw file write      {:>8.1} MB/s (baseline)",
            mb_per_s(bytes, raw)
        );
        println!(
            "  recorder write path {:>8.1} MB/s ({:.2}x raw)",
            mb_per_s(bytes, direct),
            raw.as_secs_f64() / direct.as_secs_f64().max(1e-9)
        );
        println!(
            "  signed write path   {:>8.1} MB/s ({:.3}x unsigned: signing costs {:.1} % of throughput; medians of {SIGNING_ROUNDS} interleaved rounds)",
            mb_per_s(bytes, signed),
            signed_ratio,
            (1.0 - signed_ratio) * 100.0
        );
        println!(
            "  hash chain alone    {:>8.1} MB/s (SHA-256 over the same payloads)",
            mb_per_s(bytes, hashing)
        );
        println!(
            "  over Zenoh at 30 Hz {:>8.1} MB/s sustained; {published} published, {recorded} recorded, {} lost",
            mb_per_s(bytes, live),
            published.saturating_sub(recorded)
        );
    }
    Ok(if published == recorded {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// The median of `times`.
fn median(times: &mut [Duration]) -> Duration {
    times.sort();
    times.get(times.len() / 2).copied().unwrap_or_default()
}

/// Records the traffic through a [`RotatingWriter`] as the recorder does (signed with `key`
/// when given); returns the files written.
fn write_path(
    dir: &Path,
    traffic: &[(String, Vec<u8>)],
    key: Option<RecorderKey>,
) -> anyhow::Result<Vec<std::path::PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let config = bench_config(dir);
    let policy = RotationPolicy {
        dir: dir.to_path_buf(),
        prefix: config.prefix.clone(),
        max_file_bytes: config.max_file_bytes,
        idle_close_ns: u64::MAX,
    };
    let mut w = RotatingWriter::new(
        policy,
        recorder::metadata(&config),
        WriterOptions::default(),
        None,
    )?
    .with_signing_key(key);
    for (i, (key, payload)) in traffic.iter().enumerate() {
        w.write_received(key, payload, 1_765_000_000_000_000_000 + i as u64)?;
    }
    Ok(w.finish()?)
}

fn bench_config(dir: &Path) -> RecorderConfig {
    RecorderConfig {
        keyexpr: KeyFilter::all().to_string(),
        out_dir: dir.to_path_buf(),
        prefix: "bench".into(),
        max_file_bytes: u64::MAX,
        idle_close: recorder::IDLE_CLOSE,
        scenes: false,
        agent: AgentId::random(),
        signing_key: None,
    }
}

fn count(files: &[std::path::PathBuf]) -> anyhow::Result<u64> {
    let mut n = 0;
    for f in files {
        n += RecordingReader::open(f)?.summary().messages;
    }
    Ok(n)
}

/// Publishes the traffic at its rate to a recorder agent over loopback Zenoh; returns
/// (published, recorded, elapsed from the first publish to the recorder's finish).
/// `per_second` messages go out per second, evenly spaced.
async fn over_zenoh(
    dir: &Path,
    traffic: &[(String, Vec<u8>)],
    per_second: u64,
) -> anyhow::Result<(u64, u64, Duration)> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let rec = ZenohArgs::loopback(Mode::Peer, &[], std::slice::from_ref(&endpoint))
        .open()
        .await?;
    let tx = ZenohArgs::loopback(Mode::Peer, std::slice::from_ref(&endpoint), &[])
        .open()
        .await?;
    let rec_bus = Bus::new(rec.clone(), crate::producer("same-bench"));
    let tx_bus = Bus::new(tx.clone(), crate::producer("same-bench"));
    let config = bench_config(dir);
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let recording = tokio::spawn(async move {
        recorder::run(&rec_bus, &config, async {
            let _ = stop_rx.await;
        })
        .await
    });
    tokio::time::sleep(Duration::from_millis(500)).await;
    let period = Duration::from_nanos(1_000_000_000 / per_second.max(1));
    let mut tick = tokio::time::interval(period);
    let start = Instant::now();
    let mut published = 0;
    for (key, payload) in traffic {
        tick.tick().await;
        tx_bus.put_raw(key, payload.clone()).await?;
        published += 1;
    }
    // Let the last samples arrive, then stop the recorder.
    tokio::time::sleep(Duration::from_millis(500)).await;
    let _ = stop_tx.send(());
    let report = recording.await??;
    let elapsed = start.elapsed();
    crate::runtime::close(tx).await?;
    crate::runtime::close(rec).await?;
    Ok((published, count(&report.files)?, elapsed))
}
