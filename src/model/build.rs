//! `build-model`: registrations → a morphable model (paper §4).
//!
//! Shape: PCA of the neutral faces after alignment (`align`). Expression: PCA of expression −
//! neutral of the same person, each expression first moved rigidly onto its aligned neutral; the
//! part is added to a shape (BFM-2017 calls the combination "multilinear"; it is this sum). The
//! representer is the mean shape in the reference's topology, and landmarks on the reference are
//! carried to it through their triangle and barycentric weights.
//!
//! Colour (`--color`): the missing-data model of eqs. 22–24 (`color::builder`) from the colours
//! of the neutral faces' scans, read along the registered normals (`color::scans`); or the colour
//! prior. Only neutral faces give colour samples: an expression scan is the same person's skin
//! again, and counting it would weight people by how many expressions they recorded. `auto` (the
//! default) takes the scans when at least two have colours (the fewest a covariance needs) and
//! the prior otherwise, saying why.

use super::align::{self, align, points, Alignment};
use super::pca::{self, pca, Noise};
use super::training::{self, Registration};
use super::{color, Momo};
use crate::error::{Error, Result};
use crate::landmarks::Landmark;
use crate::mesh::TriangleMesh;
use crate::similarity::{apply, rigid};
use crate::statismo::ModelInfo;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The options of `facemorph build-model`.
#[derive(Clone, Debug, clap::Args)]
pub struct Options {
    /// Folder of registrations (`NAME/registered.ply`, as `register` writes them).
    #[arg(long)]
    pub registrations: PathBuf,
    /// The reference mesh the registrations are in correspondence with (its frame anchors the
    /// alignment; default: the first registration's).
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Landmarks on the reference, carried to the model's mean (needs --reference).
    #[arg(long, requires = "reference")]
    pub reference_landmarks: Option<PathBuf>,
    /// How the neutral faces are brought into one frame.
    #[arg(long, value_enum, default_value = "procrustes")]
    pub align: Alignment,
    /// Shape components to keep (0: all, n − 1).
    #[arg(long, default_value_t = 0, value_parser = crate::flags::count(0, 100_000))]
    pub rank: usize,
    /// Keep the fewest shape components capturing this fraction of the variance.
    #[arg(long, default_value_t = 1.0, value_parser = crate::flags::positive(1.0), allow_negative_numbers = true)]
    pub variance: f64,
    /// Expression components to keep (0: all).
    #[arg(long, default_value_t = 0, value_parser = crate::flags::count(0, 100_000))]
    pub expression_rank: usize,
    /// A fixed noise variance (mm², 0–10000) instead of probabilistic PCA's estimate.
    #[arg(long, value_parser = crate::flags::float(0.0, 1e4), allow_negative_numbers = true)]
    pub noise_variance: Option<f64>,
    /// The colour part. scans: the colours of the neutral faces' scans (each registration's
    /// report.json names its scan; per-vertex colours or an OBJ texture via its .mtl's map_Kd),
    /// with missing data where a scan has no surface near a vertex; prior: a mean skin tone and a
    /// smooth GP; auto: scans when at least two have colours, else the prior; none.
    #[arg(long, value_enum, default_value = "auto")]
    pub color: ColorPart,
    /// How far from a registered vertex, along its normal either way, the scan's surface may be
    /// for the vertex to take its colour (mm); farther, the vertex is missing in that scan.
    #[arg(long, default_value_t = color::scans::DEFAULT_DISTANCE, value_parser = crate::flags::positive(1000.0), allow_negative_numbers = true)]
    pub color_distance: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum ColorPart {
    Auto,
    Scans,
    Prior,
    None,
}

impl Options {
    /// Refuses an output that is, contains or lies inside one of these inputs (`build-model
    /// -o R/f00/registered.ply` would replace a registration).
    pub fn check_output(&self, flag: &str, output: &Path) -> Result<()> {
        let mut inputs = vec![("--registrations", self.registrations.as_path())];
        inputs.extend(self.reference.as_deref().map(|p| ("--reference", p)));
        inputs.extend(
            self.reference_landmarks
                .as_deref()
                .map(|p| ("--reference-landmarks", p)),
        );
        crate::output::guard::apart(&[(flag, output)], &inputs)
    }

