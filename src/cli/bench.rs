//! `facemorph bench prior`: time the face prior to rank 1000 at ~10k and full resolution, on the
//! GPU stage and on its CPU twin, each in its own process so peak memory is measured per run.

use super::prior::{self, Method, Options};
use crate::error::{Error, Result};
use crate::gpu::Backend;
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

impl BenchArgs {
    /// The face prior the benchmarks build: pivoted Cholesky to the rank, no progress bar.
    fn prior_options(&self, reference: PathBuf, backend: Backend) -> Options {
        Options {
            reference,
            landmarks: self.landmarks.clone(),
            config: self.config.clone(),
            rank: self.rank,
            variance: None,
            method: Method::PivotedCholesky,
            inducing: None,
            backend,
            quiet: true,
            expressions: None,
        }
    }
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

/// Run a bench child and return the fields of its `BENCH` line, or print why it failed.
fn child_fields(mut cmd: std::process::Command, label: &str) -> Result<Option<Vec<String>>> {
    let out = cmd
        .output()
        .map_err(|e| Error::msg(format!("bench child failed: {e}")))?;
    let text = String::from_utf8_lossy(&out.stdout);
    match text.lines().find(|l| l.starts_with("BENCH ")) {
        Some(line) => Ok(Some(
            line.split_whitespace()
                .skip(1)
                .map(str::to_string)
                .collect(),
        )),
        None => {
            println!(
                "{label}: failed: {}",
                String::from_utf8_lossy(&out.stderr)
                    .lines()
                    .last()
                    .unwrap_or("")
            );
            Ok(None)
        }
    }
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
    let o = args.prior_options(tmp.clone(), backend);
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
            let Some(f) = child_fields(cmd, &format!("{size:>9} {backend}"))? else {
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

/// `facemorph bench register`: Algorithm 1's whole schedule and its time per L-BFGS iteration at
/// each size, closest points on the GPU stage and on the CPU twin (a child process each, so peak
/// memory is per run). The target is a random face of the prior itself, moved by a similarity.
pub fn register_bench(args: &BenchArgs) -> Result<()> {
    let exe = std::env::current_exe()
        .map_err(|e| Error::msg(format!("cannot find own executable: {e}")))?;
    println!("machine: {}", machine());
    println!(
        "registration, face prior rank {}, default schedule (6 levels × 20 iterations)",
        args.rank
    );
    println!(
        "{:>9} {:>6} {:>10} {:>8} {:>12} {:>10} {:>10}",
        "vertices", "", "schedule s", "iters", "s/iteration", "peak MiB", "mean mm"
    );
    let full = TriangleMesh::read(&args.reference)?;
    for &size in &args.sizes {
        let mesh = decimate::to_vertex_count(&full, size);
        let dir = std::env::temp_dir().join(format!(
            "facemorph-bench-register-{}-{size}",
            std::process::id()
        ));
        std::fs::create_dir_all(&dir).map_err(|e| Error::file(&dir, e))?;
        let ref_path = dir.join("reference.ply");
        mesh.write(&ref_path)?;
        let o = args.prior_options(ref_path.clone(), Backend::Auto);
        let (gp, _, _) = prior::build(&o)?;
        let prior_path = dir.join("prior.h5");
        super::files::write_gp(&prior_path, gp, Default::default())?;
        let mut times = Vec::new();
        for backend in ["gpu", "cpu"] {
            let mut cmd = std::process::Command::new(&exe);
            cmd.args(["bench", "register", "--one-prior"])
                .arg(&prior_path);
            if let Some(l) = &args.landmarks {
                cmd.arg("--landmarks").arg(l);
            }
            if backend == "cpu" {
                cmd.env("FACEMORPH_BACKEND", "cpu");
            }
            let Some(f) = child_fields(cmd, &format!("{size:>9} {backend}"))? else {
                continue;
            };
            let f: Vec<f64> = f.iter().map(|v| v.parse().unwrap_or(f64::NAN)).collect();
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
        if times.len() == 2 {
            println!(
                "{:>9} CPU twin / GPU time ratio: {:.2}",
                "",
                times[1] / times[0]
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
    Ok(())
}

/// One registration measurement in this process: prints a `BENCH` line.
pub fn register_one(prior_path: &std::path::Path, landmarks: &std::path::Path) -> Result<()> {
    use rand::SeedableRng;
    let (gp, _) = super::files::read_gp(prior_path)?;
    let ref_lms = crate::landmarks::read(landmarks)?;
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let u = gp.sample(&mut rng);
    let (c, s) = (0.2f64.cos(), 0.2f64.sin());
    let move_ = |p: [f64; 3]| {
        [
            c * p[0] + s * p[2] + 5.0,
            p[1] - 3.0,
            -s * p[0] + c * p[2] + 2.0,
        ]
    };
    let target = gp.warp(&u).transformed(move_);
    let tl: Vec<crate::landmarks::Landmark> = ref_lms
        .iter()
        .map(|l| {
            let v = crate::register::lines::nearest_vertex(&gp.reference, l.point) as usize;
            let p = [
                l.point[0] + u[3 * v],
                l.point[1] + u[3 * v + 1],
                l.point[2] + u[3 * v + 2],
            ];
            crate::landmarks::Landmark {
                id: l.id.clone(),
                point: move_(p),
                noise: None,
            }
        })
        .collect();
    let input = crate::register::Input {
        model: &gp,
        reference_landmarks: &ref_lms,
        target: &target,
        target_landmarks: &tl,
        lines: None,
    };
    let t = Instant::now();
    let r = crate::register::register(&input, &Default::default())?;
    let secs = t.elapsed().as_secs_f64();
    let iters: usize = r.report.levels.iter().map(|l| l.iterations).sum();
    println!(
        "BENCH {} {:.3} {} {:.1} {:.4}",
        gp.n_points(),
        secs,
        iters,
        peak_rss_mib(),
        r.report.mean_distance
    );
    Ok(())
}
