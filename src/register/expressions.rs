//! Expression deformation fields on the reference from a blendshape rig in another topology (such
//! as ICT FaceKit): register the reference to the rig's neutral, then carry each expression's
//! displacement over through that correspondence. The fields feed the core expression prior
//! (`gp::prior` with expressions, paper eq. 16–19).

use super::transfer::transfer;
use super::{register, Input, Options, Report};
use crate::closest_point::SurfaceIndex;
use crate::error::{Error, Result};
use crate::gp::file::read_gp;
use crate::gp::LowRankGp;
use crate::landmarks::{self, ids::parse_ids, Landmark};
use crate::mesh::TriangleMesh;
use crate::output::write_atomic;
use std::path::{Path, PathBuf};

/// How the neutral's landmarks are given.
pub enum NeutralLandmarks {
    /// Landmarks matched to the reference's by id.
    Points(Vec<Landmark>),
    /// The neutral's vertex indices of landmarks "0", "1", … (ranges allowed).
    Vertices(String),
}

pub struct Rig<'a> {
    pub prior: &'a LowRankGp,
    pub reference_landmarks: &'a [Landmark],
    /// The rig's neutral mesh file.
    pub neutral: PathBuf,
    pub landmarks: NeutralLandmarks,
    /// Folder of expression meshes in the neutral's topology.
    pub expressions: PathBuf,
    /// Use only these rig vertices ("0-9408" for ICT FaceKit's face area); all when None.
    pub keep_vertices: Option<String>,
    pub options: Options,
}

pub struct Fields {
    /// The registration of the reference to the neutral.
    pub registration: Report,
    /// Expression shapes on the reference written (`OUT/<stem>.ply`).
    pub written: Vec<PathBuf>,
    /// Files skipped, with the reason.
    pub skipped: Vec<String>,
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
    for id in parse_ids(spec, n).map_err(|e| Error::msg(format!("--keep-vertices: {e}")))? {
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

/// Expression shapes on the reference from a blendshape rig in another topology: register the
/// reference to the rig's neutral and transfer each expression's displacement.
#[derive(clap::Args)]
pub struct Files {
    #[arg(long)]
    pub prior: PathBuf,
    #[arg(long)]
    pub reference_landmarks: PathBuf,
    /// The rig's neutral mesh.
    #[arg(long)]
    pub neutral: PathBuf,
    /// Landmarks on the neutral, matched to the reference's by id…
    #[arg(long)]
    pub landmarks: Option<PathBuf>,
    /// …or the neutral's vertex indices of landmarks "0", "1", … (ranges allowed).
    #[arg(long)]
    pub landmark_vertices: Option<String>,
    /// Folder of expression meshes in the neutral's topology.
    #[arg(long)]
    pub expressions: PathBuf,
    /// Use only these vertices of the rig (e.g. the face area, "0-9408" for ICT FaceKit).
    #[arg(long)]
    pub keep_vertices: Option<String>,
    #[arg(short, long, value_parser = crate::flags::output_folder)]
    pub output: PathBuf,
}

/// Reads the rig's files and writes its expression fields to `files.output` (checked apart from
/// the inputs before any work).
pub fn from_files(a: &Files) -> Result<Fields> {
    let mut inputs = vec![
        ("--prior", a.prior.as_path()),
        ("--reference-landmarks", &a.reference_landmarks),
        ("--neutral", &a.neutral),
        ("--expressions", &a.expressions),
    ];
    inputs.extend(a.landmarks.as_deref().map(|p| ("--landmarks", p)));
    crate::output::check_output_folder(&a.output, &inputs)?;
    let (gp, _) = read_gp(&a.prior)?;
    let ref_lms = landmarks::read(&a.reference_landmarks)?;
    let lms = match (&a.landmarks, &a.landmark_vertices) {
        (Some(p), None) => {
            let l = landmarks::read_3d(p)?;
            landmarks::check_3d(p, &l)?;
            NeutralLandmarks::Points(l)
        }
        (None, Some(spec)) => NeutralLandmarks::Vertices(spec.clone()),
        _ => crate::bail!(
            "give the neutral's landmarks with exactly one of --landmarks or --landmark-vertices"
        ),
    };
    let rig = Rig {
        prior: &gp,
        reference_landmarks: &ref_lms,
        neutral: a.neutral.clone(),
        landmarks: lms,
        expressions: a.expressions.clone(),
        keep_vertices: a.keep_vertices.clone(),
        options: Default::default(),
    };
    expression_fields(&rig, &a.output)
}

/// Registers the reference to the rig's neutral and writes one expression shape on the reference
/// per expression mesh to `out`.
pub fn expression_fields(rig: &Rig, out: &Path) -> Result<Fields> {
    let gp = rig.prior;
    let full = TriangleMesh::read(&rig.neutral)?;
    let keep = keep_mask(&rig.keep_vertices, full.positions.len(), &rig.neutral)?;
    let (neutral, map) = crop(&full, &keep);
    let lms: Vec<Landmark> = match &rig.landmarks {
        NeutralLandmarks::Points(l) => l.clone(),
        NeutralLandmarks::Vertices(spec) => parse_ids(spec, full.positions.len())
            .map_err(|e| Error::msg(format!("--landmark-vertices: {e}")))?
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let v: usize = v.parse().map_err(|_| {
                    Error::msg(format!("--landmark-vertices: '{v}' is not a vertex index"))
                })?;
                let p = *full.positions.get(v).ok_or_else(|| {
                    Error::file(&rig.neutral, format!("landmark vertex {v} is out of range"))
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
    };
    let reg = register(
        &Input {
            model: gp,
            reference_landmarks: rig.reference_landmarks,
            target: &neutral,
            target_landmarks: &lms,
            lines: None,
        },
        &rig.options,
    )
    .map_err(|e| e.in_file(&rig.neutral))?;
    let target = SurfaceIndex::new(&neutral)?;
    crate::output::claim_folder(out, "expression-fields")?;
    let neutral_name = rig.neutral.file_name();
    let mut entries: Vec<PathBuf> = std::fs::read_dir(&rig.expressions)
        .map_err(|e| Error::file(&rig.expressions, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("obj") || e.eq_ignore_ascii_case("ply"))
        })
        .filter(|p| p.file_name() != neutral_name)
        .collect();
    entries.sort();
    let mut written = Vec::new();
    let mut skipped = Vec::new();
    for path in &entries {
        let m = match TriangleMesh::read(path) {
            Ok(m) if m.positions.len() == full.positions.len() => m,
            Ok(m) => {
                skipped.push(format!(
                    "{} ({} vertices, the neutral has {})",
                    path.display(),
                    m.positions.len(),
                    full.positions.len()
                ));
                continue;
            }
            Err(e) => {
                skipped.push(e.to_string());
                continue;
            }
        };
        let (displaced, _) = crop(&m, &keep);
        let field = transfer(&reg, &target, &displaced)?;
        let shape = gp.warp(&field);
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        let dest = out.join(format!("{stem}.ply"));
        crate::output::not_a_link(&dest)?;
        write_atomic(&dest, |t| shape.write(t))?;
        written.push(dest);
    }
    if written.len() < 2 {
        crate::bail!(
            "{}: fewer than two expression meshes in the neutral's topology",
            rig.expressions.display()
        );
    }
    Ok(Fields {
        registration: reg.report,
        written,
        skipped,
    })
}
