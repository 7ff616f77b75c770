//! Benchmarks: each measurement is a library call returning figures, so `facemorph bench` can run
//! it in a child process (peak memory per run) and print tables with ratios against the CPU twin.

pub mod prior;
pub mod register;

/// Peak resident memory of this process (VmHWM), in MiB.
pub fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// The machine a benchmark ran on: CPU model, threads and the GPU device (or none).
pub fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let gpu = crate::gpu::context().map_or("none (CPU twins)".to_string(), |c| c.describe());
    format!(
        "{cpu}, {} threads; GPU: {gpu}",
        std::thread::available_parallelism().map_or(1, |n| n.get())
    )
}

/// Runs `exe ARGS…` (this crate's `facemorph` binary, answering a hidden `--one…` bench flag) and
/// returns the fields of the `BENCH …` line it prints; on failure, its last line of stderr.
pub fn child(mut cmd: std::process::Command) -> crate::Result<Vec<String>> {
    let out = cmd
        .output()
        .map_err(|e| crate::Error::msg(format!("bench child failed: {e}")))?;
    let text = String::from_utf8_lossy(&out.stdout);
    match text.lines().find(|l| l.starts_with("BENCH ")) {
        Some(line) => Ok(line
            .split_whitespace()
            .skip(1)
            .map(str::to_string)
            .collect()),
        None => Err(crate::Error::msg(
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("no output")
                .to_string(),
        )),
    }
}

/// The fields of a `BENCH` line as numbers (NaN where one does not parse).
pub fn numbers(f: &[String]) -> Vec<f64> {
    f.iter().map(|v| v.parse().unwrap_or(f64::NAN)).collect()
}
