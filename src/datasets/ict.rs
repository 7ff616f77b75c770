//! Synthetic registration targets with known truth, drawn from the ICT FaceKit "light" morphable
//! model (ICT Vision and Graphics Lab, MIT licence).
//!
//! The FaceKit folder holds `generic_neutral_mesh.obj` (the mean), `identityNNN.obj` (mean + one
//! principal component × its standard deviation, so mode = file − neutral and coefficients are
//! N(0, 1)) and expression blendshapes (`jawOpen.obj`, …; displacement = file − neutral), all in
//! one topology, in centimetres. Each target is
//! `10 · (neutral + Σₖ cₖ modeₖ + Σⱼ wⱼ exprⱼ)` in mm with cₖ ~ N(0, 1) over every mode and 0–3
//! blendshapes with wⱼ ~ U[0, 1], cropped to the face area (vertices `0..face_vertices`; the
//! README's "Face" geometry is 0–9408). Every fifth target (i ≡ 0 mod 5) is neutral and every
//! fifth (i ≡ 1 mod 5) has its mouth open (jawOpen ∈ [0.5, 1]). `holes` targets, chosen at
//! random, lose the triangles within 10–15 mm of a random surface point away from the landmarks
//! and get Gaussian vertex noise. Landmarks are the target's own vertices at the README's
//! Multi-PIE 68 vertex ids, named by their index in that list ("0".."67", iBUG order).
//! For an expression model, `expressions_of` draws training pairs instead: each identity neutral
//! (`ict-NNN_neutral`) and some also with expressions (`ict-NNN_exprK`), the names `build-model`
//! pairs by.
//!
//! Only the first `face_vertices` vertices of the identity and expression files are parsed (the
//! face area comes first in the file), in parallel: 154 files load in well under a second.

use crate::error::{Error, Result};
use crate::landmarks::{self, Landmark};
use crate::mesh::obj::read_vertex_prefix;
use crate::mesh::TriangleMesh;
use crate::output::write_in;
use crate::vec3::dist2;
use rand::seq::index::sample;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The README's "Face" geometry: vertices 0–9408.
pub const FACE_VERTICES: usize = 9409;
/// FaceKit units are centimetres.
const TO_MM: f64 = 10.0;
const NEUTRAL: &str = "generic_neutral_mesh.obj";
const LANDMARK_HEADING: &str = "Multi-PIE 68 point facial landmarks indices";

/// The model, cropped to the face area and in mm.
pub struct FaceKit {
    /// The cropped mean face: only vertices that a kept triangle uses, in file order.
    pub neutral: TriangleMesh,
    /// FaceKit vertex id of each `neutral` vertex.
    pub vertex_ids: Vec<u32>,
    /// Identity modes (one standard deviation), per `neutral` vertex, mm.
    pub identity: Vec<Vec<[f64; 3]>>,
    /// Expression blendshapes (name, displacement at weight 1), mm.
    pub expressions: Vec<(String, Vec<[f64; 3]>)>,
    /// Landmarks: (id "0".., index into `neutral`, FaceKit vertex id).
    pub landmarks: Vec<(String, u32, u32)>,
}

