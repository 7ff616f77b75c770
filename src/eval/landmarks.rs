//! Table I: each reference landmark is placed on the reference surface (closest point, as a
//! triangle and barycentric weights), carried to every registered mesh (same topology) by those
//! weights, and compared with the target's annotated landmark of the same id.

use super::regions::{region, RegionRow, Stats, REGIONS};
use super::{read_reference, registrations, skipped_summary, write_json, Skipped};
use crate::error::{Error, Result};
use crate::landmarks::{self, Landmark};
use crate::register::batch::discover;
use crate::vec3::dist;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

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

/// What Table I is computed from (also the options of `facemorph eval landmarks`).
#[derive(Clone, Debug, clap::Args)]
pub struct LandmarkArgs {
    /// The registration output folder (register -o).
    #[arg(long)]
    pub registrations: PathBuf,
    /// The targets registered (folder or manifest, as given to register).
    #[arg(long)]
    pub targets: PathBuf,
    #[arg(long)]
    pub reference_landmarks: PathBuf,
    /// The prior registered with (its representer is the reference), or the reference mesh.
    #[arg(long)]
    pub prior: PathBuf,
}

/// Evaluates and writes `OUT/eval-landmarks.json`.
pub fn landmarks(a: &LandmarkArgs) -> Result<LandmarkEval> {
    let reference = read_reference(&a.prior)?;
    if reference.triangles.is_empty() {
        return Err(Error::file(&a.prior, "the reference mesh has no triangles"));
    }
    let ref_lms = landmarks::read_3d(&a.reference_landmarks)?;
    let placed: Vec<(&Landmark, [u32; 3], [f64; 3])> = ref_lms
        .iter()
        .map(|l| {
            let s = reference.locate(l.point);
            (l, s.vertices, s.weights)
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
        let lms = match landmarks::read_3d(lp) {
            Ok(l) => l,
            Err(e) => {
                skip(e.to_string());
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
    if eval.targets.is_empty() {
        return Err(Error::file(
            &a.registrations,
            format!(
                "no registration could be evaluated ({})",
                skipped_summary(&eval.skipped)
            ),
        ));
    }
    let out = a.registrations.join("eval-landmarks.json");
    write_json(&out, &eval)?;
    Ok(eval)
}

impl LandmarkEval {
    /// The per-target and per-region tables as `eval landmarks` prints them.
    pub fn lines(&self) -> Vec<String> {
        let mut out = vec![format!(
            "{:<24} {:>4} {:>10} {:>10}",
            "target", "n", "mean (mm)", "max (mm)"
        )];
        for t in &self.targets {
            out.push(format!(
                "{:<24} {:>4} {:>10.3} {:>10.3}",
                t.name, t.n, t.mean, t.max
            ));
        }
        out.push(String::new());
        out.push(format!(
            "{:<12} {:>5} {:>10} {:>10}",
            "region", "n", "mean (mm)", "std (mm)"
        ));
        for r in &self.regions {
            out.push(format!(
                "{:<12} {:>5} {:>10.3} {:>10.3}",
                r.region, r.stats.n, r.stats.mean, r.stats.std
            ));
        }
        out.push(format!(
            "{:<12} {:>5} {:>10.3} {:>10.3}",
            "all", self.all.n, self.all.mean, self.all.std
        ));
        out
    }
}
