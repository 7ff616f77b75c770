//! Landmarks: named points with an optional positional covariance, in the file formats of
//! scalismo (`.json`, `.csv`), scalismo-faces (`.tlms`), menpo (`.ljson`) and iBUG (`.pts`).
//!
//! Formats without names (`.pts`, headerless `.csv`, and `.ljson` unless every label marks
//! exactly one point) name each landmark by its decimal index in the file: "0", "1", …
//! 2D formats give z = 0 (`read_3d` refuses them instead). Every reader rejects an empty result, non-finite numbers and
//! duplicate ids, so that matching landmarks by id is never ambiguous.

mod csv;
pub mod ids;
mod ljson;
pub mod paint;
mod pts;
mod scalismo_json;
pub mod size;
mod tlms;

use crate::error::{Error, Result};
use crate::mesh::{one_line, TriangleMesh};
use std::path::Path;

#[derive(Clone, Debug, PartialEq)]
pub struct Landmark {
    pub id: String,
    pub point: [f64; 3],
    /// Covariance of the landmark's position (mm²), if the file gives one.
    pub noise: Option<[[f64; 3]; 3]>,
}

impl Landmark {
    pub(crate) fn at(id: impl Into<String>, point: [f64; 3]) -> Self {
        Landmark {
            id: id.into(),
            point,
            noise: None,
        }
    }
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Format {
    ScalismoJson,
    Ljson,
    Pts,
    Tlms,
    Csv,
}

fn format_of(path: &Path) -> Result<Format> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    Ok(match ext.as_deref() {
        Some("json") => Format::ScalismoJson,
        Some("ljson") => Format::Ljson,
        Some("pts") => Format::Pts,
        Some("tlms") => Format::Tlms,
        Some("csv") => Format::Csv,
        _ => {
            return Err(Error::file(
                path,
                "unknown landmark format (expected .json, .ljson, .pts, .tlms or .csv)",
            ))
        }
    })
}

/// Reads landmarks by extension: `.json` (scalismo), `.ljson` (menpo), `.pts` (iBUG),
/// `.tlms` (scalismo-faces; landmarks marked invisible are left out), `.csv`. Points given in
/// 2-D get z = 0 (image landmarks); `read_3d` refuses them.
pub fn read(path: &Path) -> Result<Vec<Landmark>> {
    Ok(read_with_dims(path)?.into_iter().map(|(l, _)| l).collect())
}

/// `read` for uses that need points in space (a mesh's landmarks, posterior targets): a landmark
/// given with two coordinates is an error naming it, not a point at z = 0.
pub fn read_3d(path: &Path) -> Result<Vec<Landmark>> {
    let lms = read_with_dims(path)?;
    if let Some((l, dim)) = lms.iter().find(|(_, d)| *d != 3) {
        return Err(Error::file(
            path,
            one_line(&format!(
                "landmark '{}' has {dim} coordinates; 3-D landmarks (x, y, z) are needed here",
                l.id
            )),
        ));
    }
    Ok(lms.into_iter().map(|(l, _)| l).collect())
}

/// Image landmarks (x right, y down) in continuous pixels: the photo spans [0, w] × [0, h] and
/// its first pixel's centre is (0.5, 0.5). A `.pts` file is in 300-W's and menpo's 1-based pixels
/// (the first centre is (1, 1)), so its points move by −0.5. A file of 3-D points is refused, as
/// is any landmark with a third coordinate.
pub fn read_2d(path: &Path) -> Result<Vec<(String, [f64; 2])>> {
    let shift = if format_of(path)? == Format::Pts {
        PTS_OFFSET
    } else {
        0.0
    };
    let lms = read_with_dims(path)?;
    if let Some((l, dim)) = lms.iter().find(|(_, d)| *d != 2) {
        return Err(Error::file(
            path,
            one_line(&format!(
                "landmark '{}' has {dim} coordinates; image landmarks have 2 (x, y in pixels)",
                l.id
            )),
        ));
    }
    Ok(lms
        .into_iter()
        .map(|(l, _)| (l.id, [l.point[0] - shift, l.point[1] - shift]))
        .collect())
}

/// A `.pts` file's coordinate minus the continuous pixel coordinate of the same point.
pub const PTS_OFFSET: f64 = 0.5;

