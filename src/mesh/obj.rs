//! Wavefront OBJ: positions (with optional `r g b [a]` vertex colours) and faces; polygons are
//! triangulated by ear clipping (`super::polygon`), so concave faces stay inside their outline.
//!
//! Not tobj: tobj renumbers vertices in order of first use by a face and drops unused ones,
//! which breaks landmark files and models that name vertices by their index in the file, and
//! it parses coordinates as f32. Normals and groups are skipped; all objects and groups share one
//! vertex list, so they are simply concatenated. Texture coordinates and materials are kept only
//! for `super::texture` ([`parse_textured`]), so that every other mesh stays as it was.

use super::TriangleMesh;
use crate::error::{Error, Result};
use std::fmt::Write as _;
use std::io::BufRead;
use std::path::Path;

/// What `super::texture` needs beyond the triangle mesh, per triangle of the mesh `parse` returns.
#[derive(Clone, Debug, Default)]
pub(super) struct Texturing {
    /// The `vt` lines' (u, v).
    pub uvs: Vec<[f64; 2]>,
    /// Per triangle: its corners' indices into `uvs`, when every corner of its face named one.
    pub uv_triangles: Vec<Option<[u32; 3]>>,
    /// Per triangle: the `usemtl` in effect, as an index into `materials`.
    pub triangle_material: Vec<Option<u32>>,
    pub materials: Vec<String>,
    /// The `mtllib` lines' arguments, as written.
    pub mtllibs: Vec<String>,
}

pub(super) fn parse(bytes: &[u8]) -> std::result::Result<TriangleMesh, String> {
    parse_obj(bytes, false).map(|(m, _)| m)
}

/// The mesh as `parse` reads it, and its texture coordinates and materials.
pub(super) fn parse_textured(
    bytes: &[u8],
) -> std::result::Result<(TriangleMesh, Texturing), String> {
    parse_obj(bytes, true)
}

