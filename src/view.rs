//! Opening a file in the viewer (`facemorph-viewer`, the workspace's `viewer/` crate). The viewer
//! is its own binary so that the command-line tools build without egui; this finds it beside the
//! running `facemorph` (both land in `target/<profile>/`) or on PATH.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

pub const VIEWER: &str = "facemorph-viewer";

/// The viewer binary beside `exe`, else the first on `path_var`.
pub fn find_viewer(exe: Option<&Path>, path_var: Option<&std::ffi::OsStr>) -> Option<PathBuf> {
    let name = format!("{VIEWER}{}", std::env::consts::EXE_SUFFIX);
    let beside = exe.and_then(|e| e.parent()).map(|d| d.join(&name));
    beside
        .into_iter()
        .chain(
            path_var
                .into_iter()
                .flat_map(std::env::split_paths)
                .map(|d| d.join(&name)),
        )
        .find(|p| p.is_file())
}

pub fn open(file: &Path, extra: &[String]) -> Result<()> {
    if !file.exists() {
        return Err(Error::file(file, "no such file or folder"));
    }
    let exe = std::env::current_exe().ok();
    let viewer = find_viewer(exe.as_deref(), std::env::var_os("PATH").as_deref()).ok_or_else(|| {
        Error::msg(format!(
            "{VIEWER} is not built: run `cargo build --release -p {VIEWER}` (it lands beside facemorph)"
        ))
    })?;
    let status = std::process::Command::new(&viewer)
        .args(extra)
        .arg(file)
        .status()
        .map_err(|e| Error::file(&viewer, e))?;
    if status.success() {
        Ok(())
    } else {
        Err(Error::msg(format!("{VIEWER} {}: {status}", file.display())))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_viewer_beside_the_binary_before_path() {
        let a = tempfile::tempdir().unwrap();
        let b = tempfile::tempdir().unwrap();
        let name = format!("{VIEWER}{}", std::env::consts::EXE_SUFFIX);
        let exe = a.path().join("facemorph");
        let path_var = std::env::join_paths([b.path()]).unwrap();
        assert_eq!(find_viewer(Some(&exe), Some(&path_var)), None);
        std::fs::write(b.path().join(&name), "").unwrap();
        assert_eq!(
            find_viewer(Some(&exe), Some(&path_var)),
            Some(b.path().join(&name))
        );
        std::fs::write(a.path().join(&name), "").unwrap();
        assert_eq!(
            find_viewer(Some(&exe), Some(&path_var)),
            Some(a.path().join(&name))
        );
    }

    #[test]
    fn a_missing_file_is_named() {
        let e = open(Path::new("/nonexistent/face.ply"), &[]).unwrap_err();
        assert!(e.to_string().starts_with("/nonexistent/face.ply: "), "{e}");
    }
}
