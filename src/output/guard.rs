//! Outputs kept apart from inputs: before any work, an output that is, contains or lies inside
//! one of the command's inputs is refused, so `fit --image photos/a.png -o photos` or
//! `posterior m.h5 -o m.h5` cannot replace what they read. Paths are compared as the files they
//! name (symbolic links and `..` resolved, hard links by inode), not as strings.

use crate::error::{Error, Result};
use std::path::{Component, Path, PathBuf};

/// `path` made absolute with every link resolved, also when its last components do not exist
/// yet (they are appended to the deepest existing ancestor's real path).
pub fn real_path(path: &Path) -> Result<PathBuf> {
    let abs = std::path::absolute(path).map_err(|e| Error::file(path, e))?;
    let mut existing = abs.as_path();
    let mut rest = Vec::new();
    loop {
        if let Ok(r) = std::fs::canonicalize(existing) {
            let mut out = r;
            for c in rest.iter().rev() {
                match c {
                    Component::ParentDir => {
                        out.pop();
                    }
                    Component::Normal(n) => out.push(n),
                    _ => {}
                }
            }
            return Ok(out);
        }
        match (existing.parent(), existing.components().next_back()) {
            (Some(parent), Some(c)) => {
                rest.push(c);
                existing = parent;
            }
            _ => return Ok(abs),
        }
    }
}

/// Whether `a` and `b` are the same existing file (also through a hard link).
fn same_file(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

/// Refuses an output that is, contains or lies inside an input. Each path comes with the flag
/// that named it, for the message.
pub fn apart(outputs: &[(&str, &Path)], inputs: &[(&str, &Path)]) -> Result<()> {
    for &(oflag, out) in outputs {
        let o = real_path(out)?;
        for &(iflag, input) in inputs {
            let i = real_path(input)?;
            let why = if o == i || same_file(out, input) {
                "is"
            } else if i.starts_with(&o) {
                "contains"
            } else if o.starts_with(&i) {
                "lies inside"
            } else {
                continue;
            };
            return Err(Error::file(
                out,
                format!(
                    "the output ({oflag}) {why} the input {} ({iflag}): refused, pick an output apart from the inputs",
                    input.display()
                ),
            ));
        }
    }
    Ok(())
}

/// A clap value parser for an output file that must have one of `exts` (lower case, no dot).
fn with_extension(s: &str, exts: &[&str], what: &str) -> std::result::Result<PathBuf, String> {
    let p = PathBuf::from(s);
    if s.ends_with('/') {
        return Err(format!(
            "{what} is a file, not a folder (drop the trailing /)"
        ));
    }
    let ext = p
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    if exts.contains(&ext.as_str()) {
        Ok(p)
    } else {
        let list: Vec<String> = exts.iter().map(|e| format!(".{e}")).collect();
        Err(format!("{what} must end in {}", list.join(", ")))
    }
}

/// `-o` of a command that writes a model (statismo / BFM-2017 HDF5).
pub fn h5_output(s: &str) -> std::result::Result<PathBuf, String> {
    with_extension(s, &["h5"], "a model file (HDF5)")
}

/// `-o` of a command that writes a JSON file (a landmark mapping).
pub fn json_output(s: &str) -> std::result::Result<PathBuf, String> {
    with_extension(s, &["json"], "a JSON file")
}

/// `-o` of a command that writes landmarks (the format follows the extension).
pub fn landmarks_output(s: &str) -> std::result::Result<PathBuf, String> {
    with_extension(
        s,
        &["json", "ljson", "pts", "tlms", "csv"],
        "a landmark file",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_on_inputs_are_refused_however_they_are_spelled() {
        let d = tempfile::tempdir().unwrap();
        let photos = d.path().join("photos");
        std::fs::create_dir(&photos).unwrap();
        let a = photos.join("a.png");
        std::fs::write(&a, "x").unwrap();
        let msg = |o: &Path| {
            apart(&[("-o", o)], &[("--image", &a)])
                .unwrap_err()
                .to_string()
        };
        assert!(
            msg(&photos).contains("contains the input"),
            "{}",
            msg(&photos)
        );
        assert!(msg(&a).contains(" is the input"));
        assert!(msg(&photos.join("a.png/fit")).contains("lies inside"));
        // Spelled with `..`, through a link to the folder, and as a hard link.
        assert!(msg(&photos.join("new/../a.png")).contains(" is the input"));
        let link = d.path().join("link");
        std::os::unix::fs::symlink(&photos, &link).unwrap();
        assert!(msg(&link).contains("contains"));
        let hard = d.path().join("hard.png");
        std::fs::hard_link(&a, &hard).unwrap();
        assert!(msg(&hard).contains(" is the input"));
        // Apart: a sibling folder, a sibling whose name starts like the input's folder.
        for o in [d.path().join("fits"), d.path().join("photos2")] {
            apart(&[("-o", &o)], &[("--image", &a), ("--image", &photos)]).unwrap();
        }
    }

    #[test]
    fn model_outputs_need_their_extension() {
        assert!(h5_output("m.h5").is_ok() && h5_output("M.H5").is_ok());
        for bad in ["x.ply", "post.json", "m", "m.h5/"] {
            assert!(h5_output(bad).is_err(), "{bad}");
        }
        assert!(landmarks_output("a.pts").is_ok() && landmarks_output("a.h5").is_err());
    }
}
