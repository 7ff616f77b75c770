//! The training colours of the colour model (paper §4, eqs. 22–24): each registered vertex takes
//! the colour of its scan where the line along its normal meets the scan's surface, nearest
//! crossing first, on either side (a registration lies within a millimetre or two of its scan,
//! in front or behind), up to a distance (default 2 mm). No crossing that close — a hole, a
//! border, hair the scanner missed — and the vertex is missing for that sample (z = 0 in eq. 22)
//! rather than given a colour from somewhere else on the face.
//!
//! The colour at a crossing is the scan's texture (an OBJ's `map_Kd` at the interpolated texture
//! coordinates, bilinear) where the crossed triangle has one, else its per-vertex colours
//! interpolated, else missing. Values stay as the files store them, sRGB-encoded in [0, 1], as
//! BFM's colours are.
//!
//! The scan is the one `register` recorded in the registration's `report.json` (`"mesh"`), in
//! whose frame `registered.ply` lies: as given to `register` (relative to the folder it ran in,
//! so read from the current folder), else as the absolute path it also records.

use super::observations::Observations;
use crate::closest_point::FlatBvh;
use crate::error::{Error, Result};
use crate::mesh::texture::TexturedMesh;
use crate::mesh::TriangleMesh;
use crate::model::training::Registration;
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The default search distance along the normal (mm).
pub const DEFAULT_DISTANCE: f64 = 2.0;

/// What a scan's colours come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ColorKind {
    Texture,
    VertexColors,
    /// Neither: every vertex is missing for this scan.
    None,
}

/// A scan made ready for colour lookups: its surface, textures and BVH.
pub struct ColoredScan {
    surface: TexturedMesh,
    bvh: Option<FlatBvh>,
}

impl ColoredScan {
    /// Reads a `.ply` or `.obj` scan with its vertex colours or texture (see
    /// `mesh::texture::TexturedMesh::read`).
    pub fn read(path: &Path) -> Result<ColoredScan> {
        Ok(ColoredScan::new(TexturedMesh::read(path)?))
    }

    pub fn new(surface: TexturedMesh) -> ColoredScan {
        let bvh = (!surface.mesh.triangles.is_empty()).then(|| FlatBvh::build(&surface.mesh));
        ColoredScan { surface, bvh }
    }

    pub fn surface(&self) -> &TexturedMesh {
        &self.surface
    }

    pub fn kind(&self) -> ColorKind {
        if self.surface.has_texture() {
            ColorKind::Texture
        } else if self.surface.mesh.colors.is_some() {
            ColorKind::VertexColors
        } else {
            ColorKind::None
        }
    }

    /// The colour at barycentric weights `bary` of `triangle`: its texture, else the vertex
    /// colours, else None.
    pub fn color_at(&self, triangle: u32, bary: [f64; 3]) -> Option<[f32; 3]> {
        self.surface
            .texture_color(triangle, bary)
            .or_else(|| self.surface.vertex_color(triangle, bary))
    }

    /// For each point, the colour where the line along its normal (unit, or zero for none)
    /// first meets the surface within `max_distance` on either side; None where it does not.
    pub fn colors_along_normals(
        &self,
        points: &[[f64; 3]],
        normals: &[[f64; 3]],
        max_distance: f64,
    ) -> Vec<Option<[f32; 3]>> {
        let Some(bvh) = &self.bvh else {
            return vec![None; points.len()];
        };
        if self.kind() == ColorKind::None {
            return vec![None; points.len()];
        }
        points
            .par_iter()
            .zip(normals)
            .map(|(&p, &n)| {
                let hit = bvh.nearest_on_line(p, n, max_distance)?;
                self.color_at(hit.triangle, hit.bary)
            })
            .collect()
    }
}

/// The scan's colours on the vertices of `registered` (a registration lying on the scan, in its
/// frame), looked up along the registration's vertex normals.
pub fn registration_colors(
    registered: &TriangleMesh,
    scan: &ColoredScan,
    max_distance: f64,
) -> Vec<Option<[f32; 3]>> {
    scan.colors_along_normals(
        &registered.positions,
        &registered.vertex_normals(),
        max_distance,
    )
}

