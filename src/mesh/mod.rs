//! Triangle meshes on the host: f64 positions, u32 triangles, optional per-vertex RGBA.
//!
//! Readers keep the file's vertex order and every vertex, referenced or not, because landmark
//! and model files name vertices by their index in the file.

mod closest;
pub mod decimate;
pub mod height_field;
pub mod obj;
mod ply;
pub mod polygon;
mod sampling;
pub mod texture;

pub use closest::{point_triangle_closest, SurfacePoint};

use crate::error::{Error, Result};
use crate::vec3::{add, cross, norm, scale, sub};
use std::path::Path;

#[derive(Clone, Debug, PartialEq)]
pub struct TriangleMesh {
    pub positions: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
    /// Per-vertex RGBA in [0,1], if the file had colours.
    pub colors: Option<Vec<[f32; 4]>>,
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Format {
    Obj,
    Ply,
}

fn format_of(path: &Path) -> Result<Format> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    match ext.as_deref() {
        Some("obj") => Ok(Format::Obj),
        Some("ply") => Ok(Format::Ply),
        Some(e) => Err(Error::file(
            path,
            format!("unknown mesh format '.{e}' (expected .obj or .ply)"),
        )),
        None => Err(Error::file(
            path,
            "no file extension: cannot tell the mesh format (expected .obj or .ply)",
        )),
    }
}

/// The largest coordinate a mesh may hold, read or written (10 km in mm; the menpo3d template's
/// units of ~1e5 per face pass): farther is a broken file, which f32 buffers and squared
/// distances would turn into inf later, blaming another file.
pub const MAX_COORDINATE: f64 = 1e7;

impl TriangleMesh {
    pub fn new(positions: Vec<[f64; 3]>, triangles: Vec<[u32; 3]>) -> Result<Self> {
        let mesh = TriangleMesh {
            positions,
            triangles,
            colors: None,
        };
        mesh.validate().map_err(Error::msg)?;
        Ok(mesh)
    }

    /// Reads `.obj` or `.ply` (by extension, any case); the result always passes `validate`.
    pub fn read(path: &Path) -> Result<Self> {
        let mesh = Self::parse_file(path)?;
        mesh.validate().map_err(|e| Error::file(path, e))?;
        Ok(mesh)
    }

    /// Reads a scan: as `read`, except that triangles with a repeated vertex or zero area, which
    /// real scans have, are dropped instead of refusing the file. Returns the mesh and how many
    /// triangles were dropped; non-finite coordinates and out-of-range indices are still errors.
    pub fn read_dropping_degenerate(path: &Path) -> Result<(Self, usize)> {
        let mut mesh = Self::parse_file(path)?;
        mesh.validate_structure()
            .map_err(|e| Error::file(path, e))?;
        let dropped = mesh.drop_degenerate();
        Ok((mesh, dropped))
    }

    fn parse_file(path: &Path) -> Result<Self> {
        let format = format_of(path)?;
        let bytes = std::fs::read(path).map_err(|e| Error::file(path, e))?;
        if bytes.is_empty() {
            return Err(Error::file(path, "empty file"));
        }
        let mesh = match format {
            Format::Obj => obj::parse(&bytes),
            Format::Ply => ply::parse(&bytes),
        }
        .map_err(|e| Error::file(path, one_line(&e)))?;
        Ok(mesh)
    }

    /// Writes by extension: `.ply` as binary little endian (doubles, so it reads back exactly),
    /// `.obj` as text. Refuses a mesh that fails `validate`, since it could not be read back.
    pub fn write(&self, path: &Path) -> Result<()> {
        let format = format_of(path)?;
        self.validate().map_err(|e| Error::file(path, e))?;
        let bytes = match format {
            Format::Obj => obj::write(self),
            Format::Ply => ply::write(self, ply::WriteFormat::BinaryLittleEndian),
        };
        std::fs::write(path, bytes).map_err(|e| Error::file(path, e))
    }

    /// Binary little-endian PLY bytes, for callers that place the file themselves.
    pub fn to_ply_bytes(&self) -> Vec<u8> {
        ply::write(self, ply::WriteFormat::BinaryLittleEndian)
    }

    pub fn write_ply_ascii(&self, path: &Path) -> Result<()> {
        self.validate().map_err(|e| Error::file(path, e))?;
        let bytes = ply::write(self, ply::WriteFormat::Ascii);
        std::fs::write(path, bytes).map_err(|e| Error::file(path, e))
    }

