//! Throughput of recording (decode, validate, write), reading and recovering anatomy messages
//! (small synthetic ones: one organ mesh of 4 vertices), in memory. Run with `cargo bench -p same-recordings`.

#[path = "../tests/common/mod.rs"]
mod common;

use std::io::Cursor;
use std::time::Instant;

use same_recordings::{RecordingReader, RecordingWriter, WriterOptions, recover};
use same_schemas::MessageKind;

const T0: u64 = 1_700_000_000_000_000_000;

/// Encoded anatomy payloads, as the recorder receives them.
fn payloads(n: u64) -> Vec<Vec<u8>> {
    (0..n)
        .map(|i| {
            common::message(MessageKind::Anatomy, "s1", i, T0 + i)
                .encode()
                .expect("encodes")
        })
        .collect()
}

/// Records the payloads the way the recorder does (decode, validate, keep the bytes).
fn write(payloads: &[Vec<u8>]) -> Vec<u8> {
    let mut w = RecordingWriter::new(
        Cursor::new(Vec::new()),
        &common::metadata(),
        WriterOptions::default(),
    )
    .expect("writer");
    let key = common::key("s1", MessageKind::Anatomy).to_string();
    for (i, p) in payloads.iter().enumerate() {
        w.write_received(&key, p, T0 + i as u64 * 1_000_000)
            .expect("write");
    }
    w.finish().expect("finish").into_inner()
}

fn main() {
    let n = 20_000;
    let payloads = payloads(n);
    let payload: u64 = payloads.iter().map(|p| p.len() as u64).sum();
    let start = Instant::now();
    let file = write(&payloads);
    let t_write = start.elapsed().as_secs_f64();

    let start = Instant::now();
    let messages = RecordingReader::from_bytes(file.clone())
        .expect("reader")
        .messages()
        .expect("messages");
    let t_read = start.elapsed().as_secs_f64();
    assert_eq!(messages.len() as u64, n);

    let start = Instant::now();
    let report = recover(&file[..file.len() / 2], Cursor::new(Vec::new())).expect("recover");
    let t_recover = start.elapsed().as_secs_f64();

    let mb = payload as f64 / 1e6;
    println!(
        "{n} anatomy messages, {mb:.1} MB of JSON, file {:.1} MB",
        file.len() as f64 / 1e6
    );
    println!(
        "write   {:>9.0} msg/s {:>7.1} MB/s",
        n as f64 / t_write,
        mb / t_write
    );
    println!(
        "read    {:>9.0} msg/s {:>7.1} MB/s",
        n as f64 / t_read,
        mb / t_read
    );
    println!(
        "recover {:>9.0} msg/s (half file, {} kept)",
        report.messages_kept as f64 / t_recover,
        report.messages_kept
    );
}