/// The scan a registration was made of, as its `report.json` names it; None for a registration
/// without a report or a report without `"mesh"` (a flat folder of meshes, a hand-made one).
pub fn scan_of(reg: &Registration) -> Result<Option<PathBuf>> {
    if reg.mesh.file_name().is_none_or(|f| f != "registered.ply") {
        return Ok(None);
    }
    let report = reg.mesh.with_file_name("report.json");
    let Ok(text) = std::fs::read_to_string(&report) else {
        return Ok(None);
    };
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| Error::file(&report, format!("invalid JSON: {e}")))?;
    match &v["mesh"] {
        serde_json::Value::Null => Ok(None),
        serde_json::Value::String(s) if !s.is_empty() => {
            // As given to `register` (from the folder it ran in), else its absolute form.
            let p = PathBuf::from(s);
            let absolute = v["mesh_absolute"].as_str().map(PathBuf::from);
            if p.is_file() {
                return Ok(Some(p));
            }
            if let Some(a) = absolute.filter(|a| a.is_file()) {
                return Ok(Some(a));
            }
            Err(Error::file(
                &p,
                format!(
                    "the scan that {} names does not exist{}",
                    report.display(),
                    if p.is_relative() {
                        " (a relative path is read from the current folder, as `register` \
                         wrote it from its own)"
                    } else {
                        ""
                    }
                ),
            ))
        }
        other => Err(Error::file(
            &report,
            format!("\"mesh\" should name the scan's file, found {other}"),
        )),
    }
}

/// What one registration's scan gave.
#[derive(Clone, Debug, Serialize)]
pub struct ScanColors {
    pub name: String,
    pub scan: Option<PathBuf>,
    pub kind: ColorKind,
    /// Vertices that found a colour, of `vertices`.
    pub found: usize,
    pub vertices: usize,
}

impl ScanColors {
    /// Whether it joined the observations (it found at least one colour).
    pub fn used(&self) -> bool {
        self.found > 0
    }

    /// Why this registration gave no colours, if it gave none.
    pub fn note(&self, max_distance: f64) -> Option<String> {
        if self.used() {
            return None;
        }
        Some(match (&self.scan, self.kind) {
            (None, _) => format!(
                "{}: its report.json names no scan; its colours are missing",
                self.name
            ),
            (Some(p), ColorKind::None) => format!(
                "{}: its scan {} has neither vertex colours nor a texture; its colours are missing",
                self.name,
                p.display()
            ),
            (Some(p), _) => format!(
                "{}: no vertex found its scan {} within {max_distance} mm along its normal; its \
                 colours are missing",
                self.name,
                p.display()
            ),
        })
    }
}

/// The colours of each registration's scan on its vertices: one sample per registration that
/// found any colour, in order. `n_points` is the reference's vertex count; `progress` is called
/// once per registration.
pub fn observations(
    regs: &[Registration],
    n_points: usize,
    max_distance: f64,
    progress: &(dyn Fn() + Sync),
) -> Result<(Observations, Vec<ScanColors>)> {
    if !(max_distance.is_finite() && max_distance > 0.0) {
        return Err(Error::config(format!(
            "the colour search distance must be a positive number of mm, got {max_distance}"
        )));
    }
    let mut obs = Observations::new(n_points);
    let mut out = Vec::with_capacity(regs.len());
    for reg in regs {
        let scan_path = scan_of(reg)?;
        let mut report = ScanColors {
            name: reg.name.clone(),
            scan: scan_path.clone(),
            kind: ColorKind::None,
            found: 0,
            vertices: n_points,
        };
        if let Some(path) = &scan_path {
            let scan = ColoredScan::read(path)?;
            report.kind = scan.kind();
            if report.kind != ColorKind::None {
                let registered = TriangleMesh::read(&reg.mesh)?;
                if registered.positions.len() != n_points {
                    return Err(Error::file(
                        &reg.mesh,
                        format!(
                            "{} vertices, the reference has {n_points}: not a registration of it",
                            registered.positions.len()
                        ),
                    ));
                }
                let colors = registration_colors(&registered, &scan, max_distance);
                report.found = colors.iter().filter(|c| c.is_some()).count();
                if report.found > 0 {
                    obs.push(&colors).map_err(|e| e.in_file(path))?;
                }
            }
        }
        progress();
        out.push(report);
    }
    Ok((obs, out))
}
