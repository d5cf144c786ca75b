//! Resident memory of a process, for the benchmarks and tests that bound it.

/// The resident set size of process `pid`, bytes, from Linux `/proc/<pid>/status`; `None`
/// where that cannot be read (another OS, or the process is gone).
pub fn resident_bytes(pid: u32) -> Option<u64> {
    status_bytes(pid, "VmRSS:")
}

/// The peak resident set size (high-water mark) of process `pid`, bytes, from Linux
/// `/proc/<pid>/status` (`VmHWM`); `None` where that cannot be read.
pub fn peak_resident_bytes(pid: u32) -> Option<u64> {
    status_bytes(pid, "VmHWM:")
}

/// A `kB` field of `/proc/<pid>/status`, bytes.
fn status_bytes(pid: u32, field: &str) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let kib: u64 = status
        .lines()
        .find(|l| l.starts_with(field))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()?;
    Some(kib * 1024)
}
