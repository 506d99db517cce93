//! Helpers shared by the benches.

/// Peak resident memory of this process so far (Linux `VmHWM`), in MB; NaN elsewhere.
pub fn peak_rss_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find(|l| l.starts_with("VmHWM:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// Waits for the write-back of everything written so far (`sync`), so that a timed run does
/// not pay for the disk writes of the frames generated before it, or of the previous run: on a
/// disk-backed filesystem that write-back slowed the first run's writes 3-4x (measured). A
/// no-op where there is no `sync` command.
#[allow(dead_code)] // not every bench writes to disk before timing
pub fn settle() {
    let _ = std::process::Command::new("sync").status();
}
