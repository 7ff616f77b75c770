//! Result folders (a fit, a registration): facemorph replaces or deletes only folders it wrote.
//!
//! A result is written in a fresh hidden folder `.NAME.partial-PID` beside its place and renamed
//! into place once complete, with a marker file, [`MARKER`], written last: the recipe (every
//! input file by its SHA-256 and every setting that shapes the result) and the size and SHA-256
//! of every file. A folder is replaced only when it carries a marker (or is empty); `--resume`
//! keeps a result only when its marker's recipe is the one asked for now and every file is as
//! the marker says, so a truncated picture or a result of another `--seed` is made again.

use super::guard::real_path;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The marker file of a result folder.
pub const MARKER: &str = "facemorph-result.json";

/// What makes a result: its kind, its input files (by contents) and its settings.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Recipe {
    kind: String,
    settings: BTreeMap<String, String>,
}

impl Recipe {
    pub fn new(kind: &str) -> Self {
        Recipe {
            kind: kind.into(),
            settings: BTreeMap::new(),
        }
    }

    pub fn set(&mut self, key: &str, value: impl std::fmt::Display) {
        self.settings.insert(key.into(), value.to_string());
    }

    /// An input file by its contents, so a changed file makes its results stale and a moved
    /// one does not.
    pub fn file(&mut self, key: &str, path: &Path) -> Result<()> {
        let (_, sha) = sha256_file(path)?;
        self.set(key, format!("sha256:{sha}"));
        Ok(())
    }

    /// Every field of a clap options struct as `--field-name`, except those in `skip` (the ones
    /// that choose what to run rather than how: inputs, outputs, `--resume`, `--shard`).
    pub fn options(&mut self, options: &impl Serialize, skip: &[&str]) {
        let serde_json::Value::Object(map) =
            serde_json::to_value(options).expect("options serialise")
        else {
            unreachable!("options are a struct");
        };
        for (k, v) in map {
            if skip.contains(&k.as_str()) {
                continue;
            }
            let v = match v {
                serde_json::Value::String(s) => s,
                v => v.to_string(),
            };
            self.set(&format!("--{}", k.replace('_', "-")), v);
        }
    }
}

#[derive(Serialize, Deserialize)]
struct Marker {
    facemorph: String,
    kind: String,
    settings: BTreeMap<String, String>,
    files: BTreeMap<String, Sum>,
}

#[derive(Serialize, Deserialize, PartialEq, Debug)]
struct Sum {
    bytes: u64,
    sha256: String,
}

/// A file's size and SHA-256 (hex), streamed.
pub fn sha256_file(path: &Path) -> Result<(u64, String)> {
    let mut f = std::fs::File::open(path).map_err(|e| Error::file(path, e))?;
    let mut h = Sha256::new();
    let bytes = std::io::copy(&mut f, &mut h).map_err(|e| Error::file(path, e))?;
    let hex: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    Ok((bytes, hex))
}

/// `dest` with its folder's links resolved (`.` and `..` too) but not its own last component,
/// so a link planted as the result folder is seen as one.
fn place(dest: &Path) -> Result<(PathBuf, PathBuf, String)> {
    let dest = match (dest.parent(), dest.file_name()) {
        (Some(p), Some(n)) => {
            let p = if p.as_os_str().is_empty() {
                Path::new(".")
            } else {
                p
            };
            real_path(p)?.join(n)
        }
        _ => real_path(dest)?,
    };
    match (dest.parent(), dest.file_name()) {
        (Some(p), Some(n)) => Ok((
            dest.clone(),
            p.to_path_buf(),
            n.to_string_lossy().to_string(),
        )),
        _ => Err(Error::file(&dest, "is not a folder that can hold a result")),
    }
}

fn read_marker(dir: &Path) -> std::result::Result<Marker, String> {
    let p = dir.join(MARKER);
    match std::fs::symlink_metadata(&p) {
        Ok(m) if m.is_file() => {}
        Ok(_) => return Err(format!("{}: not a regular file", p.display())),
        Err(_) => return Err(format!("no {MARKER} (not written by this facemorph)")),
    }
    let text = std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))
}