/// The landmarks and how many coordinates the file gave each.
fn read_with_dims(path: &Path) -> Result<Vec<(Landmark, usize)>> {
    let format = format_of(path)?;
    let bytes = std::fs::read(path).map_err(|e| Error::file(path, e))?;
    let text = std::str::from_utf8(&bytes)
        .map_err(|e| Error::file(path, format!("not UTF-8 text (byte {})", e.valid_up_to())))?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    if text.trim().is_empty() {
        return Err(Error::file(path, "empty file"));
    }
    let lms = match format {
        Format::ScalismoJson => scalismo_json::parse(text),
        Format::Ljson => ljson::parse(text),
        Format::Pts => pts::parse(text),
        Format::Tlms => tlms::parse(text),
        Format::Csv => csv::parse(text),
    }
    .map_err(|e| Error::file(path, one_line(&e)))?;
    if lms.is_empty() {
        return Err(Error::file(path, "no landmarks"));
    }
    let only: Vec<Landmark> = lms.iter().map(|(l, _)| l.clone()).collect();
    check(&only).map_err(|e| Error::file(path, one_line(&e)))?;
    Ok(lms)
}

/// Writes by extension: `.json` (scalismo, with uncertainty), `.ljson`, `.tlms`, `.csv`,
/// `.pts`. Only `.json` keeps `noise`. `.pts` has no ids and holds 2D points, so it takes only
/// landmarks named "0".."N-1" in order with z = 0.
pub fn write(path: &Path, lms: &[Landmark]) -> Result<()> {
    let format = format_of(path)?;
    check(lms).map_err(|e| Error::file(path, e))?;
    let text = match format {
        Format::ScalismoJson => scalismo_json::write(lms),
        Format::Ljson => ljson::write(lms),
        Format::Pts => pts::write(lms),
        Format::Tlms => tlms::write(lms),
        Format::Csv => csv::write(lms),
    }
    .map_err(|e| Error::file(path, e))?;
    std::fs::write(path, text).map_err(|e| Error::file(path, e))
}

/// Text formats that live inside other files (BFM-2017 keeps its landmarks as a string in
/// the model file).
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum TextFormat {
    /// scalismo's landmark JSON, as `.json` files.
    ScalismoJson,
    /// scalismo-faces' `.tlms` lines.
    Tlms,
}

/// Landmarks in 3-D from `text`, checked as [`read_3d`] checks a file; an empty list is
/// allowed here (a model may have none). Errors are one line.
pub fn parse_text(text: &str, format: TextFormat) -> std::result::Result<Vec<Landmark>, String> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let lms = match format {
        TextFormat::ScalismoJson => scalismo_json::parse(text),
        TextFormat::Tlms => tlms::parse(text),
    }
    .map_err(|e| one_line(&e))?;
    if let Some((l, dim)) = lms.iter().find(|(_, d)| *d != 3) {
        return Err(format!("landmark '{}' has {dim} coordinates, not 3", l.id));
    }
    let lms: Vec<Landmark> = lms.into_iter().map(|(l, _)| l).collect();
    check(&lms).map_err(|e| one_line(&e))?;
    Ok(lms)
}

/// `lms` as scalismo landmark JSON text, what [`write`] puts in a `.json` file.
pub fn scalismo_json_text(lms: &[Landmark]) -> std::result::Result<String, String> {
    check(lms)?;
    scalismo_json::write(lms)
}

/// Fails, naming the farthest landmark and its distance, if any landmark lies farther than
/// `tol` from the surface of `mesh`.
pub fn check_on_mesh(
    path_for_errors: &Path,
    lms: &[Landmark],
    mesh: &TriangleMesh,
    tol: f64,
) -> Result<()> {
    if mesh.triangles.is_empty() {
        return Err(Error::file(
            path_for_errors,
            "cannot check landmarks against a mesh without triangles",
        ));
    }
    let mut far = 0;
    let mut worst: Option<(&str, f64)> = None;
    for lm in lms {
        let (_, _, d) = mesh.closest_point(lm.point);
        if d.is_nan() || d > tol {
            far += 1;
            if worst.is_none_or(|(_, w)| d > w || d.is_nan()) {
                worst = Some((&lm.id, d));
            }
        }
    }
    match worst {
        None => Ok(()),
        Some((id, d)) => Err(Error::file(
            path_for_errors,
            format!(
                "landmark '{id}' is {d:.4} from the mesh surface, farther than the tolerance \
                 {tol} ({far} of {} landmarks are too far)",
                lms.len()
            ),
        )),
    }
}

