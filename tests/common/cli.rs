//! Running the `facemorph` binary in tests that check refusals: no panic, a non-zero exit, one
//! last `error:` line naming the culprit, and the outputs left as they were.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The binary on the CPU twins.
pub fn facemorph() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_facemorph"));
    c.env("FACEMORPH_BACKEND", "cpu");
    c
}

pub fn run(args: &[&str]) -> Output {
    facemorph().args(args).output().expect("run facemorph")
}

pub fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).to_string()
}

pub fn s(p: &Path) -> String {
    p.display().to_string()
}

pub fn config(name: &str) -> String {
    format!("{}/assets/{name}", env!("CARGO_MANIFEST_DIR"))
}

pub fn put(d: &Path, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let p = d.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// What is at `p`, to compare before and after a refused run.
pub fn state(p: &Path) -> String {
    use std::os::unix::fs::FileTypeExt;
    match std::fs::symlink_metadata(p) {
        Err(_) => "absent".into(),
        Ok(m) if m.file_type().is_fifo() => "fifo".into(),
        Ok(m) if m.file_type().is_char_device() => "char device".into(),
        Ok(m) if m.is_dir() => {
            let mut names: Vec<String> = std::fs::read_dir(p)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
                .collect();
            names.sort();
            format!("folder {names:?}")
        }
        Ok(_) => format!("file {:?}", std::fs::read(p).unwrap()),
    }
}

/// Runs a case that must be refused: no panic, a non-zero exit (`code` where given), a last
/// stderr line `error: …` that mentions every needle, and `outputs` as they were. Returns the line.
#[track_caller]
pub fn refused_with(
    cmd: &mut Command,
    args: &[&str],
    code: Option<i32>,
    needles: &[&str],
    outputs: &[&Path],
) -> String {
    let before: Vec<String> = outputs.iter().map(|p| state(p)).collect();
    let o = cmd.args(args).output().expect("run facemorph");
    let err = text(&o.stderr);
    assert!(
        !err.contains("panicked") && o.status.code() != Some(101),
        "{args:?} panicked: {err}"
    );
    assert!(
        !o.status.success(),
        "{args:?} should fail: {err}{}",
        text(&o.stdout)
    );
    if let Some(c) = code {
        assert_eq!(o.status.code(), Some(c), "{args:?}: {err}");
    }
    let last = err
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or_else(|| panic!("{args:?}: nothing on stderr"));
    assert!(
        last.starts_with("error: "),
        "{args:?}: last line {last:?} of {err}"
    );
    for n in needles {
        assert!(
            last.contains(n),
            "{args:?}: {last:?} does not mention {n:?}"
        );
    }
    assert!(!last.contains(".partial"), "{args:?}: {last}");
    for (p, b) in outputs.iter().zip(&before) {
        assert_eq!(&state(p), b, "{args:?} changed {}", p.display());
    }
    last.to_string()
}

#[track_caller]
pub fn refused(args: &[&str], code: Option<i32>, needles: &[&str], outputs: &[&Path]) -> String {
    refused_with(&mut facemorph(), args, code, needles, outputs)
}

/// The vertices of `super::symmetric_grid(8, …)` that carry the small prior's landmarks.
pub const GRID_LANDMARKS: [usize; 6] = [0, 7, 56, 63, 27, 36];

/// Landmarks `v{vertex}` at `points`, one per [`GRID_LANDMARKS`] entry.
pub fn landmarks_at(points: &[[f64; 3]]) -> Vec<facemorph::landmarks::Landmark> {
    GRID_LANDMARKS
        .iter()
        .zip(points)
        .map(|(&v, &point)| facemorph::landmarks::Landmark {
            id: format!("v{v}"),
            point,
            noise: None,
        })
        .collect()
}

/// The landmarks on `m`'s [`GRID_LANDMARKS`] vertices.
pub fn grid_landmarks(m: &facemorph::mesh::TriangleMesh) -> Vec<facemorph::landmarks::Landmark> {
    landmarks_at(&GRID_LANDMARKS.map(|v| m.positions[v]))
}

/// A small prior in `d`, made as a user makes one: `ref.ply` (8×8 grid, 170 mm), `ref.json`
/// ([`grid_landmarks`]) and `prior.h5` (the Gaussian prior, rank 8, by `facemorph prior`).
pub fn grid_prior(d: &Path) -> facemorph::mesh::TriangleMesh {
    std::fs::create_dir_all(d).unwrap();
    let mesh = super::symmetric_grid(8, 60.0);
    mesh.write(&d.join("ref.ply")).unwrap();
    facemorph::landmarks::write(&d.join("ref.json"), &grid_landmarks(&mesh)).unwrap();
    let o = run(&[
        "prior",
        "--reference",
        &s(&d.join("ref.ply")),
        "--config",
        &config("gaussian-prior.toml"),
        "--rank",
        "8",
        "-o",
        &s(&d.join("prior.h5")),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    mesh
}
