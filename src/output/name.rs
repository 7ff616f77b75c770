//! Result folder names from input file stems. A batch puts each input's result in
//! `OUT/<stem>/`; a stem such as `..` (the stem of `...obj`), `.` or one with a separator would
//! put it outside OUT or on top of OUT itself, and a hidden one collides with the temporary
//! folders results are written in. Such stems are mapped to a plain name, and the caller says so.

use crate::error::{Error, Result};
use std::collections::BTreeMap;
use std::ffi::OsStr;
use std::path::Path;

/// Whether `s` names one entry inside a folder and nothing else: not empty, not hidden (which
/// also rules out `.` and `..`), no separator or control character.
pub fn is_plain(s: &str) -> bool {
    !s.is_empty()
        && !s.starts_with('.')
        && !s.chars().any(|c| c == '/' || c == '\\' || c.is_control())
}

/// The folder name for an input of stem `stem`, and whether it had to be mapped: a plain stem
/// is kept; any other gets a leading `_` with separators and control characters (and bytes
/// that are not UTF-8) as `_`, so `..` becomes `_..`.
pub fn result_name(stem: &OsStr) -> (String, bool) {
    if let Some(s) = stem.to_str().filter(|s| is_plain(s)) {
        return (s.to_string(), false);
    }
    let safe: String = stem
        .to_string_lossy()
        .chars()
        .map(|c| match c {
            '/' | '\\' | '\u{fffd}' => '_',
            c if c.is_control() => '_',
            c => c,
        })
        .collect();
    (format!("_{safe}"), true)
}

/// Refuses two inputs whose results would land in the same folder, naming both files.
pub fn check_unique<'a>(names: impl IntoIterator<Item = (&'a str, &'a Path)>) -> Result<()> {
    let mut seen: BTreeMap<&str, &Path> = BTreeMap::new();
    for (name, input) in names {
        if let Some(first) = seen.insert(name, input) {
            return Err(Error::file(
                input,
                format!(
                    "its result folder '{name}' is also that of {}: rename one of them",
                    first.display()
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn stems_that_leave_the_output_folder_are_mapped() {
        let stem = |f: &str| Path::new(f).file_stem().unwrap().to_os_string();
        assert_eq!(result_name(&stem("face01.obj")), ("face01".into(), false));
        assert_eq!(result_name(&stem("...obj")), ("_..".into(), true));
        assert_eq!(result_name(&stem("..obj")), ("_.".into(), true));
        assert_eq!(result_name(&stem(".hidden.png")), ("_.hidden".into(), true));
        assert_eq!(result_name(OsStr::new("")), ("_".into(), true));
        assert_eq!(result_name(OsStr::new("a\\b")), ("_a_b".into(), true));
        assert_eq!(
            result_name(OsStr::new("tab\there")),
            ("_tab_here".into(), true)
        );
        use std::os::unix::ffi::OsStrExt;
        let (n, mapped) = result_name(OsStr::from_bytes(b"bad\xffname"));
        assert!(mapped && is_plain(&n), "{n}");
        for s in ["_..", "_.", "_", "face 01", "ä"] {
            assert!(is_plain(s), "{s}");
        }
        for s in ["", ".", "..", ".x", "a/b", "a\\b", "a\nb"] {
            assert!(!is_plain(s), "{s:?}");
        }
    }

    #[test]
    fn two_inputs_with_one_result_folder_are_refused() {
        let (a, b) = (Path::new("t/...obj"), Path::new("t/_...ply"));
        assert!(check_unique([("x", a), ("y", b)]).is_ok());
        let e = check_unique([("_..", a), ("_..", b)])
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("t/_...ply: ") && e.contains("t/...obj"),
            "{e}"
        );
    }
}