/// Fails, naming the file, when the landmarks cannot fix an alignment to a face: all at one
/// point or all on a line (a similarity would scale the face to nothing, or spin it freely).
pub fn check_spread(path_for_errors: &Path, lms: &[Landmark]) -> Result<()> {
    let points: Vec<[f64; 3]> = lms.iter().map(|l| l.point).collect();
    match crate::similarity::degenerate(&points) {
        None => Ok(()),
        Some(why) => Err(Error::file(
            path_for_errors,
            format!(
                "its {} landmarks {why} (degenerate landmarks): an alignment needs at least \
                 three landmarks not on a line",
                lms.len()
            ),
        )),
    }
}

/// [`check_spread`], and fails when the landmarks lie in one plane: 2-D landmarks with z = 0,
/// say, where a face's 3-D landmarks are needed (its nose stands out of the eyes' plane).
pub fn check_3d(path_for_errors: &Path, lms: &[Landmark]) -> Result<()> {
    check_spread(path_for_errors, lms)?;
    let points: Vec<[f64; 3]> = lms.iter().map(|l| l.point).collect();
    let s = crate::similarity::spread(&points);
    if lms.len() >= 4 && s[2] < 1e-3 * s[0] {
        let flat_z = lms.iter().all(|l| l.point[2] == 0.0);
        return Err(Error::file(
            path_for_errors,
            format!(
                "its {} landmarks all lie in one plane{}: 3-D landmarks of a face are needed",
                lms.len(),
                if flat_z {
                    " (every z is 0: 2-D landmarks?)"
                } else {
                    ""
                }
            ),
        ));
    }
    Ok(())
}

pub fn find<'a>(lms: &'a [Landmark], id: &str) -> Option<&'a Landmark> {
    lms.iter().find(|l| l.id == id)
}

/// Invariants shared by every format, on read and on write.
fn check(lms: &[Landmark]) -> std::result::Result<(), String> {
    let mut ids: Vec<&str> = lms.iter().map(|l| l.id.as_str()).collect();
    ids.sort_unstable();
    if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
        return Err(format!("landmark id '{}' appears more than once", w[0]));
    }
    for lm in lms {
        if !lm.point.iter().all(|c| c.is_finite()) {
            return Err(format!(
                "landmark '{}' has a non-finite coordinate {:?}",
                lm.id, lm.point
            ));
        }
        if let Some(cov) = &lm.noise {
            if !cov.iter().flatten().all(|c| c.is_finite()) {
                return Err(format!("landmark '{}' has a non-finite covariance", lm.id));
            }
            let scale = cov.iter().flatten().fold(0.0f64, |m, c| m.max(c.abs()));
            let asymmetric = (0..3)
                .flat_map(|r| (0..r).map(move |c| (r, c)))
                .any(|(r, c)| (cov[r][c] - cov[c][r]).abs() > 1e-12 * scale);
            if asymmetric {
                return Err(format!(
                    "landmark '{}' has a covariance that is not symmetric",
                    lm.id
                ));
            }
        }
    }
    Ok(())
}

/// A finite number, parsed without regard to locale ("1e-3" is fine, "1,5" is not).
fn number(s: &str) -> std::result::Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("non-finite number '{s}'")),
        Err(_) => Err(format!("malformed number '{s}'")),
    }
}

/// True when the ids are "0", "1", … in order: what index-named formats produce.
fn ids_are_indices(lms: &[Landmark]) -> bool {
    lms.iter().enumerate().all(|(i, l)| l.id == i.to_string())
}

/// Lines of a text file, whatever its line endings.
fn lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    let sep = if text.contains('\n') { '\n' } else { '\r' };
    text.split(sep)
        .map(|l| l.strip_suffix('\r').unwrap_or(l))
        .enumerate()
        .map(|(i, l)| (i + 1, l))
}