/// Whether `dest` may be replaced by a new result: absent, an empty folder, or a folder that
/// carries a result marker. A link, a file or a folder of someone else's is refused.
pub fn check_replaceable(dest: &Path) -> Result<()> {
    let (dest, _, _) = place(dest)?;
    let Ok(m) = std::fs::symlink_metadata(&dest) else {
        return Ok(());
    };
    if m.file_type().is_symlink() {
        return Err(Error::file(
            &dest,
            "is a symbolic link: not followed, not replaced by a result folder",
        ));
    }
    if !m.is_dir() {
        return Err(Error::file(
            &dest,
            "exists and is a file, not a folder: not replaced",
        ));
    }
    let empty = std::fs::read_dir(&dest)
        .map_err(|e| Error::file(&dest, e))?
        .next()
        .is_none();
    if empty || read_marker(&dest).is_ok() {
        return Ok(());
    }
    Err(Error::file(
        &dest,
        format!(
            "exists and is not a facemorph result (no {MARKER}): not replaced; move it away or pick another output"
        ),
    ))
}

/// Writes a result: `fill` puts its files into a fresh folder, the marker is added, and the
/// folder is renamed to `dest` (an earlier result there, checked by [`check_replaceable`], is
/// swapped out and then removed). On an error nothing of the new result is left.
pub fn publish(dest: &Path, recipe: &Recipe, fill: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    check_replaceable(dest)?;
    let (dest, parent, name) = place(dest)?;
    if parent.exists() && !parent.is_dir() {
        return Err(Error::file(
            &parent,
            "exists and is a file, not a folder: cannot hold results",
        ));
    }
    std::fs::create_dir_all(&parent).map_err(|e| Error::file(&parent, e))?;
    remove_stale_partials(&parent, Some(&name));
    let pid = std::process::id();
    let tmp = parent.join(format!(".{name}.partial-{pid}"));
    if tmp.exists() {
        // This process's own leftover from a failed attempt.
        std::fs::remove_dir_all(&tmp).map_err(|e| Error::file(&tmp, e))?;
    }
    std::fs::create_dir(&tmp).map_err(|e| Error::file(&tmp, e))?;
    // A temporary folder is no name to show a user: errors name the result's place.
    let r = fill(&tmp)
        .and_then(|()| write_marker(&tmp, recipe))
        .map_err(|e| e.renamed(&tmp, &dest))
        .and_then(|()| swap_in(&tmp, &dest, &parent, &name));
    if r.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    r
}

fn write_marker(dir: &Path, recipe: &Recipe) -> Result<()> {
    let mut files = BTreeMap::new();
    for e in std::fs::read_dir(dir).map_err(|e| Error::file(dir, e))? {
        let e = e.map_err(|e| Error::file(dir, e))?;
        let p = e.path();
        if !e.file_type().map_err(|e| Error::file(&p, e))?.is_file() {
            return Err(Error::file(&p, "a result holds only plain files"));
        }
        let (bytes, sha256) = sha256_file(&p)?;
        files.insert(
            e.file_name().to_string_lossy().to_string(),
            Sum { bytes, sha256 },
        );
    }
    let m = Marker {
        facemorph: env!("CARGO_PKG_VERSION").into(),
        kind: recipe.kind.clone(),
        settings: recipe.settings.clone(),
        files,
    };
    let p = dir.join(MARKER);
    let text = serde_json::to_string_pretty(&m).expect("plain data serialises");
    std::fs::write(&p, text).map_err(|e| Error::file(&p, e))
}

fn swap_in(tmp: &Path, dest: &Path, parent: &Path, name: &str) -> Result<()> {
    if std::fs::symlink_metadata(dest).is_err() {
        return std::fs::rename(tmp, dest).map_err(|e| Error::file(dest, e));
    }
    check_replaceable(dest)?;
    let old = parent.join(format!(".{name}.old-{}", std::process::id()));
    std::fs::rename(dest, &old).map_err(|e| Error::file(dest, e))?;
    if let Err(e) = std::fs::rename(tmp, dest) {
        let _ = std::fs::rename(&old, dest);
        return Err(Error::file(dest, e));
    }
    std::fs::remove_dir_all(&old).map_err(|e| Error::file(&old, e))
}

