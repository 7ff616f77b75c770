//! The known-truth correspondence benchmark: Algorithm 1 on targets made by deforming the
//! reference with fields not drawn from any prior, remeshed, in three extents
//! (`datasets::known_truth`), for a Gaussian and a face prior. Correspondence error per vertex
//! against the truth, by distance from the reference's border, with surface distance, time,
//! iterations and evaluations.

use crate::datasets::known_truth::{self, Extent};
use crate::error::{Error, Result};
use crate::eval::correspondence::{border_bands, border_distance, pooled_bands, Band};
use crate::gp::prior::{self, Method};
use crate::gpu::Backend;
use crate::landmarks;
use crate::mesh::TriangleMesh;
use crate::register::{self, Input};
use crate::stats::ErrorStats;
use crate::vec3::dist;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The benchmark's 10 landmarks (iBUG ids): eye corners, nasion, nose tip, subnasale, mouth
/// corners and chin.
pub const LANDMARKS: [&str; 10] = ["36", "39", "42", "45", "27", "30", "33", "48", "54", "8"];

/// The priors it compares (name, config file) and the rank of both.
pub const PRIORS: [(&str, &str); 2] = [
    ("gaussian", "assets/gaussian-prior.toml"),
    ("face", "assets/face-prior.toml"),
];

#[derive(Clone, Debug, clap::Args)]
pub struct Setup {
    /// Vertices of the benchmark's reference (the example reference decimated, its border cropped).
    #[arg(long, default_value_t = 10_000, value_parser = crate::flags::count(100, 100_000_000))]
    pub truth_size: usize,
    /// Rank of both priors of the known-truth benchmark.
    #[arg(long, default_value_t = 300, value_parser = crate::flags::count(1, crate::gp::prior::MAX_RANK))]
    pub truth_rank: usize,
}

pub struct Row {
    pub prior: String,
    /// The data term's name (as `run` was given it).
    pub term: String,
    pub target: String,
    pub extent: Extent,
    pub errors: Vec<f64>,
    pub border_distance: Vec<f64>,
    pub stats: ErrorStats,
    pub bands: Vec<Band>,
    pub surface: f64,
    pub seconds: f64,
    pub iterations: usize,
    pub evaluations: usize,
    pub scale: f64,
}

/// A summary over the rows of one prior and extent.
pub struct Summary {
    pub stats: ErrorStats,
    pub bands: Vec<Band>,
    pub surface: f64,
    pub seconds_per_iteration: f64,
    pub evaluations_per_iteration: f64,
    pub seconds_per_registration: f64,
    pub iterations_per_registration: f64,
}

/// What the benchmark compares, on the same targets: the defaults (the paper's optimiser, the
/// 8 mm band around holes), only on-border points dropped, that with the target → model term too,
/// and Gauss–Newton-preconditioned levels with the landmark floor (`Options::gauss_newton`).
pub fn terms() -> Vec<(&'static str, register::Options)> {
    let hole0 = register::Options {
        hole_distance: 0.0,
        ..Default::default()
    };
    let symmetric = register::Options {
        symmetric: true,
        ..hole0.clone()
    };
    vec![
        ("paper", register::Options::default()),
        ("hole-0", hole0),
        ("symmetric", symmetric),
        ("gauss-newton", register::Options::gauss_newton()),
    ]
}

/// One summary per prior, term and extent, in that order: ("prior term", "extent (all fields)",
/// summary).
pub fn summaries(rows: &[Row]) -> Vec<(String, String, Summary)> {
    let mut out = Vec::new();
    for (prior, _) in PRIORS {
        for (term, _) in terms() {
            for extent in Extent::ALL {
                let sel = rows
                    .iter()
                    .filter(|r| r.prior == prior && r.term == term && r.extent == extent);
                out.push((
                    format!("{prior} {term}"),
                    format!("{} (all fields)", extent.name()),
                    summarise(sel),
                ));
            }
        }
    }
    out
}

pub fn summarise<'a>(rows: impl IntoIterator<Item = &'a Row> + Clone) -> Summary {
    let errors: Vec<f64> = rows
        .clone()
        .into_iter()
        .flat_map(|r| r.errors.clone())
        .collect();
    let n = rows.clone().into_iter().count().max(1) as f64;
    let (secs, its, evs) = rows.clone().into_iter().fold((0.0, 0, 0), |(s, i, e), r| {
        (s + r.seconds, i + r.iterations, e + r.evaluations)
    });
    Summary {
        stats: ErrorStats::of(&errors),
        bands: pooled_bands(
            rows.clone()
                .into_iter()
                .map(|r| (r.border_distance.as_slice(), r.errors.as_slice())),
        ),
        surface: rows.into_iter().map(|r| r.surface).sum::<f64>() / n,
        seconds_per_iteration: secs / its.max(1) as f64,
        evaluations_per_iteration: evs as f64 / its.max(1) as f64,
        seconds_per_registration: secs / n,
        iterations_per_registration: its as f64 / n,
    }
}