/// How many targets to draw and how (also options of `facemorph ict-targets`).
#[derive(Clone, Debug, clap::Args)]
pub struct GenOptions {
    /// Identities to draw (1–1000; every target is kept in memory until written).
    #[arg(short, default_value_t = 20, value_parser = crate::flags::count(1, 1000), allow_negative_numbers = true)]
    pub n: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// How many targets get a hole (10–15 mm radius) and vertex noise.
    #[arg(long, default_value_t = 4, value_parser = crate::flags::count(0, 1000))]
    pub holes: usize,
    /// σ (mm, 0–10) of the Gaussian vertex noise on the holed targets.
    #[arg(long, default_value_t = 0.1, value_parser = crate::flags::float(0.0, 10.0), allow_negative_numbers = true)]
    pub noise: f64,
    /// Training pairs for an expression model: every identity is drawn neutral as
    /// `ict-NNN_neutral`, and the first M of them also with expressions (`ict-NNN_exprK`, the
    /// same identity with 1–3 blendshapes at weights 0.5–1), as `build-model` pairs them.
    /// 0: the mixed set above.
    #[arg(long, default_value_t = 0, value_parser = crate::flags::count(0, 1000))]
    pub expressions_of: usize,
    /// Expression targets per identity with --expressions-of (1–10).
    #[arg(long, default_value_t = 3, value_parser = crate::flags::count(1, 10))]
    pub expressions_each: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct Hole {
    pub centre: [f64; 3],
    pub radius: f64,
    pub triangles_removed: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct Truth {
    pub name: String,
    pub seed: u64,
    pub index: usize,
    pub units: &'static str,
    /// cₖ of identity mode k (identityNNN.obj, sorted by NNN).
    pub identity_coefficients: Vec<f64>,
    /// Blendshape name → weight (only the ones used).
    pub expression_weights: BTreeMap<String, f64>,
    pub hole: Option<Hole>,
    /// σ of the Gaussian vertex noise added (mm), 0 for none.
    pub noise_sigma: f64,
    /// FaceKit vertex id of each target vertex.
    pub vertex_ids: Vec<u32>,
    /// Landmark id → FaceKit vertex id.
    pub landmark_vertices: BTreeMap<String, u32>,
}

/// One generated face: mesh, landmarks and what it was made of.
pub struct Synthetic {
    pub name: String,
    pub mesh: TriangleMesh,
    pub landmarks: Vec<Landmark>,
    pub truth: Truth,
}

/// The 0-based Multi-PIE 68 landmark vertex ids listed in the FaceKit README: the first line
/// holding numbers after the heading "Multi-PIE 68 point facial landmarks indices".
pub fn landmark_vertex_ids(readme: &Path) -> Result<Vec<u32>> {
    let text = std::fs::read_to_string(readme).map_err(|e| Error::file(readme, e))?;
    let mut lines = text.lines().skip_while(|l| !l.contains(LANDMARK_HEADING));
    if lines.next().is_none() {
        return Err(Error::file(
            readme,
            format!("no line '{LANDMARK_HEADING}:' listing the landmark vertex ids"),
        ));
    }
    let line = lines
        .map(str::trim)
        .find(|l| !l.is_empty())
        .ok_or_else(|| Error::file(readme, "no landmark vertex ids after the heading"))?;
    line.split(',')
        .map(|t| {
            t.trim().parse::<u32>().map_err(|_| {
                Error::file(
                    readme,
                    format!("landmark vertex id '{}' is not a number", t.trim()),
                )
            })
        })
        .collect()
}

/// Blendshape names: `vertex_indices.json`'s "expressions" list where the folder has one (it
/// leaves out the extra PupilDilate/cheekRaiser shapes), else every other `.obj`.
fn expression_names(dir: &Path, objs: &[String]) -> Result<Vec<String>> {
    let vi = dir.join("vertex_indices.json");
    if vi.is_file() {
        let text = std::fs::read_to_string(&vi).map_err(|e| Error::file(&vi, e))?;
        let v: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| Error::file(&vi, format!("invalid JSON: {e}")))?;
        if let Some(list) = v["expressions"].as_array() {
            return list
                .iter()
                .map(|x| {
                    x.as_str()
                        .map(str::to_string)
                        .ok_or_else(|| Error::file(&vi, "\"expressions\" holds a non-string"))
                })
                .collect();
        }
    }
    Ok(objs
        .iter()
        .filter(|n| n.as_str() != NEUTRAL && identity_number(n).is_none())
        .map(|n| n.trim_end_matches(".obj").to_string())
        .collect())
}

fn identity_number(file: &str) -> Option<u32> {
    file.strip_prefix("identity")?
        .strip_suffix(".obj")?
        .parse()
        .ok()
}

/// Reads the FaceKit folder, crops it to vertices `0..face_vertices` and converts it to mm.
pub fn load(dir: &Path, face_vertices: usize) -> Result<FaceKit> {
    if !dir.is_dir() {
        return Err(Error::file(
            dir,
            "not a folder (expected the extracted ict_facekit/ folder)",
        ));
    }
    let neutral_path = dir.join(NEUTRAL);
    let full = TriangleMesh::read(&neutral_path)?;
    let lm_ids = landmark_vertex_ids(&dir.join("README.md"))?;
    let k = face_vertices.min(full.positions.len());
    // Crop: triangles entirely inside the face area, then only the vertices they use.
    let kept: Vec<[u32; 3]> = full
        .triangles
        .iter()
        .copied()
        .filter(|t| t.iter().all(|&v| (v as usize) < k))
        .collect();
    if kept.is_empty() {
        return Err(Error::file(
            &neutral_path,
            format!("no triangle lies within the first {k} vertices"),
        ));
    }
    let mut used = vec![false; k];
    for t in &kept {
        for &v in t {
            used[v as usize] = true;
        }
    }
    let mut map = vec![u32::MAX; k];
    let mut vertex_ids = Vec::new();
    for (v, _) in used.iter().enumerate().filter(|(_, u)| **u) {
        map[v] = vertex_ids.len() as u32;
        vertex_ids.push(v as u32);
    }
    let mut landmarks = Vec::with_capacity(lm_ids.len());
    for (i, &v) in lm_ids.iter().enumerate() {
        let m = map.get(v as usize).copied().unwrap_or(u32::MAX);
        if m == u32::MAX {
            return Err(Error::file(
                &dir.join("README.md"),
                format!(
                    "landmark {i} is vertex {v}, outside the cropped face area (vertices 0..{k})"
                ),
            ));
        }
        landmarks.push((i.to_string(), m, v));
    }
    let mm = |p: [f64; 3]| p.map(|c| c * TO_MM);
    let neutral_full: Vec<[f64; 3]> = full.positions[..k].iter().map(|&p| mm(p)).collect();
    let neutral = TriangleMesh::new(
        vertex_ids
            .iter()
            .map(|&v| neutral_full[v as usize])
            .collect(),
        kept.iter().map(|t| t.map(|v| map[v as usize])).collect(),
    )
    .map_err(|e| e.in_file(&neutral_path))?;

    let mut objs: Vec<String> = std::fs::read_dir(dir)
        .map_err(|e| Error::file(dir, e))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.ends_with(".obj"))
        .collect();
    objs.sort();
    let mut identity_files: Vec<(u32, String)> = objs
        .iter()
        .filter_map(|n| identity_number(n).map(|i| (i, n.clone())))
        .collect();
    identity_files.sort();
    let expr_names = expression_names(dir, &objs)?;
    let files: Vec<PathBuf> = identity_files
        .iter()
        .map(|(_, n)| dir.join(n))
        .chain(expr_names.iter().map(|n| dir.join(format!("{n}.obj"))))
        .collect();
    let displacements: Vec<Vec<[f64; 3]>> = files
        .par_iter()
        .map(|p| {
            let pos = read_vertex_prefix(p, k)?;
            Ok(vertex_ids
                .iter()
                .map(|&v| {
                    let (a, b) = (mm(pos[v as usize]), neutral_full[v as usize]);
                    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
                })
                .collect())
        })
        .collect::<Result<_>>()?;
    let mut displacements = displacements.into_iter();
    let identity: Vec<_> = displacements.by_ref().take(identity_files.len()).collect();
    let expressions = expr_names.into_iter().zip(displacements).collect();
    Ok(FaceKit {
        neutral,
        vertex_ids,
        identity,
        expressions,
        landmarks,
    })
}

