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
