//! `facemorph bench`: timings of the GPU stages against their CPU twins. Each measurement runs in
//! a child process of this binary (a hidden `--one…` flag), so peak memory is per run.

use facemorph::bench::{self, prior::Setup};
use facemorph::error::{Error, Result};
use facemorph::gpu::Backend;
use std::path::PathBuf;

/// Benchmarks that print timings and ratios against the CPU twin.
#[derive(clap::Subcommand)]
pub enum Args {
    /// Algorithm 1 at ~10k and full resolution with a rank-1000 face prior, GPU and CPU twin.
    Register {
        #[command(flatten)]
        setup: Setup,
        /// Internal: run one measurement on this prior.
        #[arg(long, hide = true)]
        one_prior: Option<PathBuf>,
    },
    /// The face prior to rank 1000 at ~10k and full resolution, GPU and CPU twin.
    Prior {
        #[command(flatten)]
        setup: Setup,
        /// Internal: run one measurement in this process.
        #[arg(long, hide = true)]
        one: Option<usize>,
        #[arg(long, value_enum, default_value = "auto", hide = true)]
        backend: Backend,
    },
    /// Closest points of registration-like queries: the host twin on all threads vs the GPU stage.
    ClosestPoint {
        /// Queries per mesh.
        #[arg(short, default_value_t = 50_000)]
        n: usize,
        /// Folder with menpo3d/james.obj (../shared/data); synthetic meshes without it.
        #[arg(long)]
        data: Option<PathBuf>,
    },
}

/// A measurement in a child process, or None after printing why it failed.
fn child_fields(cmd: std::process::Command, label: &str) -> Option<Vec<String>> {
    match bench::child(cmd) {
        Ok(f) => Some(f),
        Err(e) => {
            println!("{label}: failed: {e}");
            None
        }
    }
}

fn own_exe() -> Result<PathBuf> {
    std::env::current_exe().map_err(|e| Error::msg(format!("cannot find own executable: {e}")))
}

fn ratio(times: &[f64]) {
    if times.len() == 2 {
        println!(
            "{:>9} CPU twin / GPU time ratio: {:.2}",
            "",
            times[1] / times[0]
        );
    }
}

pub fn run(a: Args) -> Result<()> {
    match a {
        Args::Prior {
            setup,
            one: Some(size),
            backend,
        } => {
            let r = bench::prior::measure(&setup, size, backend)?;
            println!(
                "BENCH {} {} {:.3} {:.1} {:.6} {}",
                r.vertices,
                r.rank,
                r.seconds,
                r.peak_mib,
                r.captured,
                r.backend.replace(' ', "_")
            );
            Ok(())
        }
        Args::Prior { setup, .. } => prior(&setup),
        Args::Register {
            setup,
            one_prior: Some(p),
        } => {
            let r = bench::register::measure(&p, &setup.landmarks)?;
            println!(
                "BENCH {} {:.3} {} {:.1} {:.4}",
                r.vertices, r.seconds, r.iterations, r.peak_mib, r.mean_distance
            );
            Ok(())
        }
        Args::Register { setup, .. } => register(&setup),
        Args::ClosestPoint { n, data } => {
            println!("machine: {}", bench::machine());
            for f in facemorph::closest_point::bench::queries(n, data.as_deref())? {
                println!("{f}");
            }
            Ok(())
        }
    }
}

fn prior(args: &Setup) -> Result<()> {
    let exe = own_exe()?;
    println!("machine: {}", bench::machine());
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
                .arg(&args.config)
                .arg("--landmarks")
                .arg(&args.landmarks);
            let Some(f) = child_fields(cmd, &format!("{size:>9} {backend}")) else {
                continue;
            };
            let num = |i: usize| f[i].parse::<f64>().unwrap_or(f64::NAN);
            times.push(num(2));
            println!(
                "{:>9} {:>8} {:>6} {:>10.2} {:>10.0} {:>8.4}%  {}",
                f[0],
                f[1],
                backend,
                num(2),
                num(3),
                100.0 * num(4),
                f[5].replace('_', " ")
            );
        }
        ratio(&times);
    }
    Ok(())
}

/// Algorithm 1's whole schedule and its time per L-BFGS iteration at each size, closest points on
/// the GPU stage and on the CPU twin. The target is a random face of the prior itself, moved by a
/// similarity.
fn register(args: &Setup) -> Result<()> {
    let exe = own_exe()?;
    println!("machine: {}", bench::machine());
    println!(
        "registration, face prior rank {}, default schedule (6 levels × 20 iterations)",
        args.rank
    );
    println!(
        "{:>9} {:>6} {:>10} {:>8} {:>12} {:>10} {:>10}",
        "vertices", "", "schedule s", "iters", "s/iteration", "peak MiB", "mean mm"
    );
    for &size in &args.sizes {
        let dir = tempfile::Builder::new()
            .prefix("facemorph-bench-register-")
            .tempdir()
            .map_err(|e| Error::msg(format!("temporary folder: {e}")))?;
        let prior_path = bench::register::prepare(args, size, dir.path())?;
        let mut times = Vec::new();
        for backend in ["gpu", "cpu"] {
            let mut cmd = std::process::Command::new(&exe);
            cmd.args(["bench", "register", "--one-prior"])
                .arg(&prior_path)
                .arg("--landmarks")
                .arg(&args.landmarks);
            if backend == "cpu" {
                cmd.env("FACEMORPH_BACKEND", "cpu");
            }
            let Some(f) = child_fields(cmd, &format!("{size:>9} {backend}")) else {
                continue;
            };
            let f = bench::numbers(&f);
            times.push(f[1]);
            println!(
                "{:>9} {:>6} {:>10.2} {:>8} {:>12.3} {:>10.0} {:>10.3}",
                f[0],
                backend,
                f[1],
                f[2],
                f[1] / f[2],
                f[3],
                f[4]
            );
        }
        ratio(&times);
    }
    Ok(())
}
