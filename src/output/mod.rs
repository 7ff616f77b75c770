//! facemorph's one rule for outputs: it replaces or deletes only what it wrote itself, and an
//! output never appears half-written. Every file goes through a temporary file beside it and a
//! rename, so a killed run leaves the old file or the new one, not a stump; result folders carry
//! a marker and are the only folders ever replaced ([`result`]); outputs are kept apart from
//! inputs ([`guard`]); result folder names from input stems cannot leave the output ([`name`]).

pub mod guard;
pub mod name;
pub mod result;

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// Writes `name` in the output folder `dir` as [`write_atomic`] does, except that a symbolic link
/// already there is refused: inside an output folder nothing follows a link out of it.
pub fn write_in(dir: &Path, name: &str, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let path = dir.join(name);
    not_a_link(&path)?;
    write_atomic(&path, write)
}

/// The marker of an output folder that facemorph fills with files of its own names (samples,
/// synthetic targets, expression fields, a reference, metrics).
pub const FOLDER_MARKER: &str = "facemorph-folder.json";

/// Whether `dir` may be an output folder that facemorph fills: absent, empty, or marked by an
/// earlier run. A folder holding anything else is refused, since the files written into it could
/// replace the user's own of the same name. Ok(true) when it is already marked.
pub fn check_folder(dir: &Path) -> Result<bool> {
    // `new/../photos` is `photos`, though `new` does not exist yet.
    let dir = &guard::real_path(dir)?;
    let Ok(m) = std::fs::symlink_metadata(dir) else {
        return Ok(false);
    };
    if !m.is_dir() && !std::fs::metadata(dir).is_ok_and(|m| m.is_dir()) {
        return Err(Error::file(dir, "exists and is a file, not a folder"));
    }
    if std::fs::symlink_metadata(dir.join(FOLDER_MARKER)).is_ok_and(|m| m.is_file()) {
        return Ok(true);
    }
    let empty = std::fs::read_dir(dir)
        .map_err(|e| Error::file(dir, e))?
        .next()
        .is_none();
    if empty {
        return Ok(false);
    }
    Err(Error::file(
        dir,
        format!(
            "exists and holds files facemorph did not write (no {FOLDER_MARKER}): not written into; pick a new or empty folder"
        ),
    ))
}

/// The output folder `output` of a command that fills it: apart from its inputs ([`guard::apart`])
/// and new, empty or its own ([`check_folder`]); checked before any work.
pub fn check_output_folder(output: &Path, inputs: &[(&str, &Path)]) -> Result<()> {
    guard::apart(&[("-o", output)], inputs)?;
    check_folder(output).map(|_| ())
}

/// Makes `dir` an output folder of `kind` ([`check_folder`], then created and marked).
pub fn claim_folder(dir: &Path, kind: &str) -> Result<()> {
    if check_folder(dir)? {
        return Ok(());
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::file(dir, e))?;
    let text = format!(
        "{{\"facemorph\": \"{}\", \"kind\": \"{kind}\"}}\n",
        env!("CARGO_PKG_VERSION")
    );
    write_in(dir, FOLDER_MARKER, |tmp| {
        std::fs::write(tmp, text).map_err(|e| Error::file(tmp, e))
    })
}

/// Refuses a file of an output folder that is a symbolic link (see [`write_in`]).
pub fn not_a_link(path: &Path) -> Result<()> {
    if std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink()) {
        return Err(Error::file(
            path,
            "is a symbolic link inside the output folder: not followed, not replaced",
        ));
    }
    Ok(())
}

/// Write through a temporary file beside `path` and rename it into place, so a killed run never
/// leaves a half-written output under the real name. A symbolic link is followed on purpose (the
/// file it points to is replaced, the link stays); an existing path that is not a regular file — a
/// device such as `/dev/null`, a FIFO, a folder — is refused rather than replaced by the rename.
pub fn write_atomic(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let path = &resolve_links(path)?;
    if let Ok(m) = std::fs::metadata(path) {
        if !m.is_file() {
            return Err(Error::file(
                path,
                "exists and is not a regular file (a device, FIFO or folder): not replaced",
            ));
        }
    }
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| {
        let why = format!("cannot create its folder {}: {e}", dir.display());
        Error::file(path, std::io::Error::new(e.kind(), why))
    })?;
    let name = path
        .file_name()
        .ok_or_else(|| Error::file(path, "not a file name"))?;
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_string())
        .unwrap_or_default();
    // Keep the extension: writers pick the format from it.
    let tmp: PathBuf = dir.join(format!(
        ".{}.partial-{}.{ext}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let r = write(&tmp)
        .map_err(|e| e.renamed(&tmp, path))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| Error::file(path, e)));
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r
}

/// `path`, or the file its chain of symbolic links ends at (which need not exist yet).
fn resolve_links(path: &Path) -> Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let target = std::fs::read_link(&p).map_err(|e| Error::file(&p, e))?;
                p = match p.parent() {
                    Some(dir) if target.is_relative() => dir.join(target),
                    _ => target,
                };
            }
            _ => return Ok(p),
        }
    }
    Err(Error::file(path, "too many levels of symbolic links"))
}

/// The current time as RFC 3339 UTC (model files record when they were built).
pub fn now() -> String {
    // RFC 3339-ish UTC without pulling in a date crate.
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = (secs / 86400, secs % 86400);
    let (y, mo, d) = civil_from_days(days as i64);
    format!(
        "{y:04}-{mo:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// Howard Hinnant's days-to-civil conversion.
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719468;
    let era = z.div_euclid(146097);
    let doe = z.rem_euclid(146097);
    let yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn put(path: &Path, text: &str) -> Result<()> {
        write_atomic(path, |tmp| {
            std::fs::write(tmp, text).map_err(|e| Error::file(tmp, e))
        })
    }

    #[test]
    fn special_files_are_refused_and_links_followed() {
        use std::os::unix::fs::FileTypeExt;
        let d = tempfile::tempdir().unwrap();
        // A device: refused, and it stays a device.
        let e = put(Path::new("/dev/null"), "x").unwrap_err();
        assert!(e.to_string().contains("not a regular file"), "{e}");
        assert!(std::fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device());
        // A FIFO.
        let fifo = d.path().join("pipe.json");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        assert!(put(&fifo, "x").is_err());
        assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
        // A folder.
        assert!(put(d.path(), "x").is_err());
        // A symlink: the file it points at gets the content, the link stays a link.
        let real = d.path().join("real.txt");
        std::fs::write(&real, "old").unwrap();
        let link = d.path().join("link.txt");
        std::os::unix::fs::symlink("real.txt", &link).unwrap();
        put(&link, "new").unwrap();
        assert_eq!(std::fs::read_to_string(&real).unwrap(), "new");
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        // Nothing temporary is left behind, also after a failed write, whose error names the
        // real file, not the temporary one.
        let _ = write_atomic(&d.path().join("f.txt"), |_| Err(Error::msg("no")));
        let f = d.path().join("g.txt");
        let e = write_atomic(&f, |tmp| Err(Error::file(tmp, "bad"))).unwrap_err();
        assert_eq!(e.to_string(), format!("{}: bad", f.display()));
        let left: Vec<_> = std::fs::read_dir(d.path())
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".partial"))
            .collect();
        assert!(left.is_empty(), "{left:?}");
    }
}
