//! The listing `facemorph info` prints: the file's whole tree as HDF5 sees it (so that a file
//! this crate cannot use still shows what it holds), then a summary of each model found.

use super::read::{
    claimed_len, descriptor, open_file, read_model, read_string, shape_text, type_name,
};
use super::{InFile, StatismoModel, RANK_0};
use crate::error::{Error, Result};
use hdf5::types::TypeDescriptor;
use hdf5::{Dataset, Group, LocationType};
use std::fmt::Write as _;
use std::path::Path;

/// Human-readable summary for `facemorph info`: every group, dataset (shape, type) and
/// attribute, then for each model found (at the root, or in top-level groups such as /shape):
/// N, M, rank, variances and provenance.
pub fn describe(path: &Path) -> Result<String> {
    let file = open_file(path)?;
    let fail = |p: String| Error::file(path, p);
    let mut out = String::new();
    let _ = writeln!(out, "{}", path.display());
    let root = file.group("/").map_err(|e| fail(format!("/: {e}")))?;
    walk(&root, "", &mut out).map_err(fail)?;

    let mut models = Vec::new();
    if is_model_group(&root) {
        models.push(String::new());
    } else {
        for name in root.member_names().map_err(|e| fail(format!("/: {e}")))? {
            if let Ok(g) = root.group(&name) {
                if is_model_group(&g) {
                    models.push(name);
                }
            }
        }
    }
    if models.is_empty() {
        return Err(fail(
            "no statismo model here (no group holding model/ and representer/)".into(),
        ));
    }
    for group in models {
        let (m, (major, minor)) = read_model(&file, &group).map_err(fail)?;
        summarize(&mut out, &format!("/{group}"), &m, major, minor);
    }
    Ok(out)
}

fn is_model_group(g: &Group) -> bool {
    g.link_exists("model") && g.link_exists("representer")
}

/// A string's value shortened to one line for the listing.
fn preview(s: &str) -> String {
    let line = s.lines().next().unwrap_or("");
    let mut p: String = line.chars().take(60).collect();
    if p.len() < s.len() {
        p.push('…');
    }
    format!("{p:?}")
}

fn walk(g: &Group, prefix: &str, out: &mut String) -> InFile<()> {
    let here = if prefix.is_empty() { "/" } else { prefix };
    list_attributes(g, here, out);
    let names = g.member_names().map_err(|e| format!("{here}: {e}"))?;
    for name in names {
        let full = format!("{prefix}/{name}");
        match g.loc_type_by_name(&name) {
            Ok(LocationType::Group) => {
                let _ = writeln!(out, "  {full}/");
                let sub = g.group(&name).map_err(|e| format!("{full}: {e}"))?;
                walk(&sub, &full, out)?;
            }
            Ok(LocationType::Dataset) => {
                let ds = g.dataset(&name).map_err(|e| format!("{full}: {e}"))?;
                let _ = write!(out, "  {full}  {}", shape_text(&ds.shape()));
                let t = descriptor(&ds, &full)?;
                let _ = write!(out, "  {}", type_name(&t));
                // Text and tiny numeric datasets (versions, noise variance) show their values.
                if is_text(&t) || claimed_len(&ds, &full, true).is_ok_and(|n| n <= 4) {
                    let values = if is_text(&t) {
                        read_string(&ds, false, &full).map(|s| preview(&s))
                    } else {
                        numbers_text(&ds, &t)
                    };
                    if let Ok(v) = values {
                        let _ = write!(out, "  {v}");
                    }
                }
                out.push('\n');
                list_attributes(&ds, &full, out);
            }
            _ => {
                let _ = writeln!(out, "  {full}  (not a group or dataset)");
            }
        }
    }
    Ok(())
}

fn numbers_text(ds: &Dataset, t: &TypeDescriptor) -> InFile<String> {
    let values: Vec<String> = match t {
        TypeDescriptor::Integer(_) | TypeDescriptor::Unsigned(_) => ds
            .read_raw::<i64>()
            .map_err(|e| e.to_string())?
            .iter()
            .map(i64::to_string)
            .collect(),
        TypeDescriptor::Float(_) => ds
            .read_raw::<f64>()
            .map_err(|e| e.to_string())?
            .iter()
            .map(f64::to_string)
            .collect(),
        _ => return Err("not numbers".into()),
    };
    Ok(values.join(" "))
}

fn is_text(t: &TypeDescriptor) -> bool {
    matches!(
        t,
        TypeDescriptor::FixedAscii(_)
            | TypeDescriptor::FixedUnicode(_)
            | TypeDescriptor::VarLenAscii
            | TypeDescriptor::VarLenUnicode
    )
}

fn list_attributes(loc: &hdf5::Location, full: &str, out: &mut String) {
    for name in loc.attr_names().unwrap_or_default() {
        let _ = write!(out, "  {full} @{name}");
        if let Ok(attr) = loc.attr(&name) {
            let _ = write!(out, "  {}", shape_text(&attr.shape()));
            if let Ok(t) = descriptor(&attr, full) {
                let _ = write!(out, "  {}", type_name(&t));
                if let Ok(s) = read_string(&attr, true, full) {
                    let _ = write!(out, "  {}", preview(&s));
                }
            }
        }
        out.push('\n');
    }
}

fn summarize(out: &mut String, group: &str, m: &StatismoModel, major: i64, minor: i64) {
    let total: f64 = m.variance.iter().map(|&v| v as f64).sum();
    let _ = writeln!(out, "\nmodel at {group} (statismo {major}.{minor})");
    let _ = writeln!(
        out,
        "  N = {} points, M = {} triangles, rank r = {}",
        m.points.len(),
        m.cells.len(),
        m.rank
    );
    if m.rank == 0 {
        let _ = writeln!(out, "  {RANK_0}: listed here, refused everywhere else");
    }
    let _ = write!(out, "  total variance {total:.6e}");
    if let (Some(&first), true) = (m.variance.first(), total > 0.0) {
        let _ = write!(
            out,
            " (first component {:.1}%)",
            100.0 * first as f64 / total
        );
    }
    let _ = writeln!(out, ", noise variance {:e}", m.noise_variance);
    if !m.variance.is_empty() {
        let shown: Vec<String> = m
            .variance
            .iter()
            .take(5)
            .map(|v| format!("{v:.4e}"))
            .collect();
        let more = if m.rank > 5 {
            format!(" … {:.4e}", m.variance[m.rank - 1])
        } else {
            String::new()
        };
        let _ = writeln!(out, "  variances {}{more}", shown.join(" "));
    }
    let _ = writeln!(out, "  build time: {}", m.info.build_time);
    let _ = writeln!(out, "  builder: {}", m.info.builder_name);
    for (key, value) in &m.info.parameters {
        let mut lines = value.lines();
        let _ = writeln!(out, "  parameter {key} = {}", lines.next().unwrap_or(""));
        for line in lines {
            let _ = writeln!(out, "      {line}");
        }
    }
}