/// Keeps `triangles` and the vertices they use (plus `keep`), renumbered in order.
/// Returns the new mesh and old → new index (u32::MAX for dropped vertices).
fn compact(
    positions: &[[f64; 3]],
    triangles: Vec<[u32; 3]>,
    keep: &[u32],
) -> Result<(TriangleMesh, Vec<u32>)> {
    let mut used = vec![false; positions.len()];
    for t in &triangles {
        for &v in t {
            used[v as usize] = true;
        }
    }
    for &v in keep {
        used[v as usize] = true;
    }
    let mut map = vec![u32::MAX; positions.len()];
    let mut out = Vec::new();
    for (v, p) in positions.iter().enumerate() {
        if used[v] {
            map[v] = out.len() as u32;
            out.push(*p);
        }
    }
    let tris = triangles
        .into_iter()
        .map(|t| t.map(|v| map[v as usize]))
        .collect();
    Ok((TriangleMesh::new(out, tris)?, map))
}

/// Draws the targets. Deterministic for a seed: one `StdRng::seed_from_u64(seed)` drives every
/// draw, in target order.
pub fn generate(kit: &FaceKit, o: &GenOptions) -> Result<Vec<Synthetic>> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(o.seed);
    let holed: Vec<usize> = sample(&mut rng, o.n, o.holes.min(o.n)).into_vec();
    let jaw = kit.expressions.iter().position(|(n, _)| n == "jawOpen");
    let n_expr = kit.expressions.len();
    let mut out = Vec::with_capacity(o.n);
    for i in 0..o.n {
        let name = format!("ict-{i:03}");
        let coeffs: Vec<f64> = (0..kit.identity.len())
            .map(|_| rng.sample(StandardNormal))
            .collect();
        // Expressions: neutral, open mouth (+ up to 2 more), or 1–3 random blendshapes.
        let mut weights: Vec<(usize, f64)> = Vec::new();
        match (i % 5, jaw) {
            (0, _) => {}
            (1, Some(j)) => {
                weights.push((j, rng.random_range(0.5..=1.0)));
                let others: Vec<usize> = (0..n_expr).filter(|&e| e != j).collect();
                let extra = rng.random_range(0..=2usize).min(others.len());
                for e in sample(&mut rng, others.len(), extra) {
                    weights.push((others[e], rng.random::<f64>()));
                }
            }
            _ if n_expr > 0 => {
                let count = rng.random_range(1..=3usize).min(n_expr);
                for e in sample(&mut rng, n_expr, count) {
                    weights.push((e, rng.random::<f64>()));
                }
            }
            _ => {}
        }
        let variants: Vec<(String, Vec<(usize, f64)>)> = if o.expressions_of == 0 {
            vec![(name, weights)]
        } else {
            let mut v = vec![(format!("{name}_neutral"), Vec::new())];
            if i < o.expressions_of && n_expr > 0 {
                for k in 1..=o.expressions_each {
                    let count = rng.random_range(1..=3usize).min(n_expr);
                    let w = sample(&mut rng, n_expr, count)
                        .into_iter()
                        .map(|e| (e, rng.random_range(0.5..=1.0)))
                        .collect();
                    v.push((format!("{name}_expr{k}"), w));
                }
            }
            v
        };
        for (variant, (name, weights)) in variants.into_iter().enumerate() {
            let mut positions = kit.neutral.positions.clone();
            let add = |positions: &mut Vec<[f64; 3]>, d: &[[f64; 3]], w: f64| {
                for (p, d) in positions.iter_mut().zip(d) {
                    for a in 0..3 {
                        p[a] += w * d[a];
                    }
                }
            };
            for (mode, &c) in kit.identity.iter().zip(&coeffs) {
                add(&mut positions, mode, c);
            }
            for &(e, w) in &weights {
                add(&mut positions, &kit.expressions[e].1, w);
            }
            let lm_vertices: Vec<u32> = kit.landmarks.iter().map(|l| l.1).collect();
            let mut triangles = kit.neutral.triangles.clone();
            let mut hole = None;
            // In pairs, only the neutral face gets the hole (its expressions stay whole).
            let is_holed = holed.contains(&i) && variant == 0;
            if is_holed {
                let shape = TriangleMesh {
                    positions: positions.clone(),
                    triangles: triangles.clone(),
                    colors: None,
                };
                let radius = rng.random_range(10.0..=15.0);
                let margin = radius + 5.0;
                for _ in 0..1000 {
                    let Some(&(c, _)) = shape.sample_surface(1, &mut rng).first() else {
                        break;
                    };
                    if lm_vertices
                        .iter()
                        .all(|&v| dist2(positions[v as usize], c) > margin * margin)
                    {
                        let before = triangles.len();
                        triangles.retain(|t| {
                            t.iter()
                                .all(|&v| dist2(positions[v as usize], c) > radius * radius)
                        });
                        hole = Some(Hole {
                            centre: c,
                            radius,
                            triangles_removed: before - triangles.len(),
                        });
                        break;
                    }
                }
            }
            let (mut mesh, map) = compact(&positions, triangles, &lm_vertices)?;
            let noise_sigma = if is_holed { o.noise } else { 0.0 };
            if noise_sigma > 0.0 {
                for p in &mut mesh.positions {
                    for c in p.iter_mut() {
                        *c += noise_sigma * rng.sample::<f64, _>(StandardNormal);
                    }
                }
                mesh = TriangleMesh::new(mesh.positions, mesh.triangles)?;
            }
            let landmarks: Vec<Landmark> = kit
                .landmarks
                .iter()
                .map(|(id, v, _)| Landmark {
                    id: id.clone(),
                    point: mesh.positions[map[*v as usize] as usize],
                    noise: None,
                })
                .collect();
            let vertex_ids = (0..positions.len())
                .filter(|&v| map[v] != u32::MAX)
                .map(|v| kit.vertex_ids[v])
                .collect();
            let truth = Truth {
                name: name.clone(),
                seed: o.seed,
                index: i,
                units: "mm",
                identity_coefficients: coeffs.clone(),
                expression_weights: weights
                    .iter()
                    .map(|&(e, w)| (kit.expressions[e].0.clone(), w))
                    .collect(),
                hole,
                noise_sigma,
                vertex_ids,
                landmark_vertices: kit
                    .landmarks
                    .iter()
                    .map(|(id, _, v)| (id.clone(), *v))
                    .collect(),
            };
            out.push(Synthetic {
                name,
                mesh,
                landmarks,
                truth,
            });
        }
    }
    Ok(out)
}

