//! `facemorph bench prior`: time the face prior to rank 1000 at ~10k and full resolution, on the
//! GPU stage and on its CPU twin, each in its own process so peak memory is measured per run.

use super::prior::{self, Method, Options};
use crate::error::{Error, Result};
use crate::gpu::kernel_matrix::Backend;
use crate::mesh::{decimate, TriangleMesh};
use std::path::PathBuf;
use std::time::Instant;

pub struct BenchArgs {
    pub reference: PathBuf,
    pub landmarks: Option<PathBuf>,
    pub config: PathBuf,
    pub rank: usize,
    pub sizes: Vec<usize>,
}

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

/// One measurement, run in a child process: prints a single `BENCH` line.
pub fn one(args: &BenchArgs, size: usize, backend: Backend) -> Result<()> {
    let full = TriangleMesh::read(&args.reference)?;
    let mesh = decimate::to_vertex_count(&full, size);
    let tmp =
        std::env::temp_dir().join(format!("facemorph-bench-{}-{size}.ply", std::process::id()));
    mesh.write(&tmp)?;
    let o = Options {
        reference: tmp.clone(),
        landmarks: args.landmarks.clone(),
        config: args.config.clone(),
        rank: args.rank,
        variance: None,
        method: Method::PivotedCholesky,
        inducing: None,
        backend,
        quiet: true,
    };
    let t = Instant::now();
    let r = prior::build(&o);
    let secs = t.elapsed().as_secs_f64();
    let _ = std::fs::remove_file(&tmp);
    let (gp, report, _) = r?;
    println!(
        "BENCH {} {} {:.3} {:.1} {:.6} {}",
        gp.n_points(),
        report.rank,
        secs,
        peak_rss_mib(),
        report.captured_fraction,
        report.backend.replace(' ', "_")
    );
    Ok(())
}

pub fn run(args: &BenchArgs) -> Result<()> {
    let exe = std::env::current_exe()
        .map_err(|e| Error::msg(format!("cannot find own executable: {e}")))?;
    println!("machine: {}", machine());
    println!(
        "face prior ({}), rank {}, pivoted Cholesky",
        args.config.display(),
        args.rank
    );
    println!(
        "{:>9} {:>8} {:>6} {:>10} {:>10} {:>9}  backend",
        "vertices", "rank", "", "time (s)", "peak MiB", "captured"
    );
    for &size in &args.sizes {
        let mut times = Vec::new();
        for backend in ["gpu", "cpu"] {
            let mut cmd = std::process::Command::new(&exe);
            cmd.args([
                "bench",
                "prior",
                "--one",
                &size.to_string(),
                "--backend",
                backend,
                "--rank",
                &args.rank.to_string(),
            ]);
            cmd.arg("--reference")
                .arg(&args.reference)
                .arg("--config")
                .arg(&args.config);
            if let Some(l) = &args.landmarks {
                cmd.arg("--landmarks").arg(l);
            }
            let out = cmd
                .output()
                .map_err(|e| Error::msg(format!("bench child failed: {e}")))?;
            let text = String::from_utf8_lossy(&out.stdout);
            let Some(line) = text.lines().find(|l| l.starts_with("BENCH ")) else {
                println!(
                    "{size:>9} {backend}: failed: {}",
                    String::from_utf8_lossy(&out.stderr)
                        .lines()
                        .last()
                        .unwrap_or("")
                );
                continue;
            };
            let f: Vec<&str> = line.split_whitespace().collect();
            let secs: f64 = f[3].parse().unwrap_or(f64::NAN);
            times.push(secs);
            println!(
                "{:>9} {:>8} {:>6} {:>10.2} {:>10.0} {:>8.4}%  {}",
                f[1],
                f[2],
                backend,
                secs,
                f[4].parse::<f64>().unwrap_or(f64::NAN),
                100.0 * f[5].parse::<f64>().unwrap_or(f64::NAN),
                f[6].replace('_', " ")
            );
        }
        if times.len() == 2 {
            println!(
                "{:>9} CPU twin / GPU time ratio: {:.2}",
                "",
                times[1] / times[0]
            );
        }
    }
    Ok(())
}
