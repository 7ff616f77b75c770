//! `facemorph eval`: how good a folder of registrations (`facemorph register` output) is.
//!
//! - `eval landmarks`: the paper's Table I. Each reference landmark is placed on the reference
//!   surface (closest point, as a triangle and barycentric weights), carried to every registered
//!   mesh (same topology) by those weights, and compared with the target's annotated landmark of
//!   the same id. Mean ± std (population std, mm) per face region of the iBUG 68 scheme.
//! - `eval correspondence`: where the true correspondence is known (`TRUTH/<name>.ply` in the
//!   reference topology), the per-vertex error |registered_v − truth_v|.
//!
//! Targets whose registration failed, or whose files are missing or corrupt, are skipped with a
//! note (printed and listed under "skipped" in the JSON); bad command-line inputs are errors.

use super::files::write_atomic;
use super::register::discover;
use crate::error::{Error, Result};
use crate::landmarks::{self, Landmark};
use crate::mesh::{point_triangle_closest, TriangleMesh};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Regions of the iBUG/Multi-PIE 68 scheme (iBUG 0 is the subject's right jaw end), in the order
/// the table prints them.
pub const REGIONS: [&str; 8] = [
    "eyebrows",
    "eyes",
    "nose",
    "mouth",
    "chin",
    "right face",
    "left face",
    "other",
];

/// The region of an iBUG landmark id ("0".."67"); anything else is "other".
pub fn region(id: &str) -> &'static str {
    match id.parse::<u32>() {
        Ok(17..=26) => "eyebrows",
        Ok(36..=47) => "eyes",
        Ok(27..=35) => "nose",
        Ok(48..=67) => "mouth",
        Ok(6..=10) => "chin",
        Ok(0..=5) => "right face",
        Ok(11..=16) => "left face",
        _ => "other",
    }
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Skipped {
    pub name: String,
    pub reason: String,
}

#[derive(Clone, Debug, Serialize)]
pub struct Stats {
    pub n: usize,
    pub mean: f64,
    pub std: f64,
}

impl Stats {
    pub fn of(v: &[f64]) -> Stats {
        let n = v.len();
        if n == 0 {
            return Stats {
                n,
                mean: f64::NAN,
                std: f64::NAN,
            };
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        Stats {
            n,
            mean,
            std: var.sqrt(),
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct RegionRow {
    pub region: String,
    #[serde(flatten)]
    pub stats: Stats,
}

#[derive(Clone, Debug, Serialize)]
pub struct TargetLandmarks {
    pub name: String,
    pub n: usize,
    pub mean: f64,
    pub max: f64,
    /// Landmark id → distance (mm).
    pub distances: BTreeMap<String, f64>,
    /// Reference landmarks the target has no landmark for.
    pub missing: Vec<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct LandmarkEval {
    pub regions: Vec<RegionRow>,
    pub all: Stats,
    pub targets: Vec<TargetLandmarks>,
    pub skipped: Vec<Skipped>,
}

/// A registration whose report says "ok", with its mesh.
struct Registered {
    name: String,
    mesh: TriangleMesh,
}

/// Sub-folders of `out` (not hidden: `.name.partial` folders are unfinished), in name order; the
/// ones that cannot be used go to `skipped`, with the reason.
fn registrations(out: &Path, skipped: &mut Vec<Skipped>) -> Result<Vec<Registered>> {
    if !out.is_dir() {
        return Err(Error::file(
            out,
            "not a folder of registrations (facemorph register -o)",
        ));
    }
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(out)
        .map_err(|e| Error::file(out, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .filter(|p| {
            !p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with('.'))
        })
        .collect();
    dirs.sort();
    let mut found = Vec::new();
    for dir in dirs {
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default();
        let mut skip = |reason: String| {
            skipped.push(Skipped {
                name: name.clone(),
                reason,
            })
        };
        let rp = dir.join("report.json");
        let text = match std::fs::read_to_string(&rp) {
            Ok(t) => t,
            Err(e) => {
                skip(format!("{}: {e}", rp.display()));
                continue;
            }
        };
        let v: serde_json::Value = match serde_json::from_str(&text) {
            Ok(v) => v,
            Err(e) => {
                skip(format!("{}: corrupt report ({e})", rp.display()));
                continue;
            }
        };
        match v["status"].as_str() {
            Some("ok") => {}
            Some(s) => {
                let why = v["error"].as_str().unwrap_or("no error given");
                skip(format!("registration {s}: {why}"));
                continue;
            }
            None => {
                skip(format!("{}: no \"status\"", rp.display()));
                continue;
            }
        }
        match TriangleMesh::read(&dir.join("registered.ply")) {
            Ok(mesh) => found.push(Registered {
                name: name.clone(),
                mesh,
            }),
            Err(e) => skip(e.0),
        }
    }
    Ok(found)
}

/// The reference mesh: the representer of a statismo model (`.h5`), or a mesh file.
pub fn read_reference(path: &Path) -> Result<TriangleMesh> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    if ext == "ply" || ext == "obj" {
        return TriangleMesh::read(path);
    }
    let m = crate::statismo::read(path)?;
    TriangleMesh::new(m.points.iter().map(|p| p.map(f64::from)).collect(), m.cells)
        .map_err(|e| e.in_file(path))
}

/// (vertices, barycentric weights) of the closest point on `mesh` to `p`.
pub fn locate(mesh: &TriangleMesh, p: [f64; 3]) -> ([u32; 3], [f64; 3]) {
    let (_, t, _) = mesh.closest_point(p);
    let tri = mesh.triangles[t as usize];
    let [a, b, c] = tri.map(|v| mesh.positions[v as usize]);
    (tri, point_triangle_closest(p, a, b, c).1)
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

fn note(s: &Skipped) {
    eprintln!("note: skipping {}: {}", s.name, s.reason);
}

pub struct LandmarkArgs {
    pub registrations: PathBuf,
    pub targets: PathBuf,
    pub reference_landmarks: PathBuf,
    /// The prior (its representer is the reference), or the reference mesh itself.
    pub prior: PathBuf,
}

/// Evaluates, prints the tables and writes `OUT/eval-landmarks.json`.
pub fn landmarks(a: &LandmarkArgs) -> Result<LandmarkEval> {
    let reference = read_reference(&a.prior)?;
    if reference.triangles.is_empty() {
        return Err(Error::file(&a.prior, "the reference mesh has no triangles"));
    }
    let ref_lms = landmarks::read(&a.reference_landmarks)?;
    let placed: Vec<(&Landmark, [u32; 3], [f64; 3])> = ref_lms
        .iter()
        .map(|l| {
            let (t, w) = locate(&reference, l.point);
            (l, t, w)
        })
        .collect();
    let target_lms: BTreeMap<String, Option<PathBuf>> = discover(&a.targets)?
        .into_iter()
        .map(|t| (t.name, t.landmarks))
        .collect();
    let mut skipped = Vec::new();
    let regs = registrations(&a.registrations, &mut skipped)?;
    let mut targets = Vec::new();
    let mut by_region: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
    for r in &regs {
        let mut skip = |reason: String| {
            skipped.push(Skipped {
                name: r.name.clone(),
                reason,
            })
        };
        if r.mesh.positions.len() != reference.positions.len() {
            skip(format!(
                "registered.ply has {} vertices but the reference has {}: not the reference topology",
                r.mesh.positions.len(),
                reference.positions.len()
            ));
            continue;
        }
        let lp = match target_lms.get(&r.name) {
            None => {
                skip(format!(
                    "no target named '{}' in {}",
                    r.name,
                    a.targets.display()
                ));
                continue;
            }
            Some(None) => {
                skip(format!("target '{}' has no landmark file", r.name));
                continue;
            }
            Some(Some(p)) => p,
        };
        let lms = match landmarks::read(lp) {
            Ok(l) => l,
            Err(e) => {
                skip(e.0);
                continue;
            }
        };
        let mut distances = BTreeMap::new();
        let mut missing = Vec::new();
        for (l, tri, w) in &placed {
            let Some(t) = landmarks::find(&lms, &l.id) else {
                missing.push(l.id.clone());
                continue;
            };
            let mut p = [0.0; 3];
            for k in 0..3 {
                let v = r.mesh.positions[tri[k] as usize];
                for a in 0..3 {
                    p[a] += w[k] * v[a];
                }
            }
            let d = dist(p, t.point);
            by_region.entry(region(&l.id)).or_default().push(d);
            distances.insert(l.id.clone(), d);
        }
        if distances.is_empty() {
            skip(format!(
                "{}: no landmark id in common with the reference landmarks",
                lp.display()
            ));
            continue;
        }
        let ds: Vec<f64> = distances.values().copied().collect();
        targets.push(TargetLandmarks {
            name: r.name.clone(),
            n: ds.len(),
            mean: ds.iter().sum::<f64>() / ds.len() as f64,
            max: ds.iter().fold(0.0, |m: f64, &d| m.max(d)),
            distances,
            missing,
        });
    }
    let regions: Vec<RegionRow> = REGIONS
        .iter()
        .filter_map(|&g| {
            by_region.get(g).map(|v| RegionRow {
                region: g.to_string(),
                stats: Stats::of(v),
            })
        })
        .collect();
    let all: Vec<f64> = by_region.values().flatten().copied().collect();
    let eval = LandmarkEval {
        regions,
        all: Stats::of(&all),
        targets,
        skipped,
    };
    for s in &eval.skipped {
        note(s);
    }
    if eval.targets.is_empty() {
        return Err(Error::file(
            &a.registrations,
            "no registration could be evaluated (see the notes above)",
        ));
    }
    println!(
        "{:<24} {:>4} {:>10} {:>10}",
        "target", "n", "mean (mm)", "max (mm)"
    );
    for t in &eval.targets {
        println!("{:<24} {:>4} {:>10.3} {:>10.3}", t.name, t.n, t.mean, t.max);
    }
    println!();
    println!(
        "{:<12} {:>5} {:>10} {:>10}",
        "region", "n", "mean (mm)", "std (mm)"
    );
    for r in &eval.regions {
        println!(
            "{:<12} {:>5} {:>10.3} {:>10.3}",
            r.region, r.stats.n, r.stats.mean, r.stats.std
        );
    }
    println!(
        "{:<12} {:>5} {:>10.3} {:>10.3}",
        "all", eval.all.n, eval.all.mean, eval.all.std
    );
    let out = a.registrations.join("eval-landmarks.json");
    write_json(&out, &eval)?;
    println!(
        "eval landmarks: {} targets, {} skipped; wrote {}",
        eval.targets.len(),
        eval.skipped.len(),
        out.display()
    );
    Ok(eval)
}

#[derive(Clone, Debug, Serialize)]
pub struct ErrorStats {
    pub n: usize,
    pub mean: f64,
    pub median: f64,
    pub p95: f64,
    pub max: f64,
}

impl ErrorStats {
    pub fn of(v: &[f64]) -> ErrorStats {
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        let n = s.len();
        // Nearest rank, as the registration report's p95.
        let q = |p: f64| {
            if n == 0 {
                f64::NAN
            } else {
                s[((n - 1) as f64 * p).round() as usize]
            }
        };
        ErrorStats {
            n,
            mean: if n == 0 {
                f64::NAN
            } else {
                s.iter().sum::<f64>() / n as f64
            },
            median: q(0.5),
            p95: q(0.95),
            max: s.last().copied().unwrap_or(f64::NAN),
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct TargetCorrespondence {
    pub name: String,
    #[serde(flatten)]
    pub stats: ErrorStats,
}

#[derive(Clone, Debug, Serialize)]
pub struct CorrespondenceEval {
    pub targets: Vec<TargetCorrespondence>,
    /// Over every vertex of every target.
    pub overall: ErrorStats,
    pub skipped: Vec<Skipped>,
}

/// Evaluates, prints a table and writes `OUT/eval-correspondence.json`.
pub fn correspondence(registrations_dir: &Path, truth: &Path) -> Result<CorrespondenceEval> {
    if !truth.is_dir() {
        return Err(Error::file(
            truth,
            "not a folder of ground-truth meshes (<name>.ply)",
        ));
    }
    let mut skipped = Vec::new();
    let regs = registrations(registrations_dir, &mut skipped)?;
    let mut targets = Vec::new();
    let mut all = Vec::new();
    for r in &regs {
        let mut skip = |reason: String| {
            skipped.push(Skipped {
                name: r.name.clone(),
                reason,
            })
        };
        let Some(tp) = ["ply", "obj"]
            .iter()
            .map(|e| truth.join(format!("{}.{e}", r.name)))
            .find(|p| p.is_file())
        else {
            skip(format!("no {}/{}.ply", truth.display(), r.name));
            continue;
        };
        let t = match TriangleMesh::read(&tp) {
            Ok(t) => t,
            Err(e) => {
                skip(e.0);
                continue;
            }
        };
        if t.positions.len() != r.mesh.positions.len() {
            skip(format!(
                "{} has {} vertices but registered.ply has {}: not the reference topology",
                tp.display(),
                t.positions.len(),
                r.mesh.positions.len()
            ));
            continue;
        }
        let e: Vec<f64> = r
            .mesh
            .positions
            .iter()
            .zip(&t.positions)
            .map(|(&a, &b)| dist(a, b))
            .collect();
        all.extend_from_slice(&e);
        targets.push(TargetCorrespondence {
            name: r.name.clone(),
            stats: ErrorStats::of(&e),
        });
    }
    let eval = CorrespondenceEval {
        targets,
        overall: ErrorStats::of(&all),
        skipped,
    };
    for s in &eval.skipped {
        note(s);
    }
    if eval.targets.is_empty() {
        return Err(Error::file(
            registrations_dir,
            "no registration could be evaluated (see the notes above)",
        ));
    }
    println!(
        "{:<24} {:>8} {:>10} {:>10} {:>10} {:>10}",
        "target", "vertices", "mean (mm)", "median", "p95", "max"
    );
    let row = |name: &str, s: &ErrorStats| {
        println!(
            "{:<24} {:>8} {:>10.3} {:>10.3} {:>10.3} {:>10.3}",
            name, s.n, s.mean, s.median, s.p95, s.max
        )
    };
    for t in &eval.targets {
        row(&t.name, &t.stats);
    }
    row("overall", &eval.overall);
    let out = registrations_dir.join("eval-correspondence.json");
    write_json(&out, &eval)?;
    println!(
        "eval correspondence: {} targets, {} skipped; wrote {}",
        eval.targets.len(),
        eval.skipped.len(),
        out.display()
    );
    Ok(eval)
}

fn write_json(path: &Path, v: &impl Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(v).map_err(|e| Error::msg(e.to_string()))?;
    write_atomic(path, |tmp| {
        std::fs::write(tmp, &text).map_err(|e| Error::file(tmp, e))
    })
}
