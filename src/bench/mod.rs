//! Benchmarks: each measurement is a library call returning figures, so `facemorph bench` can run
//! it in a child process (peak memory per run) and print tables with ratios against the CPU twin.

pub mod correspondence;
pub mod fit;
pub mod ict_model;
pub mod landmarks;
pub mod prior;
pub mod register;
pub mod render;
pub mod render_pipeline;
pub mod scan_fit;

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

/// CPU time so far, in clock ticks: (all processes' busy time from /proc/stat, this process's
/// user + system time from /proc/self/stat); None where /proc is not there.
pub fn cpu_ticks() -> Option<(u64, u64)> {
    let all = std::fs::read_to_string("/proc/stat").ok()?;
    let v: Vec<u64> = all
        .lines()
        .next()?
        .split_whitespace()
        .skip(1)
        .filter_map(|x| x.parse().ok())
        .collect();
    // user nice system idle iowait irq softirq steal …: busy is all but idle and iowait.
    let busy = v.iter().take(8).sum::<u64>() - v.get(3)? - v.get(4)?;
    let own = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = own.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let (utime, stime): (u64, u64) = (f.get(11)?.parse().ok()?, f.get(12)?.parse().ok()?);
    Some((busy, utime + stime))
}

/// The share of the machine's CPU time that other processes used between two `cpu_ticks`
/// readings `wall` seconds apart (0..1; NaN where unknown).
pub fn others_share(before: Option<(u64, u64)>, after: Option<(u64, u64)>, wall: f64) -> f64 {
    let (Some((b0, o0)), Some((b1, o1))) = (before, after) else {
        return f64::NAN;
    };
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get()) as f64;
    let others = (b1 - b0).saturating_sub(o1 - o0) as f64 / hz;
    (others / (wall * cores)).clamp(0.0, 1.0)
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

/// One benchmark size measured on the GPU stage and on its CPU twin, each in its own process.
pub struct Pair<R> {
    pub size: usize,
    pub gpu: crate::Result<R>,
    pub cpu: crate::Result<R>,
}

/// Each row of every pair (or why its child failed), then the CPU twin / GPU time ratio.
pub fn pair_rows<R>(
    pairs: &[Pair<R>],
    row: impl Fn(&R, &str) -> String,
    seconds: impl Fn(&R) -> f64,
    out: &mut dyn FnMut(String),
) {
    for p in pairs {
        for (backend, r) in [("gpu", &p.gpu), ("cpu", &p.cpu)] {
            match r {
                Ok(r) => out(row(r, backend)),
                Err(e) => out(format!("{:>9} {backend}: failed: {e}", p.size)),
            }
        }
        if let Some(x) = p.ratio(&seconds) {
            out(format!("{:>9} CPU twin / GPU time ratio: {x:.2}", ""));
        }
    }
}

/// Ok when at least one run of `pairs` succeeded (a machine without a GPU fails the GPU runs),
/// else the first run's error: a benchmark that measured nothing exits non-zero.
pub fn any_succeeded<R>(pairs: &[Pair<R>]) -> crate::Result<()> {
    let mut first = None;
    for p in pairs {
        for r in [&p.gpu, &p.cpu] {
            match r {
                Ok(_) => return Ok(()),
                Err(e) => {
                    first.get_or_insert_with(|| e.clone());
                }
            }
        }
    }
    match first {
        Some(e) => Err(crate::Error::msg(format!(
            "no benchmark run succeeded (first: {})",
            e.message().trim_start_matches("error: ")
        ))),
        None => Ok(()),
    }
}

impl<R> Pair<R> {
    /// CPU twin time / GPU time, when both ran.
    pub fn ratio(&self, seconds: impl Fn(&R) -> f64) -> Option<f64> {
        match (&self.gpu, &self.cpu) {
            (Ok(g), Ok(c)) => Some(seconds(c) / seconds(g)),
            _ => None,
        }
    }
}

fn number<T: std::str::FromStr>(f: &[String], i: usize) -> crate::Result<T> {
    f.get(i)
        .and_then(|v| v.parse().ok())
        .ok_or_else(|| crate::Error::msg(format!("bench child: bad field {i} in {f:?}")))
}

/// `bench closest-point`: the machine, then `closest_point::bench::queries`' figures.
pub fn closest_point(
    n: usize,
    shared_data: Option<&std::path::Path>,
    print: &mut dyn FnMut(String),
) -> crate::Result<()> {
    print(format!("machine: {}", machine()));
    for f in crate::closest_point::bench::queries(n, shared_data)? {
        print(f.to_string());
    }
    Ok(())
}
