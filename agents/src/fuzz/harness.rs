//! The supervisor and its workers. Decoders run in child processes (`same bench
//! fuzz-worker`), each under an address-space limit (`RLIMIT_AS`), so an abort or an
//! allocation failure kills only the worker. The supervisor mutates seeds, sends each input
//! to a worker and waits at most the watchdog's timeout for its verdict; a worker that dies
//! or hangs is killed, its input saved, and a fresh worker started.
//!
//! The pipe protocol: the supervisor writes `u32` little-endian length, `u32` seed index,
//! then the input; the worker answers one byte, `a` accepted, `r` refused, or `p` followed
//! by a `u32` length and the panic message.

use std::io::{BufReader, BufWriter, Read, Write};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, Command, ExitStatus, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sha2::{Digest, Sha256};

use super::mutate::{mutate_bytes, mutate_json};
use super::targets::{self, Target, Verdict};

/// How a run goes.
#[derive(Debug, Clone)]
pub struct FuzzOptions {
    pub target: Target,
    pub iterations: u64,
    /// RNG seed: the same seed gives the same inputs.
    pub seed: u64,
    /// A worker whose verdict takes longer is killed and counted as a timeout.
    pub timeout: Duration,
    /// Each worker's `RLIMIT_AS`, bytes.
    pub memory_limit_bytes: u64,
    /// Where crashing and hanging inputs are saved (`<dir>/<target>/<sha256>.bin`).
    pub crash_dir: PathBuf,
    /// The BlazePose models' parent directory (TFLite seeds).
    pub models_dir: PathBuf,
    /// The `same` binary the workers run.
    pub worker_exe: PathBuf,
}

/// What a run found.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct FuzzReport {
    pub target: String,
    pub seed: u64,
    pub seeds: usize,
    pub iterations: u64,
    pub accepted: u64,
    pub refused: u64,
    pub panics: u64,
    /// Workers that died (signal, abort, allocation failure, any exit).
    pub aborts: u64,
    /// Inputs whose verdict took longer than the watchdog's timeout.
    pub timeouts: u64,
    /// Slowest verdict, ms.
    pub slowest_ms: f64,
    pub seconds: f64,
    pub inputs_per_second: f64,
    /// Highest peak resident set (`VmHWM`) of any worker, bytes.
    pub peak_rss_bytes: u64,
    /// Workers started (1 plus one per crash or hang).
    pub workers_started: u64,
    /// Inputs saved under the crash directory.
    pub saved: Vec<PathBuf>,
}

/// A running worker.
struct Worker {
    child: Child,
    stdin: BufWriter<ChildStdin>,
    replies: Receiver<Reply>,
}

/// A worker's answer, read on its own thread.
enum Reply {
    Verdict(u8),
    Panic(String),
}

impl Worker {
    fn start(options: &FuzzOptions) -> anyhow::Result<Worker> {
        let mut child = Command::new(&options.worker_exe)
            .args([
                "bench",
                "fuzz-worker",
                "--target",
                &options.target.to_string(),
                "--memory-limit-bytes",
                &options.memory_limit_bytes.to_string(),
            ])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()?;
        let stdin = child
            .stdin
            .take()
            .ok_or_else(|| anyhow::anyhow!("worker without stdin"))?;
        let stdout = child
            .stdout
            .take()
            .ok_or_else(|| anyhow::anyhow!("worker without stdout"))?;
        let (tx, replies) = mpsc::channel();
        std::thread::spawn(move || {
            let mut out = BufReader::new(stdout);
            let mut byte = [0u8; 1];
            while out.read_exact(&mut byte).is_ok() {
                let reply = if byte[0] == b'p' {
                    let mut len = [0u8; 4];
                    if out.read_exact(&mut len).is_err() {
                        break;
                    }
                    let mut text = vec![0; u32::from_le_bytes(len) as usize];
                    if out.read_exact(&mut text).is_err() {
                        break;
                    }
                    Reply::Panic(String::from_utf8_lossy(&text).into_owned())
                } else {
                    Reply::Verdict(byte[0])
                };
                if tx.send(reply).is_err() {
                    break;
                }
            }
        });
        Ok(Worker {
            child,
            stdin: BufWriter::new(stdin),
            replies,
        })
    }

    fn send(&mut self, input: &[u8], seed_index: usize) -> std::io::Result<()> {
        self.stdin.write_all(&(input.len() as u32).to_le_bytes())?;
        self.stdin.write_all(&(seed_index as u32).to_le_bytes())?;
        self.stdin.write_all(input)?;
        self.stdin.flush()
    }

    fn peak_rss(&self) -> Option<u64> {
        crate::memory::peak_resident_bytes(self.child.id())
    }

    fn kill(mut self) -> Option<ExitStatus> {
        let _ = self.child.kill();
        self.child.wait().ok()
    }

    fn finish(mut self) -> Option<ExitStatus> {
        drop(self.stdin);
        self.child.wait().ok()
    }
}