    /// Checks what every reader guarantees: finite coordinates within [`MAX_COORDINATE`], indices
    /// in range, one colour per vertex with channels in [0,1], no triangle with a repeated vertex
    /// or exactly zero area. Near-degenerate triangles pass: real scans have them.
    pub fn validate(&self) -> std::result::Result<(), String> {
        self.validate_structure()?;
        match (0..self.triangles.len()).find_map(|t| self.degenerate(t).map(|why| (t, why))) {
            Some((t, why)) => Err(format!(
                "triangle {t} {:?} is degenerate ({why})",
                self.triangles[t]
            )),
            None => Ok(()),
        }
    }

    /// `validate` without the degenerate-triangle check: what no repair can fix.
    pub fn validate_structure(&self) -> std::result::Result<(), String> {
        let n = self.positions.len();
        if n > u32::MAX as usize {
            return Err(format!("{n} vertices: more than u32 indices can address"));
        }
        for (i, p) in self.positions.iter().enumerate() {
            if !p.iter().all(|c| c.is_finite()) {
                return Err(format!("vertex {i} has a non-finite coordinate {p:?}"));
            }
            if p.iter().any(|c| c.abs() > MAX_COORDINATE) {
                return Err(format!(
                    "vertex {i} lies at {p:?}, more than {MAX_COORDINATE:e} from the origin in a \
                     coordinate: no face is that large in any unit"
                ));
            }
        }
        for (t, tri) in self.triangles.iter().enumerate() {
            if let Some(&bad) = tri.iter().find(|&&v| v as usize >= n) {
                return Err(format!(
                    "triangle {t} {tri:?} refers to vertex {bad} (0-based), but there are only {n} vertices"
                ));
            }
        }
        if let Some(colors) = &self.colors {
            if colors.len() != n {
                return Err(format!(
                    "{} colours for {n} vertices: need one per vertex",
                    colors.len()
                ));
            }
            for (i, c) in colors.iter().enumerate() {
                if !c.iter().all(|x| (0.0..=1.0).contains(x)) {
                    return Err(format!("vertex {i} has colour {c:?} outside [0, 1]"));
                }
            }
        }
        Ok(())
    }

    /// Why triangle `t` (indices in range) is degenerate: a repeated vertex or exactly zero area.
    fn degenerate(&self, t: usize) -> Option<&'static str> {
        let tri = self.triangles[t];
        if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
            return Some("repeated vertex");
        }
        let [a, b, c] = tri.map(|v| self.positions[v as usize]);
        (cross(sub(b, a), sub(c, a)) == [0.0; 3]).then_some("zero area")
    }

    /// Drops triangles with a repeated vertex or exactly zero area (the vertices stay, so vertex
    /// indices keep their meaning); returns how many were dropped. Needs indices in range
    /// (`validate_structure`).
    pub fn drop_degenerate(&mut self) -> usize {
        let keep: Vec<bool> = (0..self.triangles.len())
            .map(|t| self.degenerate(t).is_none())
            .collect();
        let before = self.triangles.len();
        let mut k = keep.iter();
        self.triangles.retain(|_| *k.next().unwrap_or(&true));
        before - self.triangles.len()
    }

    /// Area-weighted unit normals (right-hand rule on the triangle winding). A vertex in no
    /// triangle, or whose weighted normals cancel exactly, gets the zero vector.
    pub fn vertex_normals(&self) -> Vec<[f64; 3]> {
        let mut normals = vec![[0.0; 3]; self.positions.len()];
        for tri in &self.triangles {
            let [a, b, c] = tri.map(|v| self.positions[v as usize]);
            // The cross product's length is twice the area: exactly the weight wanted.
            let n = cross(sub(b, a), sub(c, a));
            for &v in tri {
                normals[v as usize] = add(normals[v as usize], n);
            }
        }
        for n in &mut normals {
            let len = norm(*n);
            *n = if len > 0.0 {
                scale(*n, 1.0 / len)
            } else {
                [0.0; 3]
            };
        }
        normals
    }

    /// True for vertices on an edge that exactly one triangle uses (holes and the outer rim).
    /// Edges shared by three or more triangles are non-manifold, not boundary.
    pub fn boundary_vertices(&self) -> Vec<bool> {
        let mut boundary = vec![false; self.positions.len()];
        for (u, v) in self.boundary_edges() {
            boundary[u as usize] = true;
            boundary[v as usize] = true;
        }
        boundary
    }

    /// The edges (smaller vertex first) that exactly one triangle uses.
    pub fn boundary_edges(&self) -> Vec<(u32, u32)> {
        let mut edges: Vec<(u32, u32)> = Vec::with_capacity(self.triangles.len() * 3);
        for &[a, b, c] in &self.triangles {
            for (u, v) in [(a, b), (b, c), (c, a)] {
                edges.push((u.min(v), u.max(v)));
            }
        }
        edges.sort_unstable();
        let mut out = Vec::new();
        let mut i = 0;
        while i < edges.len() {
            let mut j = i + 1;
            while j < edges.len() && edges[j] == edges[i] {
                j += 1;
            }
            if j - i == 1 {
                out.push(edges[i]);
            }
            i = j;
        }
        out
    }

    pub fn area(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| self.triangle_area(t))
            .sum()
    }

    pub(crate) fn triangle_area(&self, t: usize) -> f64 {
        let [a, b, c] = self.triangles[t].map(|v| self.positions[v as usize]);
        0.5 * norm(cross(sub(b, a), sub(c, a)))
    }

    /// `n` points uniformly distributed over the surface (by area), each with its triangle.
    /// Empty if the mesh has no area.
    pub fn sample_surface(&self, n: usize, rng: &mut impl rand::Rng) -> Vec<([f64; 3], u32)> {
        sampling::sample_surface(self, n, rng)
    }

    /// Exact closest surface point by brute force over all triangles: meant for a few queries
    /// such as landmarks. Returns (point, triangle, distance); with no triangles,
    /// (`p`, `u32::MAX`, infinity).
    pub fn closest_point(&self, p: [f64; 3]) -> ([f64; 3], u32, f64) {
        closest::closest_point(self, p)
    }

    /// (min, max) corners; for a mesh without vertices, (+inf, -inf) in every coordinate.
    pub fn bounding_box(&self) -> ([f64; 3], [f64; 3]) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in &self.positions {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        (lo, hi)
    }

    /// The same mesh (triangles, colours) with every position mapped by `f`.
    pub fn transformed(&self, f: impl Fn([f64; 3]) -> [f64; 3]) -> Self {
        TriangleMesh {
            positions: self.positions.iter().map(|&p| f(p)).collect(),
            triangles: self.triangles.clone(),
            colors: self.colors.clone(),
        }
    }
}

