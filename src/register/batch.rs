//! The batch runner of `facemorph register`: Algorithm 1 over a folder (or manifest) of targets,
//! with per-target failure isolation, atomic outputs, resume and sharding.
//!
//! Each target's outputs go to `OUT/<name>/` (registered mesh, per-vertex distances, coefficients,
//! report, picture), a result folder of [`crate::output::result`]: written under a temporary name
//! and renamed into place with a marker of its recipe, so a folder that exists is complete, a
//! killed run leaves nothing half-written under a real name, and `--resume` keeps only results of
//! the same prior, target files and options.

use super::lines::{self, Lines};
use super::{register_with_progress, Input, Options};
use crate::error::{Error, Result};
use crate::gp::file::read_gp;
use crate::landmarks;
use crate::mesh::TriangleMesh;
use crate::output::result::{self, Recipe};
use crate::output::{guard, name};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Clone, Debug)]
pub struct TargetFiles {
    pub name: String,
    pub mesh: PathBuf,
    pub landmarks: Option<PathBuf>,
    pub lines: Option<PathBuf>,
}

const MESH_EXT: [&str; 2] = ["ply", "obj"];
const LANDMARK_EXT: [&str; 5] = ["json", "ljson", "pts", "tlms", "csv"];

/// Targets from a folder (each mesh with landmarks of the same stem, optional `<stem>.lines.json`)
/// or a manifest (lines of `mesh[,landmarks[,lines]]`, paths relative to the manifest).
pub fn discover(targets: &Path) -> Result<Vec<TargetFiles>> {
    let mut out = Vec::new();
    if targets.is_dir() {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(targets)
            .map_err(|e| Error::file(targets, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        entries.sort();
        for mesh in &entries {
            let ext = mesh
                .extension()
                .map(|e| e.to_string_lossy().to_lowercase())
                .unwrap_or_default();
            if !MESH_EXT.contains(&ext.as_str()) {
                continue;
            }
            let stem = mesh
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default();
            let landmarks = LANDMARK_EXT
                .iter()
                .map(|e| targets.join(format!("{stem}.{e}")))
                .find(|p| p.is_file());
            let l = targets.join(format!("{stem}.lines.json"));
            out.push(TargetFiles {
                name: stem,
                mesh: mesh.clone(),
                landmarks,
                lines: l.is_file().then_some(l),
            });
        }
    } else {
        if has_mesh_ext(targets) {
            return Err(Error::file(
                targets,
                "is a mesh, not a folder or manifest of targets: give its folder, or a manifest \
                 (lines of mesh[,landmarks[,lines]]) that lists it",
            ));
        }
        let text = std::fs::read_to_string(targets).map_err(|e| Error::file(targets, e))?;
        // A spreadsheet's byte-order mark is not part of the first path.
        let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
        let base = targets.parent().unwrap_or(Path::new("."));
        let mut first = true;
        for (i, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            let mesh = base.join(f[0]);
            if std::mem::replace(&mut first, false) && is_header(&f, &mesh) {
                continue;
            }
            if !has_mesh_ext(&mesh) || f.len() > 3 {
                let shown: String = line.chars().take(60).collect();
                return Err(Error::file(
                    targets,
                    format!(
                        "line {} is not a manifest line (mesh.ply or mesh.obj, then optional \
                         landmarks and lines files, comma-separated): '{shown}'",
                        i + 1
                    ),
                ));
            }
            let name = mesh
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_else(|| format!("target{i}"));
            out.push(TargetFiles {
                name,
                mesh,
                landmarks: f.get(1).filter(|s| !s.is_empty()).map(|s| base.join(s)),
                lines: f.get(2).filter(|s| !s.is_empty()).map(|s| base.join(s)),
            });
        }
    }
    let mut seen = std::collections::HashSet::new();
    for t in &out {
        if !seen.insert(&t.name) {
            return Err(Error::file(
                targets,
                format!("two targets are named '{}'; names must be unique", t.name),
            ));
        }
    }
    if out.is_empty() {
        return Err(Error::file(targets, "no target meshes (.ply, .obj) found"));
    }
    Ok(out)
}

/// Whether `p` ends in a mesh extension (.ply, .obj, any case).
fn has_mesh_ext(p: &Path) -> bool {
    p.extension()
        .is_some_and(|e| MESH_EXT.contains(&e.to_string_lossy().to_lowercase().as_str()))
}

/// Whether the first line of a manifest is a header such as `mesh,landmarks`: its first field
/// names no existing file and has no mesh extension.
fn is_header(fields: &[&str], mesh: &Path) -> bool {
    !mesh.exists() && !has_mesh_ext(mesh) && !fields[0].contains(['/', '\\'])
}

/// `i/n` → (i, n).
pub fn parse_shard(s: &str) -> Result<(usize, usize)> {
    let bad = || {
        Error::msg(format!(
            "--shard must look like i/n with 0 <= i < n, got '{s}'"
        ))
    };
    let (a, b) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

fn absolute(p: &Path) -> String {
    std::path::absolute(p)
        .unwrap_or_else(|_| p.to_path_buf())
        .display()
        .to_string()
}

#[derive(Serialize)]
struct TargetReport<'a> {
    name: &'a str,
    /// The target's stem where it was no plain folder name (`..`), mapped to `name`.
    #[serde(skip_serializing_if = "Option::is_none")]
    renamed_from: Option<String>,
    status: &'a str,
    error: Option<String>,
    /// The target as given (relative to the folder `register` ran in) and as an absolute path,
    /// so a later step (build-model's scan colours) finds it from anywhere.
    mesh: String,
    mesh_absolute: String,
    registration: Option<&'a super::Report>,
}

/// A batch of registrations (also the options of `facemorph register`).
#[derive(Clone, Debug, clap::Args, Serialize)]
pub struct Batch {
    /// The prior (or any low-rank model) to fit, statismo .h5.
    #[arg(long)]
    pub prior: PathBuf,
    /// Landmarks on the model's reference, matched to the targets' by id.
    #[arg(long)]
    pub reference_landmarks: PathBuf,
    /// Line landmarks on the reference ({"name": [[x, y, z], …]}), matched to targets' by name.
    #[arg(long)]
    pub reference_lines: Option<PathBuf>,
    /// Folder or manifest of targets.
    #[arg(long)]
    pub targets: PathBuf,
    #[arg(short, long)]
    pub output: PathBuf,
    /// Keep results that are complete and were made from the same files and settings (after a
    /// killed or partial run); the rest are registered again, saying why.
    #[arg(long)]
    pub resume: bool,
    /// Process only targets i, i+n, i+2n, … (e.g. a SLURM array's task id / count).
    #[arg(long, value_parser = parse_shard)]
    pub shard: Option<(usize, usize)>,
    /// At most this many model points in the data term (a fixed random subset; at least 100).
    #[arg(long, default_value_t = 20000, value_parser = at_least(100), allow_negative_numbers = true)]
    pub max_points: usize,
    /// L-BFGS iterations per level of the schedule (1–10000).
    #[arg(long, default_value_t = 20, value_parser = crate::flags::count(1, 10_000), allow_negative_numbers = true)]
    pub iterations: usize,
    /// Drop model points whose closest target point is on a hole or border of the target, or
    /// within this distance (mm) of a hole (the paper's 8 mm; at the outer rim only points on it
    /// are dropped). 0 keeps the band around holes too: better dense correspondence on the
    /// known-truth benchmark (0.49 against 0.51 mm), worse landmarks on the ICT faces, whose eye
    /// openings are holes (Table I 1.33 against 1.26 mm).
    #[arg(long, default_value_t = 8.0, value_parser = crate::flags::float(0.0, 1000.0), allow_negative_numbers = true)]
    pub hole_distance: f64,
    /// Skip the comparison pictures.
    #[arg(long)]
    pub no_pictures: bool,
    /// How the landmarks bring the target into the reference frame.
    #[arg(long, value_enum, default_value = "similarity")]
    pub align: super::Align,
    /// Add a target → model term to the data term (the paper's is model → target only): keeps
    /// the border band out to the target's border on clean scans that cover the reference, but
    /// follows extra surface inside the face (eyeballs, the mouth's inside) on raw ones.
    #[arg(long)]
    pub symmetric: bool,
    /// Gauss–Newton-preconditioned L-BFGS levels down to regularisation 1e-4 and the landmarks'
    /// weight never below 1e-3, instead of the paper's plain levels down to 1e-6: closer fits
    /// that keep correspondence where the prior can follow the target (known-truth benchmark at
    /// 10k vertices, rank 300: 0.37 against 0.51 mm), and lose it where it cannot (rank 150:
    /// 0.93 against 0.75 mm; a model built from 100 ICT faces' registrations is further from
    /// the FaceKit's identity space: mean principal angle 42.9° against 40.5°, with or without
    /// the landmark floor).
    #[arg(long)]
    pub gauss_newton: bool,
}

impl Batch {
    /// What shapes every result of this batch: the prior and reference files by contents, and
    /// every option except those that pick targets and outputs.
    pub fn recipe(&self) -> Result<Recipe> {
        let mut r = Recipe::new("registration");
        r.file("--prior", &self.prior)?;
        r.file("--reference-landmarks", &self.reference_landmarks)?;
        if let Some(l) = &self.reference_lines {
            r.file("--reference-lines", l)?;
        }
        r.options(
            self,
            &[
                "prior",
                "reference_landmarks",
                "reference_lines",
                "targets",
                "output",
                "resume",
                "shard",
            ],
        );
        Ok(r)
    }

    /// Algorithm 1's options with this batch's overrides.
    pub fn options(&self) -> Options {
        let base = if self.gauss_newton {
            Options::gauss_newton()
        } else {
            Options::default()
        };
        let mut options = Options {
            align: self.align,
            max_points: self.max_points,
            hole_distance: self.hole_distance,
            symmetric: self.symmetric,
            ..base
        };
        for l in &mut options.levels {
            l.iterations = self.iterations;
        }
        options
    }
}

/// A count ≥ `min` (zero model points would reject every point and blame the landmarks; a
/// handful cannot pin a face).
fn at_least(min: usize) -> impl crate::flags::Parser<usize> {
    move |s: &str| match s.trim().parse::<usize>() {
        Ok(v) if v >= min => Ok(v),
        Ok(_) => Err(format!("must be ≥ {min}")),
        Err(e) => Err(e.to_string()),
    }
}

/// One target's outcome, as the summary table shows it.
pub struct Row {
    pub name: String,
    /// Whether the target has a registration (made now or kept from an earlier run).
    pub ok: bool,
    pub status: String,
    pub mean: f64,
    pub p95: f64,
    pub secs: f64,
}

/// What a batch tells its caller while it runs (the CLI draws a progress bar from it).
pub trait Progress {
    fn start(&self, _targets: usize) {}
    fn target(&self, _name: &str) {}
    fn level(&self, _name: &str, _level: usize, _levels: usize) {}
    fn failed(&self, _name: &str, _error: &Error) {}
    /// Something the user should know that does not stop the target: a repaired scan, a kept
    /// result that is registered again, an implausible size (one line).
    fn warn(&self, _name: &str, _message: &str) {}
    fn finished_one(&self) {}
    fn finish(&self) {}
}

/// No progress reports.
pub struct Quiet;
impl Progress for Quiet {}

pub fn run(a: &Batch, progress: &dyn Progress) -> Result<Vec<Row>> {
    let mut targets = discover(&a.targets)?;
    if let Some((i, n)) = a.shard {
        targets = targets
            .into_iter()
            .enumerate()
            .filter(|(k, _)| k % n == i)
            .map(|(_, t)| t)
            .collect();
    }
    let renamed = result_names(&mut targets)?;
    check_outputs(a, &targets)?;
    let (gp, _) = read_gp(&a.prior)?;
    let ref_lms = landmarks::read_3d(&a.reference_landmarks)?;
    landmarks::check_on_mesh(&a.reference_landmarks, &ref_lms, &gp.reference, 5.0)?;
    landmarks::check_spread(&a.reference_landmarks, &ref_lms)?;
    let ref_lines = match &a.reference_lines {
        Some(p) => Some(lines::snap_to_vertices(&lines::read(p)?, &gp.reference)),
        None => None,
    };
    let options = a.options();
    let recipe = a.recipe()?;
    std::fs::create_dir_all(&a.output).map_err(|e| Error::file(&a.output, e))?;
    result::remove_stale_partials(&a.output, None);
    progress.start(targets.len());
    for t in targets.iter().filter(|t| renamed.contains_key(&t.name)) {
        progress.warn(
            &t.name,
            &format!(
                "{}: its stem '{}' is not a plain folder name; its result goes to {}",
                t.mesh.display(),
                renamed[&t.name],
                a.output.join(&t.name).display()
            ),
        );
    }
    let mut rows = Vec::new();
    for t in &targets {
        let dir = a.output.join(&t.name);
        let recipe = target_recipe(&recipe, t)?;
        if a.resume && dir.exists() {
            match result::check_current(&dir, &recipe).and_then(|()| kept(&t.name, &dir, &gp)) {
                Ok(row) => {
                    rows.push(row);
                    progress.finished_one();
                    continue;
                }
                Err(why) => progress.warn(
                    &t.name,
                    &format!("the kept result is not usable ({why}); registering it again"),
                ),
            }
        }
        progress.target(&t.name);
        let start = Instant::now();
        // A folder that is not facemorph's is never replaced: fail this target before the work.
        let done = result::check_replaceable(&dir).and_then(|()| {
            register_one(
                &gp,
                &ref_lms,
                ref_lines.as_ref(),
                t,
                &options,
                !a.no_pictures,
                progress,
            )
        });
        let renamed_from = renamed.get(&t.name).cloned();
        let row = match done {
            Ok((files, report)) => {
                let r = TargetReport {
                    name: &t.name,
                    renamed_from,
                    status: "ok",
                    error: None,
                    mesh: t.mesh.display().to_string(),
                    mesh_absolute: absolute(&t.mesh),
                    registration: Some(&report),
                };
                publish(&dir, &recipe, files, &r)?;
                Row {
                    name: t.name.clone(),
                    ok: true,
                    status: "ok".into(),
                    mean: report.mean_distance,
                    p95: report.p95_distance,
                    secs: start.elapsed().as_secs_f64(),
                }
            }
            Err(e) => {
                progress.failed(&t.name, &e);
                let r = TargetReport {
                    name: &t.name,
                    renamed_from,
                    status: "failed",
                    error: Some(e.to_string()),
                    mesh: t.mesh.display().to_string(),
                    mesh_absolute: absolute(&t.mesh),
                    registration: None,
                };
                // Where the folder is someone else's, the failure is only reported.
                if result::check_replaceable(&dir).is_ok() {
                    publish(&dir, &recipe, Vec::new(), &r)?;
                }
                Row {
                    name: t.name.clone(),
                    ok: false,
                    status: "failed".into(),
                    mean: f64::NAN,
                    p95: f64::NAN,
                    secs: start.elapsed().as_secs_f64(),
                }
            }
        };
        rows.push(row);
        progress.finished_one();
    }
    progress.finish();
    Ok(rows)
}

/// Maps target names that are not plain folder names (`..` from `...obj`) to safe ones and
/// refuses two targets with one result folder; returns the new names with the old ones.
fn result_names(targets: &mut [TargetFiles]) -> Result<BTreeMap<String, String>> {
    let mut renamed = BTreeMap::new();
    for t in targets.iter_mut() {
        let (name, mapped) = name::result_name(std::ffi::OsStr::new(&t.name));
        if mapped {
            let from = std::mem::replace(&mut t.name, name);
            renamed.insert(t.name.clone(), from);
        }
    }
    name::check_unique(targets.iter().map(|t| (t.name.as_str(), t.mesh.as_path())))?;
    Ok(renamed)
}

/// Refuses, before any work, an output folder that is a file, or that is, contains or lies
/// inside an input.
fn check_outputs(a: &Batch, targets: &[TargetFiles]) -> Result<()> {
    if a.output.exists() && !a.output.is_dir() {
        return Err(Error::file(
            &a.output,
            "exists and is a file, not a folder: the output of register is a folder",
        ));
    }
    let mut inputs: Vec<(&str, &Path)> = vec![
        ("--prior", &a.prior),
        ("--reference-landmarks", &a.reference_landmarks),
        ("--targets", &a.targets),
    ];
    if let Some(l) = &a.reference_lines {
        inputs.push(("--reference-lines", l));
    }
    for t in targets {
        inputs.push(("a target", &t.mesh));
        for p in t.landmarks.iter().chain(&t.lines) {
            inputs.push(("a target's landmarks", p));
        }
    }
    guard::apart(&[("-o", &a.output)], &inputs)
}

/// The batch's recipe with one target's files.
fn target_recipe(batch: &Recipe, t: &TargetFiles) -> Result<Recipe> {
    let mut r = batch.clone();
    r.file("target mesh", &t.mesh)?;
    if let Some(l) = &t.landmarks {
        r.file("target landmarks", l)?;
    }
    if let Some(l) = &t.lines {
        r.file("target lines", l)?;
    }
    Ok(r)
}

/// The row of a target's kept result (`--resume`), after checking it: a report that parses, and
/// for a registered target a `registered.ply` that reads with the model's vertex count and a
/// `coefficients.json` with the model's rank. Err says what is wrong, and the target is redone.
fn kept(name: &str, dir: &Path, gp: &crate::gp::LowRankGp) -> std::result::Result<Row, String> {
    let rp = dir.join("report.json");
    let text = std::fs::read_to_string(&rp).map_err(|e| format!("{}: {e}", rp.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", rp.display()))?;
    let status = v["status"].as_str().unwrap_or_default();
    let g = |k: &str| v["registration"][k].as_f64();
    let row = |ok: bool, mean: f64, p95: f64, secs: f64| Row {
        name: name.to_string(),
        ok,
        status: format!("{status} (kept)"),
        mean,
        p95,
        secs,
    };
    match status {
        "failed" if v["error"].is_string() => Ok(row(false, f64::NAN, f64::NAN, f64::NAN)),
        "ok" => {
            let (Some(mean), Some(p95), Some(secs)) =
                (g("mean_distance"), g("p95_distance"), g("seconds"))
            else {
                return Err(format!("{}: no registration figures", rp.display()));
            };
            let mp = dir.join("registered.ply");
            let mesh = TriangleMesh::read(&mp).map_err(|e| e.to_string())?;
            if mesh.positions.len() != gp.n_points() {
                return Err(format!(
                    "{}: {} vertices, the model has {}",
                    mp.display(),
                    mesh.positions.len(),
                    gp.n_points()
                ));
            }
            let cp = dir.join("coefficients.json");
            let coefficients: Vec<f64> = std::fs::read_to_string(&cp)
                .map_err(|e| e.to_string())
                .and_then(|t| serde_json::from_str(&t).map_err(|e| e.to_string()))
                .map_err(|e| format!("{}: {e}", cp.display()))?;
            if coefficients.len() != gp.rank() {
                return Err(format!(
                    "{}: {} coefficients, the model has rank {}",
                    cp.display(),
                    coefficients.len(),
                    gp.rank()
                ));
            }
            Ok(row(true, mean, p95, secs))
        }
        _ => Err(format!(
            "{}: status is neither \"ok\" nor \"failed\"",
            rp.display()
        )),
    }
}

type Files = Vec<(String, Vec<u8>)>;

fn register_one(
    gp: &crate::gp::LowRankGp,
    ref_lms: &[landmarks::Landmark],
    ref_lines: Option<&BTreeMap<String, Vec<u32>>>,
    t: &TargetFiles,
    opts: &Options,
    pictures: bool,
    progress: &dyn Progress,
) -> Result<(Files, super::Report)> {
    let (mesh, dropped) = TriangleMesh::read_dropping_degenerate(&t.mesh)?;
    if dropped > 0 {
        progress.warn(
            &t.name,
            &format!(
                "{}: dropped {dropped} degenerate triangle{} (zero area or a repeated vertex)",
                t.mesh.display(),
                if dropped == 1 { "" } else { "s" }
            ),
        );
    }
    let lp = t
        .landmarks
        .as_ref()
        .ok_or_else(|| Error::file(&t.mesh, "no landmark file of the same name"))?;
    let lms = landmarks::read_3d(lp)?;
    if opts.align != super::Align::None {
        landmarks::check_spread(lp, &lms)?;
    }
    if let Err(why) = landmarks::size::check_face_size(Some(&mesh), Some(&lms)) {
        progress.warn(&t.name, &format!("{}: {why}", t.mesh.display()));
    }
    let tlines: Option<Lines> = match &t.lines {
        Some(p) => Some(lines::read(p)?),
        None => None,
    };
    let input = Input {
        model: gp,
        reference_landmarks: ref_lms,
        target: &mesh,
        target_landmarks: &lms,
        lines: ref_lines.zip(tlines.as_ref()),
    };
    let on_level = |k: usize, n: usize| progress.level(&t.name, k, n);
    let r = register_with_progress(&input, opts, &on_level).map_err(|e| e.in_file(&t.mesh))?;
    let mut files: Files = vec![("registered.ply".into(), r.mesh.to_ply_bytes())];
    let mut d = String::from("vertex,distance\n");
    for (i, x) in r.distances.iter().enumerate() {
        d.push_str(&format!("{i},{x}\n"));
    }
    files.push(("distances.csv".into(), d.into_bytes()));
    files.push((
        "coefficients.json".into(),
        serde_json::to_vec(&r.alpha).map_err(|e| Error::msg(e.to_string()))?,
    ));
    if pictures {
        files.push((
            "comparison.png".into(),
            crate::render::pictures::comparison_png(&mesh, &r.mesh, &r.distances)?,
        ));
    }
    Ok((files, r.report))
}

/// Writes a target's result folder (its files, then `report.json`) through [`result::publish`].
fn publish(dir: &Path, recipe: &Recipe, files: Files, report: &TargetReport) -> Result<()> {
    let text = serde_json::to_string_pretty(report).map_err(|e| Error::msg(e.to_string()))?;
    result::publish(dir, recipe, |tmp| {
        for (f, bytes) in files
            .iter()
            .map(|(f, b)| (f.as_str(), b.as_slice()))
            .chain([("report.json", text.as_bytes())])
        {
            let p = tmp.join(f);
            std::fs::write(&p, bytes).map_err(|e| Error::file(&p, e))?;
        }
        Ok(())
    })
}