/// Builds both priors on the cropped reference in `dir` and registers every target with each of
/// `terms` (a name and the options). `progress` hears one line per finished registration.
pub fn run(
    face: &Path,
    face_landmarks: &Path,
    s: &Setup,
    terms: &[(&str, register::Options)],
    dir: &Path,
    progress: &mut dyn FnMut(&Row),
) -> Result<Vec<Row>> {
    let full = TriangleMesh::read(face)?;
    let lms = landmarks::read(face_landmarks)?;
    // The frontal face from brows to chin and cheek to cheek, centred below the nose.
    let region = known_truth::Ellipse {
        centre: [0.0, -5.0],
        radii: [58.0, 78.0],
    };
    let r = known_truth::reference(&full, &lms, region, s.truth_size)?;
    std::fs::create_dir_all(dir).map_err(|e| Error::file(dir, e))?;
    let ref_path = dir.join("reference.ply");
    let lm_path = dir.join("reference.json");
    r.mesh.write(&ref_path)?;
    landmarks::write(&lm_path, &r.landmarks)?;
    let targets = known_truth::targets(&r, &LANDMARKS, 4.0, 1)?;
    let border = border_distance(&r.mesh)?;
    let mut rows = Vec::new();
    for (name, config) in PRIORS {
        let built = prior::build(
            &prior::Options {
                reference: ref_path.clone(),
                landmarks: Some(lm_path.clone()),
                config: PathBuf::from(config),
                rank: s.truth_rank,
                variance: None,
                method: Method::PivotedCholesky,
                inducing: None,
                backend: Backend::Auto,
                expressions: None,
            },
            |_| {},
        )?;
        let gp = built.gp;
        for (term, opts) in terms {
            for t in &targets {
                let input = Input {
                    model: &gp,
                    reference_landmarks: &r.landmarks,
                    target: &t.mesh,
                    target_landmarks: &t.landmarks,
                    lines: None,
                };
                let clock = Instant::now();
                let reg = register::register(&input, opts)
                    .map_err(|e| Error::msg(format!("{name} prior, target {}: {e}", t.name)))?;
                let seconds = clock.elapsed().as_secs_f64();
                let errors: Vec<f64> = reg
                    .mesh
                    .positions
                    .iter()
                    .zip(&t.truth.positions)
                    .map(|(a, b)| dist(*a, *b))
                    .collect();
                let row = Row {
                    prior: name.to_string(),
                    term: term.to_string(),
                    target: t.name.clone(),
                    extent: t.extent,
                    stats: ErrorStats::of(&errors),
                    bands: border_bands(&border, &errors),
                    border_distance: border.clone(),
                    errors,
                    surface: reg.report.mean_distance,
                    seconds,
                    iterations: reg.report.levels.iter().map(|l| l.iterations).sum(),
                    evaluations: reg.report.levels.iter().map(|l| l.evaluations).sum(),
                    scale: reg.report.similarity_scale,
                };
                progress(&row);
                rows.push(row);
            }
        }
    }
    Ok(rows)
}

/// The known-truth benchmark as a table: one row per registration as it finishes, then a summary
/// per prior and target extent.
pub fn report(
    setup: &super::prior::Setup,
    truth: &Setup,
    out: &mut dyn FnMut(String),
) -> Result<()> {
    out(format!("machine: {}", super::machine()));
    out(format!(
        "known-truth correspondence: {} cropped to ~{} vertices, fields not from the prior \
         (bumps, affine, bend; 4 mm mean), remeshed; 10 landmarks; priors at rank {}",
        setup.reference.display(),
        truth.truth_size,
        truth.truth_rank
    ));
    let dir = tempfile::Builder::new()
        .prefix("facemorph-bench-truth-")
        .tempdir()
        .map_err(|e| Error::msg(format!("temporary folder: {e}")))?;
    let header =
        format!(
        "{:<20} {:<22} {:>6} {:>6} {:>6} | {:>6} {:>6} {:>6} {:>6} | {:>7} {:>6} {:>5} {:>6} {:>6} {:>6}",
        "prior", "target", "mean", "median", "p95", "0-8", "8-16", "16-30", ">30",
        "surface", "s", "iters", "s/it", "ev/it", "scale"
    );
    out(header.clone());
    #[allow(clippy::too_many_arguments)]
    fn line(
        prior: &str,
        target: &str,
        s: &ErrorStats,
        bands: &[Band],
        surface: f64,
        seconds: f64,
        iters: f64,
        epi: f64,
        scale: String,
    ) -> String {
        format!(
            "{:<20} {:<22} {:>6.3} {:>6.3} {:>6.3} | {:>6.3} {:>6.3} {:>6.3} {:>6.3} | {:>7.3} {:>6.2} {:>5.0} {:>6.3} {:>6.2} {:>6}",
            prior, target, s.mean, s.median, s.p95, bands[0].stats.mean, bands[1].stats.mean,
            bands[2].stats.mean, bands[3].stats.mean, surface, seconds, iters,
            seconds / iters.max(1.0), epi, scale
        )
    }
    let rows = run(
        &setup.reference,
        &setup.landmarks,
        truth,
        &terms(),
        dir.path(),
        &mut |r: &Row| {
            out(line(
                &format!("{} {}", r.prior, r.term),
                &r.target,
                &r.stats,
                &r.bands,
                r.surface,
                r.seconds,
                r.iterations as f64,
                r.evaluations as f64 / r.iterations.max(1) as f64,
                format!("{:.3}", r.scale),
            ))
        },
    )?;
    out("summary (mm; bands by distance from the reference's border):".into());
    out(header);
    for (label, target, s) in summaries(&rows) {
        out(line(
            &label,
            &target,
            &s.stats,
            &s.bands,
            s.surface,
            s.seconds_per_registration,
            s.iterations_per_registration,
            s.evaluations_per_iteration,
            String::new(),
        ));
    }
    Ok(())
}
