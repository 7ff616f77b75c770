//! What the viewer can open, loaded into memory: pure Rust, no UI, so tests need no GPU.
//!
//! [`open`] picks the kind from the path: a directory with `report.json` is a registration
//! result; `.h5` is a prior or model (statismo layout, either one model at the root as this
//! project writes, or BFM-2017's `/shape`, `/expression`, `/color` groups); `.ply`/`.obj` is a
//! mesh, shown with the landmarks of a file beside it with the same stem, if any; a directory
//! with `fit.json` is a fit of a model to a photo ([`facemorph::fit::result`]).

use facemorph::fit::result::{self as fit, FitFolder};
use facemorph::gp::file as files;
use facemorph::gp::LowRankGp;
use facemorph::landmarks::{self, Landmark};
use facemorph::mesh::TriangleMesh;
use facemorph::statismo::{self, ModelInfo, StatismoModel};
use std::path::{Path, PathBuf};

/// Coefficient sliders shown per part.
pub const SLIDERS_PER_PART: usize = 20;
/// Landmark file extensions looked for beside a mesh, in order.
pub const LANDMARK_EXTS: [&str; 5] = ["json", "ljson", "pts", "tlms", "csv"];

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PartKind {
    Shape,
    Expression,
    Colour,
}

impl PartKind {
    pub fn label(self) -> &'static str {
        match self {
            PartKind::Shape => "shape",
            PartKind::Expression => "expression",
            PartKind::Colour => "colour",
        }
    }
}

/// One linear Gaussian part of a model: values(α) = mean + Σ αᵢ √λᵢ φᵢ over 3N numbers.
/// For shape the values are displacements of `Model::reference`; for expression, displacements
/// added to the shape; for colour, RGB in [0, 1].
#[derive(Debug)]
pub struct Part {
    pub kind: PartKind,
    pub gp: LowRankGp,
}

impl Part {
    pub fn values(&self, alpha: &[f64]) -> Vec<f64> {
        self.gp.instance(alpha)
    }
}

#[derive(Debug)]
pub struct Model {
    pub path: PathBuf,
    pub info: ModelInfo,
    /// True for priors (built from a kernel); false for models learned from data, posteriors, etc.
    pub is_prior: bool,
    pub reference: TriangleMesh,
    pub parts: Vec<Part>,
    /// Per-vertex marginal standard deviation of the shape part (mm, norm over x, y, z).
    pub shape_sd: Vec<f64>,
}

impl Model {
    pub fn part(&self, kind: PartKind) -> Option<&Part> {
        self.parts.iter().find(|p| p.kind == kind)
    }

    /// Mesh positions and per-vertex colours (if a colour part exists) for coefficients per part
    /// (`alphas[i]` belongs to `parts[i]`).
    pub fn instance(&self, alphas: &[Vec<f64>]) -> (Vec<[f64; 3]>, Option<Vec<[f32; 3]>>) {
        let mut pos = self.reference.positions.clone();
        let mut colours = None;
        for (part, alpha) in self.parts.iter().zip(alphas) {
            let v = part.values(alpha);
            match part.kind {
                PartKind::Shape | PartKind::Expression => {
                    for (p, d) in pos.iter_mut().zip(v.chunks_exact(3)) {
                        for a in 0..3 {
                            p[a] += d[a];
                        }
                    }
                }
                PartKind::Colour => {
                    colours = Some(
                        v.chunks_exact(3)
                            .map(|c| [0, 1, 2].map(|a| c[a].clamp(0.0, 1.0) as f32))
                            .collect(),
                    );
                }
            }
        }
        (pos, colours)
    }

    /// Lines of kernel / provenance information for the side panel.
    pub fn info_lines(&self) -> Vec<String> {
        let mut out = vec![
            format!("builder: {}", self.info.builder_name),
            format!("built: {}", self.info.build_time),
            format!(
                "{} vertices, {} triangles",
                self.reference.positions.len(),
                self.reference.triangles.len()
            ),
        ];
        for p in &self.parts {
            let total: f64 = p.gp.variance.iter().sum();
            out.push(format!(
                "{}: rank {}, total variance {:.1} ",
                p.kind.label(),
                p.gp.rank(),
                total
            ));
        }
        for (k, v) in &self.info.parameters {
            if k == "config" {
                continue; // long TOML; the kernel line says what it built
            }
            let v = v.trim();
            let short: String = v.chars().take(300).collect();
            out.push(format!(
                "{k}: {short}{}",
                if v.len() > short.len() { "…" } else { "" }
            ));
        }
        out
    }
}