fn parse_obj(
    bytes: &[u8],
    textured: bool,
) -> std::result::Result<(TriangleMesh, Texturing), String> {
    let text = String::from_utf8_lossy(bytes);
    let mut tex = Texturing::default();
    let mut face_uv: Vec<Option<u32>> = Vec::new();
    let mut material: Option<u32> = None;
    // Polygons' texture corners, beside `polygons`.
    let mut polygon_uvs: Vec<Option<Vec<u32>>> = Vec::new();
    let mut positions: Vec<[f64; 3]> = Vec::new();
    let mut colors: Vec<Option<[f32; 4]>> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let mut face: Vec<u32> = Vec::new();
    // Faces of more than three vertices: where their fan starts in `triangles`, and their
    // vertices, re-triangulated by ear clipping once every vertex is known.
    let mut polygons: Vec<(usize, Vec<u32>)> = Vec::new();
    let mut pending = String::new();

    // Lone '\r' line ends (classic Mac) only count when the file has no '\n' at all.
    let separator = if text.contains('\n') { '\n' } else { '\r' };
    for (line_no, raw) in text.split(separator).enumerate() {
        let raw = raw.strip_suffix('\r').unwrap_or(raw);
        // A trailing backslash continues the statement on the next line.
        if let Some(head) = raw.strip_suffix('\\') {
            pending.push_str(head);
            pending.push(' ');
            continue;
        }
        let joined;
        let line = if pending.is_empty() {
            raw
        } else {
            pending.push_str(raw);
            joined = std::mem::take(&mut pending);
            joined.as_str()
        };
        let line = line.split('#').next().unwrap_or("");
        let mut words = line.split_whitespace();
        let at = |what: &str| format!("line {}: {what}", line_no + 1);
        match words.next() {
            Some("v") => {
                let vals: Vec<&str> = words.collect();
                let (p, c) = vertex(&vals).map_err(|e| at(&e))?;
                positions.push(p);
                colors.push(c);
            }
            Some("f") => {
                face.clear();
                face_uv.clear();
                for word in words {
                    face.push(vertex_ref(word, positions.len()).map_err(|e| at(&e))?);
                    if textured {
                        face_uv.push(uv_ref(word, tex.uvs.len()).map_err(|e| at(&e))?);
                    }
                }
                if face.len() < 3 {
                    return Err(at(&format!(
                        "face has {} vertices; need at least 3",
                        face.len()
                    )));
                }
                let uv: Option<Vec<u32>> = face_uv.iter().copied().collect();
                if face.len() > 3 {
                    polygons.push((triangles.len(), face.clone()));
                    if textured {
                        polygon_uvs.push(uv.clone());
                    }
                }
                for k in 1..face.len() - 1 {
                    triangles.push([face[0], face[k], face[k + 1]]);
                    if textured {
                        tex.uv_triangles
                            .push(uv.as_ref().map(|t| [t[0], t[k], t[k + 1]]));
                        tex.triangle_material.push(material);
                    }
                }
            }
            Some("vt") if textured => {
                let vals: Vec<&str> = words.collect();
                if vals.is_empty() || vals.len() > 3 {
                    return Err(at(&format!(
                        "texture coordinate has {} values; expected u [v [w]]",
                        vals.len()
                    )));
                }
                let mut uv = [0.0; 2];
                for (k, v) in vals.iter().take(2).enumerate() {
                    uv[k] = v
                        .parse::<f64>()
                        .ok()
                        .filter(|x| x.is_finite())
                        .ok_or_else(|| at(&format!("malformed texture coordinate '{v}'")))?;
                }
                tex.uvs.push(uv);
            }
            Some("usemtl") if textured => {
                let name = line.trim_start()["usemtl".len()..].trim().to_string();
                let k = match tex.materials.iter().position(|m| *m == name) {
                    Some(k) => k,
                    None => {
                        tex.materials.push(name);
                        tex.materials.len() - 1
                    }
                };
                material = Some(k as u32);
            }
            Some("mtllib") if textured => {
                tex.mtllibs
                    .push(line.trim_start()["mtllib".len()..].trim().to_string());
            }
            // Everything else (vn, o, g, s, l, p, free-form geometry; vt, usemtl and mtllib
            // unless textured) does not change the triangle mesh.
            _ => {}
        }
    }
    if !pending.is_empty() {
        return Err("file ends inside a continued line".into());
    }
    if positions.is_empty() {
        return Err("no vertices ('v' lines)".into());
    }
    super::polygon::retriangulate(&positions, &mut triangles, &polygons)?;
    if let Some(t) = tex
        .uv_triangles
        .iter()
        .flatten()
        .find(|t| t.iter().any(|&k| k as usize >= tex.uvs.len()))
    {
        return Err(format!(
            "a face names texture coordinate {} (1-based), but there are only {}",
            t.iter().max().map_or(0, |k| k + 1),
            tex.uvs.len()
        ));
    }
    // The same ear clipping on the polygon's corners gives each triangle's texture corners: it
    // sees the same positions in the same order, so it cuts the same ears.
    for ((start, poly), uv) in polygons.iter().zip(&polygon_uvs) {
        let Some(uv) = uv else { continue };
        let corners: Vec<[f64; 3]> = poly.iter().map(|&v| positions[v as usize]).collect();
        let order: Vec<u32> = (0..poly.len() as u32).collect();
        let mut tris = Vec::new();
        super::polygon::triangulate(&corners, &order, &mut tris);
        for (k, t) in tris.iter().enumerate() {
            debug_assert_eq!(triangles[start + k], t.map(|c| poly[c as usize]));
            tex.uv_triangles[start + k] = Some(t.map(|c| uv[c as usize]));
        }
    }
    let colors = match colors.iter().position(Option::is_none) {
        None => Some(colors.into_iter().flatten().collect()),
        Some(_) if colors.iter().all(Option::is_none) => None,
        Some(i) => {
            return Err(format!(
                "vertex {i} has no colour although other vertices have one"
            ))
        }
    };
    Ok((
        TriangleMesh {
            positions,
            triangles,
            colors,
        },
        tex,
    ))
}

/// The texture coordinate of a face vertex `v/vt[/vn]` (None for `v` or `v//vn`), 1-based or
/// negative = relative to the `vt` lines so far.
fn uv_ref(word: &str, defined: usize) -> std::result::Result<Option<u32>, String> {
    match word.split('/').nth(1).filter(|s| !s.is_empty()) {
        None => Ok(None),
        Some(vt) => index(vt, word, defined, "texture coordinate").map(Some),
    }
}

/// One index of a face vertex `word`: 1-based, or negative = relative to the `what`s defined so
/// far.
fn index(field: &str, word: &str, defined: usize, what: &str) -> std::result::Result<u32, String> {
    let i: i64 = field
        .parse()
        .map_err(|_| format!("malformed {what} index in face vertex '{word}'"))?;
    let index = match i {
        0 => return Err(format!("face vertex '{word}': OBJ indices start at 1")),
        i if i > 0 => i - 1,
        i => defined as i64 + i,
    };
    if index < 0 {
        return Err(format!(
            "face vertex '{word}' points before the first {what} ({defined} defined so far)"
        ));
    }
    u32::try_from(index).map_err(|_| format!("face vertex '{word}': {what} index out of range"))
}