/// Whether `dest` holds a complete result of `recipe`; Err says why not (for the warning
/// before it is made again): no marker, another kind or recipe (naming the settings that
/// differ), a file missing, replaced, truncated or changed.
pub fn check_current(dest: &Path, recipe: &Recipe) -> std::result::Result<(), String> {
    match std::fs::symlink_metadata(dest) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => return Err("not a folder".into()),
        Err(e) => return Err(e.to_string()),
    }
    let m = read_marker(dest)?;
    if m.kind != recipe.kind {
        return Err(format!("it is a {} result, not a {}", m.kind, recipe.kind));
    }
    let mut diffs = Vec::new();
    let keys: std::collections::BTreeSet<&String> =
        m.settings.keys().chain(recipe.settings.keys()).collect();
    for k in keys {
        match (m.settings.get(k), recipe.settings.get(k)) {
            (Some(a), Some(b)) if a == b => {}
            (Some(a), Some(b)) if a.starts_with("sha256:") && b.starts_with("sha256:") => {
                diffs.push(format!("{k} is not the file it was made from"))
            }
            (Some(a), Some(b)) => diffs.push(format!("made with {k} {a}, now {b}")),
            (Some(_), None) => diffs.push(format!("made with {k}, which is no longer given")),
            (None, Some(_)) => diffs.push(format!("made without {k}")),
            (None, None) => {}
        }
    }
    if !diffs.is_empty() {
        return Err(diffs.join("; "));
    }
    for (f, sum) in &m.files {
        let p = dest.join(f);
        match std::fs::symlink_metadata(&p) {
            Ok(md) if md.is_file() => {}
            Ok(_) => return Err(format!("{}: not a regular file", p.display())),
            Err(_) => return Err(format!("{}: missing", p.display())),
        }
        let got = sha256_file(&p).map_err(|e| e.to_string())?;
        if got.0 != sum.bytes {
            return Err(format!(
                "{}: {} bytes, it was written with {}",
                p.display(),
                got.0,
                sum.bytes
            ));
        }
        if got.1 != sum.sha256 {
            return Err(format!("{}: changed since it was written", p.display()));
        }
    }
    Ok(())
}

/// `(name, pid)` of a temporary entry of a killed run: `.NAME.partial-PID` (a result folder),
/// `.NAME.old-PID` (a result being replaced) or `.NAME.partial-PID.EXT` (an atomic file).
fn temporary(entry: &str) -> Option<(&str, u32, bool)> {
    let rest = entry.strip_prefix('.')?;
    for (tag, old) in [(".partial-", false), (".old-", true)] {
        if let Some(i) = rest.rfind(tag) {
            let (name, tail) = (&rest[..i], &rest[i + tag.len()..]);
            let digits = tail.split('.').next().unwrap_or_default();
            if let Ok(pid) = digits.parse::<u32>() {
                if !digits.is_empty() && digits.chars().all(|c| c.is_ascii_digit()) {
                    return Some((name, pid, old));
                }
            }
        }
    }
    None
}