/// Runs `options.iterations` mutated inputs through `options.target` in workers.
pub fn run(options: &FuzzOptions, mut progress: impl FnMut(u64)) -> anyhow::Result<FuzzReport> {
    let seeds = targets::seeds(options.target, &options.models_dir)?;
    anyhow::ensure!(!seeds.is_empty(), "no seed for {}", options.target);
    let json_seeds: Vec<serde_json::Value> = if options.target.is_json() {
        seeds
            .iter()
            .map(|s| serde_json::from_slice(s))
            .collect::<Result<_, _>>()?
    } else {
        Vec::new()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let mut report = FuzzReport {
        target: options.target.to_string(),
        seed: options.seed,
        seeds: seeds.len(),
        ..FuzzReport::default()
    };
    let mut worker = Worker::start(options)?;
    report.workers_started = 1;
    let started = Instant::now();
    for i in 0..options.iterations {
        let seed_index = targets::pick_seed(options.target, &mut rng, seeds.len());
        // One input in 64 is the seed itself: the decoder must still accept it.
        let input = if i % 64 == 0 {
            seeds[seed_index].clone()
        } else if options.target.is_json() {
            mutate_json(&mut rng, &json_seeds[seed_index])
        } else {
            mutate_bytes(&mut rng, &seeds[seed_index], &seeds)
        };
        let sent = Instant::now();
        let outcome = match worker.send(&input, seed_index) {
            Ok(()) => worker.replies.recv_timeout(options.timeout),
            Err(_) => Err(RecvTimeoutError::Disconnected),
        };
        let ms = sent.elapsed().as_secs_f64() * 1e3;
        report.slowest_ms = report.slowest_ms.max(ms);
        let mut restart = false;
        match outcome {
            Ok(Reply::Verdict(b'a')) => report.accepted += 1,
            Ok(Reply::Verdict(_)) => report.refused += 1,
            Ok(Reply::Panic(message)) => {
                report.panics += 1;
                report
                    .saved
                    .push(save(options, "panic", &input, Some(message.as_str()))?);
            }
            Err(RecvTimeoutError::Timeout) => {
                report.timeouts += 1;
                report.saved.push(save(options, "timeout", &input, None)?);
                restart = true;
            }
            Err(RecvTimeoutError::Disconnected) => {
                report.aborts += 1;
                report.saved.push(save(options, "abort", &input, None)?);
                restart = true;
            }
        }
        if restart || i % 4096 == 4095 {
            if let Some(rss) = worker.peak_rss() {
                report.peak_rss_bytes = report.peak_rss_bytes.max(rss);
            }
        }
        if restart {
            worker.kill();
            worker = Worker::start(options)?;
            report.workers_started += 1;
        }
        report.iterations += 1;
        if i % 1024 == 1023 {
            progress(i + 1);
        }
    }
    if let Some(rss) = worker.peak_rss() {
        report.peak_rss_bytes = report.peak_rss_bytes.max(rss);
    }
    worker.finish();
    report.seconds = started.elapsed().as_secs_f64();
    report.inputs_per_second = report.iterations as f64 / report.seconds.max(1e-9);
    Ok(report)
}

/// Saves a crashing or hanging input as `<crash_dir>/<target>/<kind>-<sha256 prefix>.bin`
/// (and the panic message beside it).
fn save(
    options: &FuzzOptions,
    kind: &str,
    input: &[u8],
    message: Option<&str>,
) -> anyhow::Result<PathBuf> {
    let dir = options.crash_dir.join(options.target.to_string());
    std::fs::create_dir_all(&dir)?;
    let digest = hex::encode(&Sha256::digest(input)[..8]);
    let path = dir.join(format!("{kind}-{digest}.bin"));
    std::fs::write(&path, input)?;
    if let Some(message) = message {
        std::fs::write(path.with_extension("txt"), message)?;
    }
    Ok(path)
}

/// The worker's loop: limit the address space, then decode inputs from stdin until it
/// closes, answering each on stdout.
pub fn worker(target: Target, memory_limit_bytes: u64) -> anyhow::Result<()> {
    limit_address_space(memory_limit_bytes)?;
    // Panics are reported on the pipe with their location, not printed.
    static LAST_PANIC: std::sync::Mutex<String> = std::sync::Mutex::new(String::new());
    std::panic::set_hook(Box::new(|info| {
        if let Ok(mut last) = LAST_PANIC.lock() {
            *last = info.to_string();
        }
    }));
    let mut stdin = BufReader::new(std::io::stdin().lock());
    let mut stdout = std::io::stdout().lock();
    let mut head = [0u8; 8];
    let mut input = Vec::new();
    loop {
        if stdin.read_exact(&mut head).is_err() {
            return Ok(());
        }
        let len = u32::from_le_bytes([head[0], head[1], head[2], head[3]]) as usize;
        let seed_index = u32::from_le_bytes([head[4], head[5], head[6], head[7]]) as usize;
        input.resize(len, 0);
        stdin.read_exact(&mut input)?;
        let verdict = std::panic::catch_unwind(|| targets::decode(target, &input, seed_index));
        match verdict {
            Ok(Verdict::Accepted) => stdout.write_all(b"a")?,
            Ok(Verdict::Refused) => stdout.write_all(b"r")?,
            Err(_) => {
                let message = LAST_PANIC
                    .lock()
                    .map(|m| m.clone())
                    .unwrap_or_else(|_| "a panic".into());
                stdout.write_all(b"p")?;
                stdout.write_all(&(message.len() as u32).to_le_bytes())?;
                stdout.write_all(message.as_bytes())?;
            }
        }
        stdout.flush()?;
    }
}

/// Sets this process's `RLIMIT_AS` (soft and hard) to `bytes`.
pub fn limit_address_space(bytes: u64) -> anyhow::Result<()> {
    use nix::sys::resource::{Resource, setrlimit};
    setrlimit(Resource::RLIMIT_AS, bytes, bytes)
        .map_err(|e| anyhow::anyhow!("setting RLIMIT_AS to {bytes} bytes: {e}"))
}

/// The default crash directory: `fuzz-crashes` under the system's temporary directory.
pub fn default_crash_dir() -> PathBuf {
    std::env::temp_dir().join("same-fuzz-crashes")
}