/// The values of a `v` line: x y z, x y z w, x y z r g b or x y z r g b a.
fn vertex(vals: &[&str]) -> std::result::Result<([f64; 3], Option<[f32; 4]>), String> {
    let coord = |i: usize| -> std::result::Result<f64, String> {
        vals[i]
            .parse::<f64>()
            .map_err(|_| format!("malformed coordinate '{}'", vals[i]))
    };
    let colour = |i: usize| -> std::result::Result<f32, String> {
        vals[i]
            .parse::<f32>()
            .map_err(|_| format!("malformed colour '{}'", vals[i]))
    };
    if !matches!(vals.len(), 3 | 4 | 6 | 7) {
        return Err(format!(
            "vertex has {} values; expected x y z, x y z w, x y z r g b or x y z r g b a",
            vals.len()
        ));
    }
    let mut p = [coord(0)?, coord(1)?, coord(2)?];
    let mut c = None;
    if vals.len() == 4 {
        let w = coord(3)?;
        if w == 0.0 {
            return Err("vertex has homogeneous weight w = 0".into());
        }
        p = p.map(|x| x / w);
    } else if vals.len() >= 6 {
        let a = if vals.len() == 7 { colour(6)? } else { 1.0 };
        c = Some([colour(3)?, colour(4)?, colour(5)?, a]);
    }
    Ok((p, c))
}

/// The first `k` vertex positions of an OBJ file, streamed: the rest of the file is not read.
/// Rig files such as ICT FaceKit's keep the face area first, so loading a hundred of them this
/// way takes a fraction of a second. Continued lines are not supported here.
pub fn read_vertex_prefix(path: &Path, k: usize) -> Result<Vec<[f64; 3]>> {
    let f = std::fs::File::open(path).map_err(|e| Error::file(path, e))?;
    let mut r = std::io::BufReader::with_capacity(1 << 16, f);
    let mut out = Vec::with_capacity(k);
    let mut line = Vec::new();
    let mut line_no = 0usize;
    while out.len() < k {
        line.clear();
        line_no += 1;
        if r.read_until(b'\n', &mut line)
            .map_err(|e| Error::file(path, e))?
            == 0
        {
            return Err(Error::file(
                path,
                format!("has only {} vertices; {k} are needed", out.len()),
            ));
        }
        if !line.starts_with(b"v ") && !line.starts_with(b"v\t") {
            continue;
        }
        let at = |e: String| Error::file(path, format!("line {line_no}: {e}"));
        let text = std::str::from_utf8(&line).map_err(|_| at("not UTF-8 text".into()))?;
        let text = text.split('#').next().unwrap_or("");
        let vals: Vec<&str> = text.split_whitespace().skip(1).collect();
        let (p, _) = vertex(&vals).map_err(at)?;
        if p.iter().any(|v| !v.is_finite()) {
            return Err(at(format!("vertex '{}' is not finite", text.trim())));
        }
        out.push(p);
    }
    Ok(out)
}

/// `v`, `v/vt`, `v//vn` or `v/vt/vn`, 1-based, or negative = relative to the vertices so far.
fn vertex_ref(word: &str, defined: usize) -> std::result::Result<u32, String> {
    index(
        word.split('/').next().unwrap_or(""),
        word,
        defined,
        "vertex",
    )
}

pub(super) fn write(mesh: &TriangleMesh) -> Vec<u8> {
    let mut s = String::with_capacity(mesh.positions.len() * 60 + mesh.triangles.len() * 24);
    // Alpha is not written: OBJ vertex colours are RGB.
    s.push_str("# facemorph\n");
    for (i, p) in mesh.positions.iter().enumerate() {
        // {:?} is the shortest text that parses back to the same f64.
        let _ = write!(s, "v {:?} {:?} {:?}", p[0], p[1], p[2]);
        if let Some(c) = &mesh.colors {
            let c = c[i];
            let _ = write!(s, " {:?} {:?} {:?}", c[0], c[1], c[2]);
        }
        s.push('\n');
    }
    for t in &mesh.triangles {
        let _ = writeln!(s, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    s.into_bytes()
}