    pub fn new(registrations: PathBuf) -> Self {
        Options {
            registrations,
            reference: None,
            reference_landmarks: None,
            align: Alignment::Procrustes,
            rank: 0,
            variance: 1.0,
            expression_rank: 0,
            noise_variance: None,
            color: ColorPart::Auto,
            color_distance: color::scans::DEFAULT_DISTANCE,
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub registrations: usize,
    /// Registrations left out because their report says they failed.
    pub skipped: Vec<String>,
    pub neutral: usize,
    pub expressions: usize,
    pub alignment: align::Report,
    pub shape: pca::Report,
    pub expression: Option<pca::Report>,
    /// What each neutral face's scan gave (empty when no scan was read: `--color prior|none`).
    pub color_scans: Vec<color::ScanColors>,
    /// The colour model from the scans, when it was built.
    pub color: Option<color::Report>,
    /// Why `auto` fell back to the prior.
    pub color_fallback: Option<String>,
    pub seconds: f64,
}

impl Report {
    /// What the user should hear about on stderr: failed registrations left out, scans that gave
    /// no colour (searched within `color_distance` mm).
    pub fn warnings(&self, color_distance: f64) -> Vec<String> {
        let mut out: Vec<String> = self
            .skipped
            .iter()
            .map(|s| format!("{s}: its registration failed; left out"))
            .collect();
        if self.color.is_some() {
            out.extend(
                self.color_scans
                    .iter()
                    .filter_map(|s| s.note(color_distance)),
            );
        }
        out
    }

    /// The summary `build-model` prints for `model`, written to `output`.
    pub fn lines(&self, model: &Momo, output: &Path) -> Vec<String> {
        let mut out = vec![format!(
            "build-model: {} registrations ({} neutral, {} expression pairs), aligned by {:?} in {} rounds",
            self.registrations,
            self.neutral,
            self.expressions,
            self.alignment.alignment,
            self.alignment.rounds
        )];
        let s = &self.shape;
        out.push(format!(
            "  shape: rank {} of {}, {:.2}% of the variance, noise variance {:.3e} mm²",
            s.kept,
            s.eigenvalues.len(),
            100.0 * s.captured,
            s.noise_variance
        ));
        if let Some(e) = &self.expression {
            out.push(format!(
                "  expression: rank {} of {}, {:.2}% of the variance",
                e.kept,
                e.eigenvalues.len(),
                100.0 * e.captured
            ));
        }
        if let Some(c) = &self.color {
            out.push(format!(
                "  colour from scans: {} of {} neutral faces' scans, {:.1}% of their vertices' \
                 colours missing, {} vertices seen by no scan",
                c.samples,
                self.color_scans.len(),
                100.0 * c.missing,
                c.unobserved
            ));
        }
        out.push(match &model.color {
            Some(c) => format!(
                "  colour: rank {} ({}{})",
                c.rank(),
                model.color_source().map_or("?".into(), |s| s.to_string()),
                self.color_fallback
                    .as_ref()
                    .map_or(String::new(), |why| format!(": {why}"))
            ),
            None => "  colour: none".into(),
        });
        out.push(format!(
            "build-model: wrote {} in {:.1} s",
            output.display(),
            self.seconds
        ));
        out
    }
}

/// What the build tells as it goes.
pub trait Progress: Sync {
    fn loading(&self, _total: usize) {}
    fn loaded_one(&self) {}
    fn step(&self, _what: &str) {}
    /// Reading the colours of `total` scans (then `loaded_one` for each).
    fn scans(&self, _total: usize) {}
}

pub struct Quiet;
impl Progress for Quiet {}

/// The training set, read and aligned: what `build` and the model metrics start from.
pub struct Training {
    pub registrations: Vec<Registration>,
    pub skipped: Vec<String>,
    pub pairs: training::Pairs,
    /// The reference topology (and frame, when given).
    pub topology: TriangleMesh,
    pub reference_landmarks: Vec<Landmark>,
    /// 3N × (neutral faces), aligned.
    pub neutral: faer::Mat<f64>,
    pub alignment: align::Report,
}

pub fn training_data(o: &Options, progress: &dyn Progress) -> Result<Training> {
    let (regs, skipped) = training::discover(&o.registrations)?;
    let topology = match &o.reference {
        Some(p) => TriangleMesh::read(p)?,
        None => TriangleMesh::read(&regs[0].mesh)?,
    };
    let ref_lms = match &o.reference_landmarks {
        Some(p) => {
            let l = crate::landmarks::read_3d(p)?;
            crate::landmarks::check_on_mesh(p, &l, &topology, 5.0)?;
            l
        }
        None => Vec::new(),
    };
    let pairs = training::pair(&regs);
    if pairs.neutral.len() < 2 {
        return Err(Error::file(
            &o.registrations,
            format!(
                "{} neutral face(s): a shape model needs at least 2",
                pairs.neutral.len()
            ),
        ));
    }
    let neutral_regs: Vec<Registration> = pairs.neutral.iter().map(|&i| regs[i].clone()).collect();
    progress.loading(regs.len());
    let mut neutral = training::load(&neutral_regs, &topology, &|| progress.loaded_one())?;
    progress.step("aligning");
    let anchor = o.reference.as_ref().map(|_| topology.positions.as_slice());
    let alignment = align(&mut neutral, anchor, o.align)?;
    Ok(Training {
        registrations: regs,
        skipped,
        pairs,
        topology,
        reference_landmarks: ref_lms,
        neutral,
        alignment,
    })
}

pub fn build(o: &Options, progress: &dyn Progress) -> Result<(Momo, Report)> {
    let start = Instant::now();
    let Training {
        registrations: regs,
        skipped,
        pairs,
        topology,
        reference_landmarks: ref_lms,
        neutral,
        alignment,
    } = training_data(o, progress)?;
    let tick = || progress.loaded_one();

    // Read before the PCAs, so that a broken scan or texture stops the build early.
    let n_points = topology.positions.len();
    let (observations, color_scans) = match o.color {
        ColorPart::Auto | ColorPart::Scans
            if !(o.color_distance.is_finite() && o.color_distance > 0.0) =>
        {
            return Err(Error::config(format!(
                "--color-distance must be a positive number of mm, got {}",
                o.color_distance
            )));
        }
        ColorPart::Auto | ColorPart::Scans => {
            let neutral_regs: Vec<Registration> =
                pairs.neutral.iter().map(|&i| regs[i].clone()).collect();
            progress.scans(neutral_regs.len());
            let (obs, scans) =
                color::scans::observations(&neutral_regs, n_points, o.color_distance, &tick)
                    .map_err(|e| match e.path().map(std::path::Path::to_path_buf) {
                        // The way around a scan whose colours cannot be read, said where it
                        // stops the build.
                        Some(p) => Error::file(
                            &p,
                            Error::new(
                                e.kind(),
                                format!(
                                    "{} (--color prior builds without the scans' colours)",
                                    e.message()
                                ),
                            ),
                        ),
                        None => e,
                    })?;
            (Some(obs), scans)
        }
        ColorPart::Prior | ColorPart::None => (None, Vec::new()),
    };
    let colored = color_scans.iter().filter(|s| s.used()).count();
    let use_scans = match o.color {
        ColorPart::Scans if colored < 2 => {
            return Err(Error::file(
                &o.registrations,
                match color_scans.iter().find(|s| s.used()) {
                    None => format!(
                        "--color scans: none of the {} neutral faces' scans has colours (vertex \
                         colours, or an OBJ texture) within {} mm of its registration",
                        color_scans.len(),
                        o.color_distance
                    ),
                    Some(s) => format!(
                        "--color scans: only the scan of {} has colours; a colour model needs at \
                         least 2",
                        s.name
                    ),
                },
            ));
        }
        ColorPart::Scans => true,
        ColorPart::Auto => colored >= 2,
        ColorPart::Prior | ColorPart::None => false,
    };
    let color_fallback = (o.color == ColorPart::Auto && !use_scans).then(|| match colored {
        0 => "no scan has colours".to_string(),
        _ => "only 1 scan has colours; a colour model needs at least 2".to_string(),
    });

    let expression = if pairs.expressions.is_empty() {
        None
    } else {
        let expr_regs: Vec<Registration> = pairs
            .expressions
            .iter()
            .map(|&(e, _)| regs[e].clone())
            .collect();
        let mut diff = training::load(&expr_regs, &topology, &tick)?;
        for (j, &(_, n)) in pairs.expressions.iter().enumerate() {
            let k = pairs.neutral.iter().position(|&i| i == n).unwrap_or(0);
            let base = points(neutral.col_as_slice(k));
            let t = rigid(&points(diff.col_as_slice(j)), &base)?;
            for (c, b) in diff.col_as_slice_mut(j).chunks_exact_mut(3).zip(&base) {
                let p = apply(&t, [c[0], c[1], c[2]]);
                for a in 0..3 {
                    c[a] = p[a] - b[a];
                }
            }
        }
        Some(diff)
    };

    let noise = o.noise_variance.map_or(Noise::Ppca, Noise::Fixed);
    progress.step("shape PCA");
    let (shape, shape_report) = pca(
        neutral,
        &pca::Options {
            max_rank: o.rank,
            variance: o.variance,
            noise,
        },
    )
    .map_err(|e| e.in_file(&o.registrations))?;
    let (expression, expression_report) = match expression {
        None => (None, None),
        Some(diff) if diff.ncols() < 2 => {
            return Err(Error::file(
                &o.registrations,
                "1 expression pair: an expression model needs at least 2",
            ))
        }
        Some(diff) => {
            progress.step("expression PCA");
            let (p, r) = pca(
                diff,
                &pca::Options {
                    max_rank: o.expression_rank,
                    variance: 1.0,
                    noise,
                },
            )
            .map_err(|e| e.in_file(&o.registrations))?;
            (Some(p), Some(r))
        }
    };
    let mut reference = topology.clone();
    reference.positions = points(&shape.mean);
    reference.colors = None;
    let landmarks = carry_landmarks(&ref_lms, &topology, &reference);
    let mut report = Report {
        registrations: regs.len(),
        skipped,
        neutral: pairs.neutral.len(),
        expressions: pairs.expressions.len(),
        alignment,
        shape: shape_report,
        expression: expression_report,
        color_scans,
        color: None,
        color_fallback,
        seconds: 0.0,
    };
    let info = ModelInfo {
        build_time: crate::output::now(),
        builder_name: format!("facemorph {} build-model", env!("CARGO_PKG_VERSION")),
        parameters: vec![
            ("alignment".into(), format!("{:?}", o.align).to_lowercase()),
            (
                "registrations".into(),
                o.registrations.display().to_string(),
            ),
            ("neutralFaces".into(), report.neutral.to_string()),
            ("expressionPairs".into(), report.expressions.to_string()),
        ],
    };
    let mut momo = Momo {
        reference,
        shape,
        expression,
        color: None,
        landmarks,
        info,
    };
    match observations {
        Some(obs) if use_scans => {
            progress.step("colour model");
            let r = color::attach_scans(&mut momo, &obs, &Default::default())
                .map_err(|e| e.in_file(&o.registrations))?;
            report.color = Some(r);
        }
        _ if o.color == ColorPart::None => {}
        _ => {
            progress.step("colour prior");
            color::attach_prior(&mut momo, &Default::default())?;
        }
    }
    report.seconds = start.elapsed().as_secs_f64();
    Ok((momo, report))
}

/// Landmarks on `from` moved to the same triangle and barycentric weights on `to` (same
/// topology).
fn carry_landmarks(lms: &[Landmark], from: &TriangleMesh, to: &TriangleMesh) -> Vec<Landmark> {
    lms.iter()
        .map(|l| {
            let s = from.locate(l.point);
            let mut p = [0.0; 3];
            for (&v, w) in s.vertices.iter().zip(s.weights) {
                for a in 0..3 {
                    p[a] += w * to.positions[v as usize][a];
                }
            }
            Landmark {
                id: l.id.clone(),
                point: p,
                noise: l.noise,
            }
        })
        .collect()
}