#[derive(Debug)]
pub struct MeshDoc {
    pub path: PathBuf,
    pub mesh: TriangleMesh,
    pub landmarks: Option<(PathBuf, Vec<Landmark>)>,
    /// A landmark file that exists beside the mesh but could not be read.
    pub landmark_error: Option<String>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Level {
    pub regularization: f64,
    pub outlier_threshold: Option<f64>,
    pub cost: f64,
    pub points_used: u64,
    pub mean_distance: f64,
    pub p95_distance: f64,
    pub iterations: Option<u64>,
    pub seconds: f64,
}

#[derive(Debug)]
pub struct Registration {
    pub dir: PathBuf,
    pub name: String,
    pub status: String,
    pub target_path: PathBuf,
    pub target: TriangleMesh,
    pub registered: TriangleMesh,
    /// Distance of each registered vertex to the target (mm).
    pub distances: Vec<f64>,
    pub levels: Vec<Level>,
    pub mean_distance: Option<f64>,
    pub p95_distance: Option<f64>,
}

#[derive(Debug)]
pub enum Document {
    Model(Box<Model>),
    Mesh(Box<MeshDoc>),
    Registration(Box<Registration>),
    Fit(Box<FitFolder>),
}

impl Document {
    pub fn kind(&self) -> &'static str {
        match self {
            Document::Model(m) if m.is_prior => "prior",
            Document::Model(_) => "model",
            Document::Mesh(_) => "mesh",
            Document::Registration(_) => "registration",
            Document::Fit(_) => "fit",
        }
    }
    pub fn path(&self) -> &Path {
        match self {
            Document::Model(m) => &m.path,
            Document::Mesh(m) => &m.path,
            Document::Registration(r) => &r.dir,
            Document::Fit(f) => &f.dir,
        }
    }
}

/// Opens any file the viewer understands. Errors are one human-readable message.
pub fn open(path: &Path) -> Result<Document, String> {
    let fit_doc = |p: &Path| {
        fit::read(p)
            .map(|f| Document::Fit(Box::new(f)))
            .map_err(|e| e.to_string())
    };
    if path.is_dir() {
        if path.join("report.json").is_file() {
            return open_registration(path).map(|r| Document::Registration(Box::new(r)));
        }
        if path.join(fit::FILE).is_file() {
            return fit_doc(path);
        }
        return Err(format!(
            "{}: a folder, but neither a registration result (no report.json) nor a fit (no {})",
            path.display(),
            fit::FILE
        ));
    }
    if !path.exists() {
        return Err(format!("{}: no such file", path.display()));
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    match ext.as_deref() {
        Some("h5") | Some("hdf5") => open_model(path).map(|m| Document::Model(Box::new(m))),
        Some("ply") | Some("obj") => open_mesh(path).map(|m| Document::Mesh(Box::new(m))),
        Some("json") if path.file_name().is_some_and(|n| n == fit::FILE) => fit_doc(path),
        Some("json") if path.file_name().is_some_and(|n| n == "report.json") => {
            let dir = path.parent().unwrap_or(Path::new("."));
            open_registration(dir).map(|r| Document::Registration(Box::new(r)))
        }
        _ => Err(format!(
            "{}: unknown kind of file (expected a .h5 prior or model, a .ply/.obj mesh, or a \
             registration or fit folder)",
            path.display()
        )),
    }
}

pub fn open_model(path: &Path) -> Result<Model, String> {
    let file = statismo::open_file(path).map_err(|e| e.to_string())?;
    let has_group = |g: &str| file.group(g).is_ok();
    let (reference, info, parts) = if has_group("shape") {
        // BFM-2017 layout: every part's mean is stored as is (positions for shape).
        let shape = statismo::read_from_group(&file, "shape", path).map_err(|e| e.to_string())?;
        let info = shape.info.clone();
        let reference = TriangleMesh::new(
            shape.points.iter().map(|p| p.map(|v| v as f64)).collect(),
            shape.cells.clone(),
        )
        .map_err(|e| format!("{}: /shape: {e}", path.display()))?;
        let mut parts = vec![Part {
            kind: PartKind::Shape,
            gp: files::from_statismo(shape, path).map_err(|e| e.to_string())?,
        }];
        for (group, kind) in [
            ("expression", PartKind::Expression),
            ("color", PartKind::Colour),
        ] {
            if !has_group(group) {
                continue;
            }
            let m = statismo::read_from_group(&file, group, path).map_err(|e| e.to_string())?;
            if m.points.len() != reference.positions.len() {
                return Err(format!(
                    "{}: /{group} has {} points, /shape {}",
                    path.display(),
                    m.points.len(),
                    reference.positions.len()
                ));
            }
            parts.push(Part {
                kind,
                gp: raw_part(m, &reference),
            });
        }
        (reference, info, parts)
    } else {
        drop(file);
        let (gp, info) = files::read_gp(path).map_err(|e| e.to_string())?;
        let reference = gp.reference.clone();
        (
            reference,
            info,
            vec![Part {
                kind: PartKind::Shape,
                gp,
            }],
        )
    };
    let is_prior =
        info.builder_name.contains("prior") || info.parameters.iter().any(|(k, _)| k == "kernel");
    let shape_sd = parts[0]
        .gp
        .marginal_variance()
        .iter()
        .map(|v| (v[0] + v[1] + v[2]).sqrt())
        .collect();
    Ok(Model {
        path: path.to_owned(),
        info,
        is_prior,
        reference,
        parts,
        shape_sd,
    })
}

/// A part whose mean is used as stored (expression offsets, colours).
fn raw_part(m: StatismoModel, reference: &TriangleMesh) -> LowRankGp {
    LowRankGp {
        reference: reference.clone(),
        mean: m.mean.iter().map(|&v| v as f64).collect(),
        basis: m.basis,
        variance: m.variance.iter().map(|&v| v.max(0.0) as f64).collect(),
        noise_variance: m.noise_variance as f64,
    }
}

/// The first landmark file beside `mesh_path` with the same stem.
pub fn landmarks_beside(mesh_path: &Path) -> Option<PathBuf> {
    LANDMARK_EXTS
        .iter()
        .map(|e| mesh_path.with_extension(e))
        .find(|p| p.is_file())
}

pub fn open_mesh(path: &Path) -> Result<MeshDoc, String> {
    let mesh = TriangleMesh::read(path).map_err(|e| e.to_string())?;
    let (mut lms, mut landmark_error) = (None, None);
    if let Some(lp) = landmarks_beside(path) {
        match landmarks::read(&lp) {
            Ok(l) => lms = Some((lp, l)),
            Err(e) => landmark_error = Some(e.to_string()),
        }
    }
    Ok(MeshDoc {
        path: path.to_owned(),
        mesh,
        landmarks: lms,
        landmark_error,
    })
}

fn read_distances(path: &Path, n: usize) -> Result<Vec<f64>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut d = vec![f64::NAN; n];
    for (line_no, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || (line_no == 0 && line.starts_with("vertex")) {
            continue;
        }
        let bad = || {
            format!(
                "{}: line {}: expected 'vertex,distance'",
                path.display(),
                line_no + 1
            )
        };
        let (v, x) = line.split_once(',').ok_or_else(bad)?;
        let v: usize = v.trim().parse().map_err(|_| bad())?;
        let x: f64 = x.trim().parse().map_err(|_| bad())?;
        if v >= n {
            return Err(format!(
                "{}: line {}: vertex {v} but the registration has {n} vertices",
                path.display(),
                line_no + 1
            ));
        }
        d[v] = x;
    }
    Ok(d)
}

