//! A prior as users describe it: a reference mesh, a kernel config (TOML) whose regions are placed
//! by the reference's landmarks, a rank or captured-variance target, and optionally expression
//! shapes whose sample covariance joins the prior (the core expression prior, paper eq. 16–19).

use super::{pivoted_cholesky::Progress, BuildReport, LowRankGp, Stop};
use crate::error::{Error, Result};
use crate::gpu::Backend;
use crate::kernel::config::PriorConfig;
use crate::landmarks;
use crate::mesh::TriangleMesh;
use crate::statismo::ModelInfo;
use rand::SeedableRng;
use std::path::{Path, PathBuf};

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// Greedy pivoted Cholesky (exact up to the rank; the default).
    PivotedCholesky,
    /// Nyström from random inducing vertices (faster for very smooth kernels).
    Nystrom,
}

/// The largest `--rank` (and `--inducing`): ten times the paper's face prior.
pub const MAX_RANK: usize = 10_000;

/// What a prior is built from (also the options of `facemorph prior`).
#[derive(Clone, Debug, clap::Args)]
pub struct Options {
    /// Reference mesh (.ply or .obj), in millimetres.
    #[arg(long)]
    pub reference: PathBuf,
    /// Reference landmarks (.json, .ljson, .pts, .tlms, .csv); needed when the config has regions.
    #[arg(long)]
    pub landmarks: Option<PathBuf>,
    /// Prior configuration (TOML), e.g. assets/face-prior.toml or assets/gaussian-prior.toml.
    #[arg(long)]
    pub config: PathBuf,
    /// Number of basis functions to keep (the paper uses 1000 for a face).
    #[arg(long, default_value_t = 1000, value_parser = crate::flags::count(1, MAX_RANK), allow_negative_numbers = true)]
    pub rank: usize,
    /// Stop earlier, once this fraction of the total variance is captured (e.g. 0.99).
    #[arg(long, value_parser = crate::flags::positive(1.0), allow_negative_numbers = true)]
    pub variance: Option<f64>,
    /// Low-rank method.
    #[arg(long, value_enum, default_value = "pivoted-cholesky")]
    pub method: Method,
    /// Inducing vertices for --method nystrom (default: 2/3 of the rank).
    #[arg(long, value_parser = crate::flags::count(1, MAX_RANK), allow_negative_numbers = true)]
    pub inducing: Option<usize>,
    /// Where kernel entries are evaluated.
    #[arg(long, value_enum, default_value = "auto")]
    pub backend: Backend,
    /// Folder of expression shapes in the reference topology (from `expression-fields`): adds
    /// their sample covariance to the prior, the core expression prior.
    #[arg(long)]
    pub expressions: Option<PathBuf>,
}

impl Options {
    /// Refuses an output that is, contains or lies inside one of these inputs.
    pub fn check_output(&self, flag: &str, output: &Path) -> Result<()> {
        let mut inputs = vec![
            ("--reference", self.reference.as_path()),
            ("--config", &self.config),
        ];
        inputs.extend(self.landmarks.as_deref().map(|p| ("--landmarks", p)));
        inputs.extend(self.expressions.as_deref().map(|p| ("--expressions", p)));
        crate::output::guard::apart(&[(flag, output)], &inputs)
    }
}

/// The built prior, what it captured, and the kernel's description for the model file.
pub struct Built {
    pub gp: LowRankGp,
    pub report: BuildReport,
    pub kernel: String,
    /// The config file's text, recorded in the model file.
    pub config: String,
    /// Odd but usable input, one line each naming the file (a reference whose size is no face
    /// in millimetres).
    pub warnings: Vec<String>,
}