/// Error text quoting file content stays one short line: control characters are escaped and
/// long quotes cut, so a CLI can print it as is.
pub(crate) fn one_line(s: &str) -> String {
    const MAX: usize = 400;
    let mut out = String::with_capacity(s.len().min(MAX + 8));
    for (i, c) in s.chars().enumerate() {
        if i == MAX {
            out.push_str(" [...]");
            break;
        }
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

/// Two triangles per cell of an `n × n` vertex grid laid out row by row (vertex j·n + i).
pub fn grid_triangles(n: usize) -> Vec<[u32; 3]> {
    let mut triangles = Vec::with_capacity(2 * n.saturating_sub(1).pow(2));
    for j in 0..n.saturating_sub(1) {
        for i in 0..n - 1 {
            let a = (j * n + i) as u32;
            let b = a + 1;
            let c = a + n as u32;
            let d = c + 1;
            triangles.push([a, b, d]);
            triangles.push([a, d, c]);
        }
    }
    triangles
}

impl TriangleMesh {
    /// One line for `facemorph info`: sizes, boundary vertices, area, colours, bounding box.
    pub fn summary(&self) -> String {
        let (lo, hi) = self.bounding_box();
        let boundary = self.boundary_vertices().iter().filter(|b| **b).count();
        format!(
            "{} vertices, {} triangles, {} boundary vertices, area {:.1}, colours: {}, box {:?} .. {:?}",
            self.positions.len(),
            self.triangles.len(),
            boundary,
            self.area(),
            if self.colors.is_some() { "yes" } else { "no" },
            lo,
            hi
        )
    }
}

/// The mesh of `tris` over `positions`, without the vertices no triangle uses.
pub fn compact(positions: &[[f64; 3]], mut tris: Vec<[u32; 3]>) -> TriangleMesh {
    let mut new = vec![u32::MAX; positions.len()];
    let mut kept = Vec::new();
    for t in tris.iter_mut() {
        for v in t.iter_mut() {
            if new[*v as usize] == u32::MAX {
                new[*v as usize] = kept.len() as u32;
                kept.push(positions[*v as usize]);
            }
            *v = new[*v as usize];
        }
    }
    TriangleMesh {
        positions: kept,
        triangles: tris,
        colors: None,
    }
}