pub fn open_registration(dir: &Path) -> Result<Registration, String> {
    let report_path = dir.join("report.json");
    let text = std::fs::read_to_string(&report_path)
        .map_err(|e| format!("{}: {e}", report_path.display()))?;
    let report: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| format!("{}: not valid JSON: {e}", report_path.display()))?;
    let status = report["status"].as_str().unwrap_or("?").to_string();
    if status != "ok" {
        let err = report["error"].as_str().unwrap_or("no error message");
        return Err(format!(
            "{}: the registration did not succeed (status {status}): {err}",
            dir.display()
        ));
    }
    let mesh_field = report["mesh"]
        .as_str()
        .ok_or_else(|| format!("{}: no \"mesh\" (the target's path)", report_path.display()))?;
    let target_path = resolve_target(dir, Path::new(mesh_field)).ok_or_else(|| {
        format!(
            "{}: target mesh {mesh_field} not found",
            report_path.display()
        )
    })?;
    let target = TriangleMesh::read(&target_path).map_err(|e| e.to_string())?;
    let registered = TriangleMesh::read(&dir.join("registered.ply")).map_err(|e| e.to_string())?;
    let distances = read_distances(&dir.join("distances.csv"), registered.positions.len())?;
    let reg = &report["registration"];
    let f = |v: &serde_json::Value, k: &str| v[k].as_f64();
    let levels = reg["levels"]
        .as_array()
        .map(|ls| {
            ls.iter()
                .map(|l| Level {
                    regularization: f(l, "regularization").unwrap_or(f64::NAN),
                    outlier_threshold: f(l, "outlier_threshold"),
                    cost: f(l, "cost").unwrap_or(f64::NAN),
                    points_used: l["points_used"].as_u64().unwrap_or(0),
                    mean_distance: f(l, "mean_distance").unwrap_or(f64::NAN),
                    p95_distance: f(l, "p95_distance").unwrap_or(f64::NAN),
                    iterations: l["iterations"].as_u64(),
                    seconds: f(l, "seconds").unwrap_or(f64::NAN),
                })
                .collect()
        })
        .unwrap_or_default();
    Ok(Registration {
        dir: dir.to_owned(),
        name: report["name"].as_str().map_or_else(
            || {
                dir.file_name()
                    .map(|n| n.to_string_lossy().to_string())
                    .unwrap_or_default()
            },
            str::to_string,
        ),
        status,
        target_path,
        target,
        registered,
        distances,
        levels,
        mean_distance: f(reg, "mean_distance"),
        p95_distance: f(reg, "p95_distance"),
    })
}

/// report.json's "mesh" is as given on the command line: absolute, relative to the working
/// directory of the run, or (written by hand) relative to the folder. Try those, then each
/// ancestor of the folder (runs are usually started from the project root).
fn resolve_target(dir: &Path, mesh: &Path) -> Option<PathBuf> {
    if mesh.is_absolute() {
        return mesh.is_file().then(|| mesh.to_owned());
    }
    let abs_dir = dir.canonicalize().unwrap_or_else(|_| dir.to_owned());
    std::iter::once(PathBuf::from(mesh))
        .chain(abs_dir.ancestors().map(|a| a.join(mesh)))
        .find(|p| p.is_file())
}