/// Build the prior (no file written). `progress` sees pivoted Cholesky's steps.
pub fn build(o: &Options, progress: impl FnMut(&Progress)) -> Result<Built> {
    let mesh = TriangleMesh::read(&o.reference)?;
    let config_text = std::fs::read_to_string(&o.config).map_err(|e| Error::file(&o.config, e))?;
    let cfg = PriorConfig::parse(&config_text).map_err(|e| e.in_file(&o.config))?;
    let lms = match &o.landmarks {
        Some(p) => {
            let l = landmarks::read(p)?;
            landmarks::check_on_mesh(p, &l, &mesh, 5.0)?;
            Some(l)
        }
        None if cfg.needs_landmarks() => {
            return Err(Error::file(
                &o.config,
                "its regions are placed by landmarks: pass the reference's --landmarks",
            ));
        }
        None => None,
    };
    let kernel = cfg
        .kernel(lms.as_deref())
        .map_err(|e| e.in_file(&o.config))?;
    let mut warnings = vec![];
    if let Err(why) = landmarks::size::check_face_size(Some(&mesh), lms.as_deref()) {
        warnings.push(format!("{}: {why}", o.reference.display()));
    }
    let expressions = match &o.expressions {
        Some(dir) => Some(read_expression_fields(dir, &mesh)?),
        None => None,
    };
    if let Some(v) = o.variance {
        if !(v > 0.0 && v <= 1.0) {
            crate::bail!("--variance must be a fraction in (0, 1], got {v}");
        }
    }
    if o.rank == 0 {
        crate::bail!("--rank must be at least 1");
    }
    if o.inducing == Some(0) {
        crate::bail!("--inducing must be at least 1");
    }
    let stop = Stop {
        max_rank: o.rank,
        variance: o.variance.unwrap_or(1.0),
    };
    let (gp, report) = match o.method {
        Method::PivotedCholesky => {
            LowRankGp::pivoted_cholesky(&kernel, &mesh, stop, o.backend, progress)?
        }
        Method::Nystrom => {
            let mut rng = rand::rngs::StdRng::seed_from_u64(0);
            let m = o.inducing.unwrap_or(o.rank.div_ceil(3).max(1) * 2);
            LowRankGp::nystrom(&kernel, &mesh, m, o.rank, o.backend, &mut rng)?
        }
    };
    let Some(fields) = expressions else {
        return Ok(Built {
            gp,
            report,
            kernel: kernel.describe(),
            config: config_text,
            warnings,
        });
    };
    // The expression part is low rank by construction: it joins the face prior's low-rank
    // approximation exactly (gp::sum) instead of being refactored with it, which would lose the
    // face kernel's diagonal structure (measured: 160 s and 4.9 GB instead of ~40 s at 53k vertices).
    let cols = centred_fields(&fields);
    let extra: f64 = cols.iter().flatten().map(|v| v * v).sum();
    let joint = gp.plus_low_rank(&cols, o.rank)?;
    let total = report.total_variance + extra;
    let report = BuildReport {
        rank: joint.rank(),
        total_variance: total,
        captured_fraction: joint.variance.iter().sum::<f64>() / total,
        backend: report.backend,
    };
    let kernel = format!("({} + ssm({} fields))", kernel.describe(), fields.len());
    Ok(Built {
        gp: joint,
        report,
        kernel,
        config: config_text,
        warnings,
    })
}

/// The sample-covariance factor of deformation fields (each 3N): centred, scaled by 1/√(n−1), and
/// rounded to f32 as the model file stores them, so Σᵢ dᵢ dᵢᵀ is their sample covariance.
fn centred_fields(fields: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = fields.len();
    let len = fields[0].len();
    let mut mean = vec![0.0; len];
    for f in fields {
        for (m, v) in mean.iter_mut().zip(f) {
            *m += v / n as f64;
        }
    }
    let s = 1.0 / ((n - 1) as f64).sqrt();
    fields
        .iter()
        .map(|f| {
            f.iter()
                .zip(&mean)
                .map(|(v, m)| ((v - m) * s) as f32 as f64)
                .collect()
        })
        .collect()
}

/// Deformation fields (shape − reference, 3N each) from a folder of meshes in the reference
/// topology; at least two, all finite.
pub fn read_expression_fields(dir: &Path, reference: &TriangleMesh) -> Result<Vec<Vec<f64>>> {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::file(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("obj") || e.eq_ignore_ascii_case("ply"))
        })
        .collect();
    entries.sort();
    let mut fields = Vec::new();
    for p in &entries {
        let m = TriangleMesh::read(p)?;
        if m.positions.len() != reference.positions.len() {
            return Err(Error::file(
                p,
                format!(
                    "has {} vertices, the reference {}: expression shapes must be in the reference topology",
                    m.positions.len(),
                    reference.positions.len()
                ),
            ));
        }
        let field: Vec<f64> = m
            .positions
            .iter()
            .zip(&reference.positions)
            .flat_map(|(a, b)| [a[0] - b[0], a[1] - b[1], a[2] - b[2]])
            .collect();
        if field.iter().any(|v| !v.is_finite()) {
            return Err(Error::file(p, "contains NaN or infinite coordinates"));
        }
        fields.push(field);
    }
    if fields.len() < 2 {
        return Err(Error::file(dir, "needs at least two expression shapes"));
    }
    Ok(fields)
}

impl Built {
    /// The provenance a model file records: builder, kernel, config text, reference, variance.
    pub fn model_info(&self, o: &Options) -> ModelInfo {
        ModelInfo {
            build_time: crate::output::now(),
            builder_name: format!(
                "facemorph {} prior ({:?})",
                env!("CARGO_PKG_VERSION"),
                o.method
            ),
            parameters: vec![
                ("kernel".into(), self.kernel.clone()),
                ("config".into(), self.config.clone()),
                ("reference".into(), o.reference.display().to_string()),
                (
                    "captured_variance".into(),
                    format!("{}", self.report.captured_fraction),
                ),
                (
                    "total_variance".into(),
                    format!("{}", self.report.total_variance),
                ),
            ],
        }
    }
}
