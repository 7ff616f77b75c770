//! Batch registration: a run killed mid-way and resumed gives every output, identical to an
//! uninterrupted run; a corrupt target is reported and skipped; shards split the targets.

mod common;

use facemorph::landmarks::{self, Landmark};
use facemorph::mesh::TriangleMesh;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

fn facemorph() -> Command {
    Command::new(env!("CARGO_BIN_EXE_facemorph"))
}

const IDS: [usize; 6] = [0, 39, 1560, 1599, 820, 420];

/// A prior on a 40×40 grid and a folder of 8 targets drawn from it (plus one corrupt target).
fn setup(d: &Path) {
    let mesh = common::symmetric_grid(40, 80.0);
    mesh.write(&d.join("ref.ply")).unwrap();
    let lm = |m: &TriangleMesh| {
        IDS.iter()
            .map(|&v| Landmark {
                id: format!("v{v}"),
                point: m.positions[v],
                noise: None,
            })
            .collect::<Vec<_>>()
    };
    landmarks::write(&d.join("ref.json"), &lm(&mesh)).unwrap();
    let cfg = format!("{}/assets/gaussian-prior.toml", env!("CARGO_MANIFEST_DIR"));
    let p = |f: &str| d.join(f).display().to_string();
    let st = facemorph()
        .args([
            "prior",
            "--reference",
            &p("ref.ply"),
            "--config",
            &cfg,
            "--rank",
            "60",
            "-o",
            &p("prior.h5"),
        ])
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let st = facemorph()
        .args([
            "sample",
            &p("prior.h5"),
            "-n",
            "8",
            "--seed",
            "2",
            "-o",
            &p("samples"),
        ])
        .output()
        .unwrap();
    assert!(st.status.success());
    std::fs::create_dir_all(d.join("targets")).unwrap();
    for i in 0..8 {
        let m = TriangleMesh::read(&d.join(format!("samples/sample-{i:03}.ply"))).unwrap();
        let m = m.transformed(|q| [q[0] + i as f64, q[1] - 2.0, q[2] + 0.5 * i as f64]);
        m.write(&d.join(format!("targets/t{i}.ply"))).unwrap();
        landmarks::write(&d.join(format!("targets/t{i}.json")), &lm(&m)).unwrap();
    }
    std::fs::write(d.join("targets/broken.ply"), b"ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty float x\nproperty float y\nproperty float z\nend_header\n\x01\x02").unwrap();
    landmarks::write(&d.join("targets/broken.json"), &lm(&mesh)).unwrap();
}

fn register_args(d: &Path, out: &str) -> Vec<String> {
    let p = |f: &str| d.join(f).display().to_string();
    [
        "register",
        "--prior",
        &p("prior.h5"),
        "--reference-landmarks",
        &p("ref.json"),
        "--targets",
        &p("targets"),
        "-o",
        &p(out),
        "--no-pictures",
        "--hole-distance",
        "0",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

fn outputs(dir: &Path, name: &str) -> Vec<Vec<u8>> {
    ["registered.ply", "distances.csv", "coefficients.json"]
        .iter()
        .map(|f| std::fs::read(dir.join(name).join(f)).unwrap_or_default())
        .collect()
}

#[test]
fn killed_run_resumes_to_identical_outputs_and_skips_corrupt_targets() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    setup(d);
    let names: Vec<String> = (0..8).map(|i| format!("t{i}")).collect();

    let full = facemorph().args(register_args(d, "full")).output().unwrap();
    // One target is broken: the batch finishes the others, then says so and exits non-zero.
    let err = String::from_utf8_lossy(&full.stderr);
    assert!(!full.status.success(), "{err}");
    assert!(
        err.contains("broken: failed: ") && err.contains("broken.ply"),
        "{err}"
    );
    assert!(err.contains("1 of 9 targets failed"), "{err}");
    let broken: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("full/broken/report.json")).unwrap())
            .unwrap();
    assert_eq!(broken["status"], "failed");
    assert!(
        broken["error"].as_str().unwrap().contains("broken.ply"),
        "{broken}"
    );
    assert!(String::from_utf8_lossy(&full.stdout).contains("8 registered, 1 failed"));

    // Start again, kill it once the first target is done.
    let mut child = facemorph()
        .args(register_args(d, "resumed"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !d.join("resumed/t0/report.json").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "first target never finished"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let done_at_kill = names
        .iter()
        .filter(|n| d.join("resumed").join(n).join("report.json").exists())
        .count();
    assert!(
        done_at_kill < names.len(),
        "the run finished before it could be killed; the test needs slower targets"
    );
    for n in &names {
        let dir = d.join("resumed").join(n);
        assert!(
            !dir.exists() || dir.join("report.json").exists(),
            "{n}: an incomplete output folder under the real name"
        );
    }

    let mut args = register_args(d, "resumed");
    args.push("--resume".into());
    let resumed = facemorph().args(args).output().unwrap();
    assert!(
        !resumed.status.success(),
        "the broken target still fails: {}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    let out = String::from_utf8_lossy(&resumed.stdout);
    assert!(out.contains("(kept)"));
    // Kept results count as registered, not as failures.
    assert!(out.contains("8 registered, 1 failed"), "{out}");
    for n in &names {
        let a = outputs(&d.join("full"), n);
        assert!(
            a.iter().all(|f| !f.is_empty()),
            "{n}: missing outputs in the full run"
        );
        assert_eq!(
            a,
            outputs(&d.join("resumed"), n),
            "{n}: resumed output differs from the uninterrupted run"
        );
    }
    let leftovers: Vec<_> = std::fs::read_dir(d.join("resumed"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".partial"))
        .collect();
    assert!(leftovers.is_empty(), "partial folders left behind");
}

#[test]
fn shards_split_the_targets_without_overlap() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    setup(d);
    let mut seen = Vec::new();
    for i in 0..3 {
        let out = format!("shard{i}");
        let mut args = register_args(d, &out);
        args.extend([
            "--shard".to_string(),
            format!("{i}/3"),
            "--iterations".into(),
            "2".into(),
        ]);
        let o = facemorph().args(args).output().unwrap();
        // Only the shard holding the broken target fails.
        let has_broken = std::fs::read_dir(d.join(&out))
            .unwrap()
            .any(|e| e.unwrap().file_name() == "broken");
        assert_eq!(
            o.status.success(),
            !has_broken,
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        for e in std::fs::read_dir(d.join(&out)).unwrap() {
            seen.push(e.unwrap().file_name().to_string_lossy().to_string());
        }
    }
    seen.sort();
    let mut want: Vec<String> = (0..8)
        .map(|i| format!("t{i}"))
        .chain(["broken".to_string()])
        .collect();
    want.sort();
    assert_eq!(seen, want);
    let bad = facemorph()
        .args(register_args(d, "x"))
        .args(["--shard", "3/3"])
        .output()
        .unwrap();
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("--shard"));
}
