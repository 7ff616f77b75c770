//! `facemorph expression-fields`: deformation fields on the reference from expression meshes in
//! another topology (a blendshape rig such as ICT FaceKit): register the reference to the rig's
//! neutral, then carry each expression's displacement over through that correspondence. The fields
//! feed `facemorph prior --expressions`, the core expression prior (paper eq. 16–19).

use super::files::{read_gp, write_atomic};
use super::relabel::parse_ids;
use crate::error::{Error, Result};
use crate::landmarks::{self, Landmark};
use crate::mesh::TriangleMesh;
use crate::closest_point::SurfaceIndex;
use crate::register::transfer::transfer;
use crate::register::{register, Input, Options};
use std::path::{Path, PathBuf};

pub struct Args {
    pub prior: PathBuf,
    pub reference_landmarks: PathBuf,
    pub neutral: PathBuf,
    pub landmarks: Option<PathBuf>,
    pub landmark_vertices: Option<String>,
    pub expressions: PathBuf,
    pub keep_vertices: Option<String>,
    pub output: PathBuf,
    pub options: Options,
}

/// Keep the vertices in `keep` and the triangles made only of them; returns the mesh and the old →
/// new index map.
pub fn crop(mesh: &TriangleMesh, keep: &[bool]) -> (TriangleMesh, Vec<Option<u32>>) {
    let mut map = vec![None; mesh.positions.len()];
    let mut positions = Vec::new();
    for (i, p) in mesh.positions.iter().enumerate() {
        if keep[i] {
            map[i] = Some(positions.len() as u32);
            positions.push(*p);
        }
    }
    let triangles = mesh
        .triangles
        .iter()
        .filter_map(|t| {
            Some([
                map[t[0] as usize]?,
                map[t[1] as usize]?,
                map[t[2] as usize]?,
            ])
        })
        .collect();
    (
        TriangleMesh {
            positions,
            triangles,
            colors: None,
        },
        map,
    )
}

fn keep_mask(spec: &Option<String>, n: usize, path: &Path) -> Result<Vec<bool>> {
    let Some(spec) = spec else {
        return Ok(vec![true; n]);
    };
    let mut keep = vec![false; n];
    for id in parse_ids(spec)? {
        let v: usize = id
            .parse()
            .map_err(|_| Error::msg(format!("--keep-vertices: '{id}' is not a vertex index")))?;
        if v >= n {
            return Err(Error::file(
                path,
                format!("--keep-vertices names vertex {v}, but the mesh has {n}"),
            ));
        }
        keep[v] = true;
    }
    Ok(keep)
}

pub fn run(a: &Args) -> Result<()> {
    let (gp, _) = read_gp(&a.prior)?;
    let ref_lms = landmarks::read(&a.reference_landmarks)?;
    let full = TriangleMesh::read(&a.neutral)?;
    let keep = keep_mask(&a.keep_vertices, full.positions.len(), &a.neutral)?;
    let (neutral, map) = crop(&full, &keep);
    let lms: Vec<Landmark> = match (&a.landmarks, &a.landmark_vertices) {
        (Some(p), None) => landmarks::read(p)?,
        (None, Some(spec)) => parse_ids(spec)?
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let v: usize = v.parse().map_err(|_| {
                    Error::msg(format!("--landmark-vertices: '{v}' is not a vertex index"))
                })?;
                let p = *full.positions.get(v).ok_or_else(|| {
                    Error::file(&a.neutral, format!("landmark vertex {v} is out of range"))
                })?;
                if map[v].is_none() {
                    return Err(Error::msg(format!(
                        "landmark vertex {v} lies outside --keep-vertices"
                    )));
                }
                Ok(Landmark {
                    id: i.to_string(),
                    point: p,
                    noise: None,
                })
            })
            .collect::<Result<_>>()?,
        _ => crate::bail!(
            "give the neutral's landmarks with exactly one of --landmarks or --landmark-vertices"
        ),
    };
    let reg = register(
        &Input {
            model: &gp,
            reference_landmarks: &ref_lms,
            target: &neutral,
            target_landmarks: &lms,
            lines: None,
        },
        &a.options,
    )
    .map_err(|e| e.in_file(&a.neutral))?;
    println!(
        "expression-fields: registered the reference to {} (mean distance {:.3}, p95 {:.3})",
        a.neutral.display(),
        reg.report.mean_distance,
        reg.report.p95_distance
    );
    let target = SurfaceIndex::new(&neutral)?;
    std::fs::create_dir_all(&a.output).map_err(|e| Error::file(&a.output, e))?;
    let neutral_name = a.neutral.file_name();
    let mut entries: Vec<PathBuf> = std::fs::read_dir(&a.expressions)
        .map_err(|e| Error::file(&a.expressions, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("obj") || e.eq_ignore_ascii_case("ply"))
        })
        .filter(|p| p.file_name() != neutral_name)
        .collect();
    entries.sort();
    let mut written = 0;
    for path in &entries {
        let m = match TriangleMesh::read(path) {
            Ok(m) if m.positions.len() == full.positions.len() => m,
            Ok(m) => {
                eprintln!(
                    "expression-fields: skipping {} ({} vertices, the neutral has {})",
                    path.display(),
                    m.positions.len(),
                    full.positions.len()
                );
                continue;
            }
            Err(e) => {
                eprintln!("expression-fields: skipping {e}");
                continue;
            }
        };
        let (displaced, _) = crop(&m, &keep);
        let field = transfer(&reg, &target, &displaced)?;
        let out = gp.warp(&field);
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        let dest = a.output.join(format!("{stem}.ply"));
        write_atomic(&dest, |t| out.write(t))?;
        written += 1;
    }
    if written < 2 {
        crate::bail!(
            "{}: fewer than two expression meshes in the neutral's topology",
            a.expressions.display()
        );
    }
    println!(
        "expression-fields: wrote {written} expression shapes on the reference to {}",
        a.output.display()
    );
    Ok(())
}

/// Deformation fields (shape − reference) from a folder of meshes in the reference topology.
pub fn read_fields(dir: &Path, reference: &TriangleMesh) -> Result<Vec<Vec<f64>>> {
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
            return Err(Error::file(p, format!("has {} vertices, the reference {}: expression shapes must be in the reference topology", m.positions.len(), reference.positions.len())));
        }
        fields.push(
            m.positions
                .iter()
                .zip(&reference.positions)
                .flat_map(|(a, b)| [a[0] - b[0], a[1] - b[1], a[2] - b[2]])
                .collect(),
        );
    }
    if fields.len() < 2 {
        return Err(Error::file(dir, "needs at least two expression shapes"));
    }
    Ok(fields)
}