fn alive(pid: u32) -> bool {
    if pid == std::process::id() {
        return true;
    }
    let Ok(p) = libc::pid_t::try_from(pid) else {
        return false;
    };
    // SAFETY: signal 0 only asks whether the process exists.
    let r = unsafe { libc::kill(p, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

/// Removes the temporary entries that killed runs left in `dir` (of result `name` only, or of
/// any): those of processes no longer running, and only entries named as facemorph names them.
/// A result caught between its two renames (`.NAME.old-PID` with no `NAME`) is put back.
pub fn remove_stale_partials(dir: &Path, name: Option<&str>) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for e in entries.flatten() {
        let file = e.file_name().to_string_lossy().to_string();
        let Some((n, pid, old)) = temporary(&file) else {
            continue;
        };
        if name.is_some_and(|want| want != n) || alive(pid) {
            continue;
        }
        let p = e.path();
        let Ok(ft) = e.file_type() else { continue };
        if old
            && ft.is_dir()
            && std::fs::symlink_metadata(dir.join(n)).is_err()
            && std::fs::rename(&p, dir.join(n)).is_ok()
        {
            continue;
        }
        let r = if ft.is_dir() {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
        removed += usize::from(r.is_ok());
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    fn put(dir: &Path, files: &[(&str, &str)]) -> Result<()> {
        for (f, text) in files {
            std::fs::write(dir.join(f), text).map_err(|e| Error::file(dir, e))?;
        }
        Ok(())
    }

    fn recipe(seed: u64) -> Recipe {
        let mut r = Recipe::new("test");
        r.set("--seed", seed);
        r
    }

    #[test]
    fn results_replace_only_results_and_resume_checks_recipe_and_files() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("out");
        publish(&out, &recipe(1), |t| {
            put(t, &[("a.txt", "one"), ("b.txt", "two")])
        })
        .unwrap();
        assert!(check_current(&out, &recipe(1)).is_ok());
        let why = check_current(&out, &recipe(2)).unwrap_err();
        assert_eq!(why, "made with --seed 1, now 2");
        // A truncated or changed file, a missing one.
        std::fs::write(out.join("a.txt"), "on").unwrap();
        assert!(check_current(&out, &recipe(1))
            .unwrap_err()
            .contains("2 bytes"));
        std::fs::write(out.join("a.txt"), "ONE").unwrap();
        assert!(check_current(&out, &recipe(1))
            .unwrap_err()
            .contains("changed"));
        std::fs::write(out.join("a.txt"), "one").unwrap();
        std::fs::remove_file(out.join("b.txt")).unwrap();
        assert!(check_current(&out, &recipe(1))
            .unwrap_err()
            .contains("missing"));
        // Replaced by a new result: the old files are gone with it.
        publish(&out, &recipe(2), |t| put(t, &[("c.txt", "three")])).unwrap();
        assert!(check_current(&out, &recipe(2)).is_ok());
        assert!(!out.join("a.txt").exists());
        // A folder of the user's, a file, a link: refused, untouched.
        let mine = d.path().join("mine");
        std::fs::create_dir(&mine).unwrap();
        std::fs::write(mine.join("thesis.txt"), "years").unwrap();
        let e = publish(&mine, &recipe(1), |t| put(t, &[("a.txt", "x")])).unwrap_err();
        assert!(e.to_string().contains("not a facemorph result"), "{e}");
        assert_eq!(
            std::fs::read_to_string(mine.join("thesis.txt")).unwrap(),
            "years"
        );
        let file = d.path().join("file");
        std::fs::write(&file, "f").unwrap();
        assert!(publish(&file, &recipe(1), |_| Ok(())).is_err());
        let link = d.path().join("link");
        std::os::unix::fs::symlink(&out, &link).unwrap();
        let e = publish(&link, &recipe(1), |_| Ok(())).unwrap_err();
        assert!(e.to_string().contains("symbolic link"), "{e}");
        assert!(check_current(&out, &recipe(2)).is_ok());
        // An empty folder is taken; a failed fill leaves nothing.
        let empty = d.path().join("empty");
        std::fs::create_dir(&empty).unwrap();
        publish(&empty, &recipe(1), |t| put(t, &[("a.txt", "x")])).unwrap();
        let x = d.path().join("x");
        let e = publish(&x, &recipe(1), |t| {
            Err(Error::file(&t.join("fit.json"), "bad"))
        });
        let x = real_path(&x).unwrap();
        assert_eq!(
            e.unwrap_err().to_string(),
            format!("{}: bad", x.join("fit.json").display())
        );
        assert!(!x.exists());
        let names: Vec<String> = std::fs::read_dir(d.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .collect();
        assert!(names.iter().all(|n| !n.starts_with('.')), "{names:?}");
    }

    #[test]
    fn only_dead_processes_temporaries_are_removed() {
        let d = tempfile::tempdir().unwrap();
        // PIDs above the kernel's limit (4194304) belong to no process.
        let dead = 4_194_999;
        let me = std::process::id();
        for n in [
            format!(".a.partial-{dead}"),
            format!(".b.partial-{me}"),
            format!(".c.old-{dead}"),
            ".d.partial".to_string(),
            format!("e.partial-{dead}"),
        ] {
            std::fs::create_dir(d.path().join(n)).unwrap();
        }
        std::fs::write(d.path().join(format!(".f.ply.partial-{dead}.ply")), "x").unwrap();
        std::fs::write(d.path().join("notes.txt"), "mine").unwrap();
        assert_eq!(remove_stale_partials(d.path(), Some("zzz")), 0);
        assert_eq!(remove_stale_partials(d.path(), None), 2);
        let mut left: Vec<String> = std::fs::read_dir(d.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .collect();
        left.sort();
        // The interrupted swap's old result is put back as `c`.
        let want = [format!(".b.partial-{me}"), ".d.partial".into(), "c".into()];
        let mut want = want.to_vec();
        want.extend(["e.partial-4194999".into(), "notes.txt".into()]);
        want.sort();
        assert_eq!(left, want);
    }
}