/// Each target as `DIR/<name>.ply` (mm), `<name>.json` (68 landmarks) and `<name>.truth.json`.
/// `facemorph ict-targets`: the FaceKit at `facekit` (cropped to `face_vertices`) read, `o`'s
/// targets drawn from it and written to the folder `output` (refused where it holds the kit).
/// Returns the kit beside the targets, for the report.
pub fn write_targets(
    facekit: &Path,
    face_vertices: usize,
    o: &GenOptions,
    output: &Path,
) -> Result<(FaceKit, Vec<Synthetic>)> {
    crate::output::check_output_folder(output, &[("--facekit", facekit)])?;
    let kit = load(facekit, face_vertices)?;
    let targets = generate(&kit, o)?;
    write(&targets, output)?;
    Ok((kit, targets))
}

pub fn write(targets: &[Synthetic], dir: &Path) -> Result<()> {
    crate::output::claim_folder(dir, "ict-targets")?;
    for t in targets {
        write_in(dir, &format!("{}.ply", t.name), |tmp| t.mesh.write(tmp))?;
        write_in(dir, &format!("{}.json", t.name), |tmp| {
            landmarks::write(tmp, &t.landmarks)
        })?;
        let text = serde_json::to_string_pretty(&t.truth).map_err(|e| Error::msg(e.to_string()))?;
        write_in(dir, &format!("{}.truth.json", t.name), |tmp| {
            std::fs::write(tmp, &text).map_err(|e| Error::file(tmp, e))
        })?;
    }
    Ok(())
}

impl Synthetic {
    /// One line: size, expressions and hole.
    pub fn describe(&self) -> String {
        let t = &self.truth;
        let expr = if t.expression_weights.is_empty() {
            "neutral".to_string()
        } else {
            t.expression_weights
                .iter()
                .map(|(n, w)| format!("{n} {w:.2}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let hole = t
            .hole
            .as_ref()
            .map(|h| {
                format!(
                    "; hole r = {:.1} mm ({} triangles), noise σ = {} mm",
                    h.radius, h.triangles_removed, t.noise_sigma
                )
            })
            .unwrap_or_default();
        format!(
            "{}: {} vertices, {} triangles; {expr}{hole}",
            self.name,
            self.mesh.positions.len(),
            self.mesh.triangles.len()
        )
    }
}
