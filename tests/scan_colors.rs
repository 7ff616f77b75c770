//! Colours of scans on registrations (issue 11): a textured OBJ and a vertex-coloured PLY read
//! along the registered normals, holes and far surfaces missing, `build-model --color scans` end
//! to end, and bad textures. Every file is written here, in a temporary folder.

use facemorph::mesh::texture::TexturedMesh;
use facemorph::mesh::{grid_triangles, TriangleMesh};
use facemorph::model::build::{build, ColorPart, Options, Quiet};
use facemorph::model::color::{registration_colors, ColorKind, ColoredScan};
use facemorph::model::ColorSource;
use std::path::{Path, PathBuf};

/// The scan's size (mm): a 40 × 40 plane at z = 0.
const SIZE: f64 = 40.0;

/// The texture's colour at (u, v): linear in u and v, and a sine across u that bilinear
/// interpolation only approximates.
fn f(u: f64, v: f64) -> [f64; 3] {
    [
        0.1 + 0.8 * u,
        0.9 - 0.7 * v,
        0.5 + 0.3 * (2.0 * std::f64::consts::PI * u).sin(),
    ]
}

/// The hole in the scans: no surface over 15 < x, y < 25.
fn in_hole(x: f64, y: f64) -> bool {
    (15.0..25.0).contains(&x) && (15.0..25.0).contains(&y)
}

/// A plane scan as an OBJ of quads over a 1 mm grid, with texture coordinates (x, y) / SIZE
/// listed in reverse order (so that a face's vt indices differ from its v indices), a material
/// library and a 256² PNG of `f`. Quads over the hole are left out.
fn write_textured_plane(dir: &Path) -> PathBuf {
    let n = SIZE as usize + 1;
    let mut obj = String::from("# a textured plane\nmtllib plane.mtl\n");
    for k in 0..n * n {
        obj += &format!("v {} {} 0\n", k % n, k / n);
    }
    for k in (0..n * n).rev() {
        obj += &format!("vt {} {}\n", (k % n) as f64 / SIZE, (k / n) as f64 / SIZE);
    }
    obj += "usemtl skin\n";
    let vt = |k: usize| n * n - k;
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            if in_hole(i as f64 + 0.5, j as f64 + 0.5) {
                continue;
            }
            let c = [
                j * n + i,
                j * n + i + 1,
                (j + 1) * n + i + 1,
                (j + 1) * n + i,
            ];
            obj += "f";
            for k in c {
                obj += &format!(" {}/{}", k + 1, vt(k));
            }
            obj += "\n";
        }
    }
    let path = dir.join("plane.obj");
    std::fs::write(&path, obj).unwrap();
    std::fs::write(
        dir.join("plane.mtl"),
        "newmtl skin\nKd 0.8 0.8 0.8\nmap_Kd plane texture.png\n",
    )
    .unwrap();
    let w = 256;
    let img = image::RgbImage::from_fn(w, w, |i, j| {
        // Row 0 is v = 1 (OBJ's convention); texel centres at half-integers.
        let (u, v) = (
            (i as f64 + 0.5) / w as f64,
            1.0 - (j as f64 + 0.5) / w as f64,
        );
        image::Rgb(f(u, v).map(|c| (c * 255.0).round() as u8))
    });
    img.save(dir.join("plane texture.png")).unwrap();
    path
}

/// A registration lying within 1.2 mm of the plane, in front and behind (a finer grid of 0.5 mm,
/// waving in z), except over x ≥ 36 mm, where it floats 3 mm above it.
fn registration() -> TriangleMesh {
    let n = 81;
    let h = SIZE / (n - 1) as f64;
    let positions = (0..n * n)
        .map(|k| {
            let (x, y) = ((k % n) as f64 * h, (k / n) as f64 * h);
            let z = if x >= 35.0 {
                3.0
            } else {
                1.2 * (x / 5.0).sin() * (y / 7.0).cos()
            };
            [x, y, z]
        })
        .collect();
    TriangleMesh::new(positions, grid_triangles(n)).unwrap()
}

/// Where the line along each vertex normal meets z = 0, and how far along it that is.
fn crossings(reg: &TriangleMesh) -> Vec<([f64; 2], f64)> {
    reg.positions
        .iter()
        .zip(reg.vertex_normals())
        .map(|(p, n)| {
            let t = -p[2] / n[2];
            ([p[0] + t * n[0], p[1] + t * n[1]], t.abs())
        })
        .collect()
}

/// Away from the plane's rim, the hole's rim and the ridge where the registration rises.
fn clearly(q: [f64; 2], pred: impl Fn(f64, f64) -> bool, margin: f64) -> bool {
    let offsets = [-margin, 0.0, margin];
    offsets
        .iter()
        .all(|&dx| offsets.iter().all(|&dy| pred(q[0] + dx, q[1] + dy)))
}

#[test]
fn a_textured_obj_gives_its_texture_along_the_normals_and_nothing_over_its_hole() {
    let dir = tempfile::tempdir().unwrap();
    let scan_path = write_textured_plane(dir.path());
    let scan = ColoredScan::read(&scan_path).unwrap();
    assert_eq!(scan.kind(), ColorKind::Texture);
    let reg = registration();
    let colors = registration_colors(&reg, &scan, 2.0);
    let on_plane = |x: f64, y: f64| (0.0..=SIZE).contains(&x) && (0.0..=SIZE).contains(&y);
    let (mut matched, mut holes, mut far, mut worst) = (0, 0, 0, 0.0f64);
    for ((i, c), (q, t)) in colors.iter().enumerate().zip(crossings(&reg)) {
        let x = reg.positions[i][0];
        if x >= 36.0 {
            // 3 mm above the scan: beyond the 2 mm search.
            assert!(c.is_none(), "vertex {i} at 3 mm found {c:?}");
            far += 1;
        } else if x < 33.0 && clearly(q, in_hole, 0.6) {
            assert!(c.is_none(), "vertex {i} over the hole found {c:?}");
            holes += 1;
        } else if x < 33.0 && clearly(q, |x, y| on_plane(x, y) && !in_hole(x, y), 0.6) {
            assert!(t < 2.0);
            let c = c.unwrap_or_else(|| panic!("vertex {i} (crossing {q:?}) found no colour"));
            let want = f(q[0] / SIZE, q[1] / SIZE);
            for a in 0..3 {
                worst = worst.max((c[a] as f64 - want[a]).abs());
            }
            matched += 1;
        }
    }
    // 8-bit rounding (0.002) and bilinear interpolation of the sine (< 1e-4).
    assert!(worst < 0.004, "largest colour error {worst}");
    assert!(
        matched > 4000 && holes > 200 && far > 300,
        "{matched} {holes} {far}"
    );
    // A longer search reaches the floating part.
    let wide = registration_colors(&reg, &scan, 4.0);
    let reached = (0..reg.positions.len())
        .filter(|&i| reg.positions[i][0] >= 36.0 && reg.positions[i][0] < 39.5)
        .filter(|&i| wide[i].is_some())
        .count();
    assert!(reached > 300, "{reached}");
}

/// The plane as a PLY with vertex colours `colour(x, y)` (8-bit), without the hole's triangles
/// when `hole`.
fn write_colored_plane(path: &Path, hole: bool, colour: impl Fn(f64, f64) -> [f32; 3]) {
    let n = SIZE as usize + 1;
    let positions: Vec<[f64; 3]> = (0..n * n)
        .map(|k| [(k % n) as f64, (k / n) as f64, 0.0])
        .collect();
    let triangles = grid_triangles(n)
        .into_iter()
        .filter(|t| {
            let c = t.map(|v| positions[v as usize]);
            let (x, y) = (
                (c[0][0] + c[1][0] + c[2][0]) / 3.0,
                (c[0][1] + c[1][1] + c[2][1]) / 3.0,
            );
            !(hole && in_hole(x, y))
        })
        .collect();
    let mut m = TriangleMesh::new(positions.clone(), triangles).unwrap();
    m.colors = Some(
        positions
            .iter()
            .map(|p| {
                let [r, g, b] = colour(p[0], p[1]);
                [r, g, b, 1.0]
            })
            .collect(),
    );
    m.write(path).unwrap();
}

#[test]
fn a_vertex_coloured_ply_gives_its_interpolated_colours() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("plane.ply");
    // Linear in x and y: barycentric interpolation reproduces it up to the 8-bit rounding of
    // the vertex colours.
    let g = |x: f64, y: f64| {
        [
            (0.2 + 0.6 * x / SIZE) as f32,
            (0.7 - 0.5 * y / SIZE) as f32,
            (0.3 + 0.2 * (x + y) / (2.0 * SIZE)) as f32,
        ]
    };
    write_colored_plane(&path, true, g);
    let scan = ColoredScan::read(&path).unwrap();
    assert_eq!(scan.kind(), ColorKind::VertexColors);
    let reg = registration();
    let colors = registration_colors(&reg, &scan, 2.0);
    let on_plane = |x: f64, y: f64| (0.0..=SIZE).contains(&x) && (0.0..=SIZE).contains(&y);
    let (mut matched, mut holes) = (0, 0);
    for ((i, c), (q, _)) in colors.iter().enumerate().zip(crossings(&reg)) {
        if reg.positions[i][0] >= 33.0 {
            continue;
        }
        if clearly(q, in_hole, 0.6) {
            assert!(c.is_none(), "vertex {i} over the hole found {c:?}");
            holes += 1;
        } else if clearly(q, |x, y| on_plane(x, y) && !in_hole(x, y), 0.6) {
            let c = c.unwrap();
            let want = g(q[0], q[1]);
            for a in 0..3 {
                assert!(
                    (c[a] - want[a]).abs() < 0.003,
                    "vertex {i}: {c:?} vs {want:?}"
                );
            }
            matched += 1;
        }
    }
    assert!(matched > 4000 && holes > 200, "{matched} {holes}");
    // A mesh with neither colours nor texture has nothing to give.
    let plain = dir.path().join("plain.ply");
    TriangleMesh::new(
        scan.surface().mesh.positions.clone(),
        scan.surface().mesh.triangles.clone(),
    )
    .unwrap()
    .write(&plain)
    .unwrap();
    let plain = ColoredScan::read(&plain).unwrap();
    assert_eq!(plain.kind(), ColorKind::None);
    assert!(registration_colors(&reg, &plain, 2.0)
        .iter()
        .all(Option::is_none));
}

/// A registration folder entry: `registered.ply` and a report naming its scan.
fn write_registration(regs: &Path, name: &str, mesh: &TriangleMesh, scan: Option<&Path>) {
    let d = regs.join(name);
    std::fs::create_dir_all(&d).unwrap();
    mesh.write(&d.join("registered.ply")).unwrap();
    let report = match scan {
        Some(s) => serde_json::json!({"name": name, "status": "ok", "mesh": s}),
        None => serde_json::json!({"name": name, "status": "ok"}),
    };
    std::fs::write(d.join("report.json"), report.to_string()).unwrap();
}

fn facemorph(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_facemorph"))
        .env("FACEMORPH_BACKEND", "cpu")
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn build_model_takes_the_colour_mean_from_the_scans() {
    let dir = tempfile::tempdir().unwrap();
    let regs = dir.path().join("registered");
    // Four people, each scan one 8-bit colour; person 2's scan has the hole. Their
    // registrations are the reference grid (2 mm) moved within 1 mm of the plane.
    let tones: [[u8; 3]; 4] = [
        [200, 150, 130],
        [120, 80, 70],
        [180, 140, 100],
        [90, 60, 50],
    ];
    let n = 21;
    let reference = TriangleMesh::new(
        (0..n * n)
            .map(|k| [(k % n) as f64 * 2.0, (k / n) as f64 * 2.0, 0.0])
            .collect(),
        grid_triangles(n),
    )
    .unwrap();
    let ref_path = dir.path().join("reference.ply");
    reference.write(&ref_path).unwrap();
    for (s, tone) in tones.iter().enumerate() {
        let scan = dir.path().join(format!("scan{s}.ply"));
        let c = tone.map(|v| v as f32 / 255.0);
        write_colored_plane(&scan, s == 2, |_, _| c);
        let mut reg = reference.clone();
        for p in &mut reg.positions {
            p[2] = 0.8 * ((p[0] + 3.0 * s as f64) / 6.0).sin() * (p[1] / 9.0).cos();
        }
        write_registration(&regs, &format!("person{s}"), &reg, Some(&scan));
    }
    // A fifth person scanned without colour, and a sixth without a report naming a scan.
    let bare = dir.path().join("bare.ply");
    TriangleMesh::new(
        (0..n * n)
            .map(|k| [(k % n) as f64 * 2.0, (k / n) as f64 * 2.0, 0.0])
            .collect(),
        grid_triangles(n),
    )
    .unwrap()
    .write(&bare)
    .unwrap();
    let mut reg = reference.clone();
    reg.positions.iter_mut().for_each(|p| p[2] = 0.3);
    write_registration(&regs, "person4", &reg, Some(&bare));
    reg.positions.iter_mut().for_each(|p| p[2] = -0.3);
    write_registration(&regs, "person5", &reg, None);

    let model = dir.path().join("model.h5");
    let out = facemorph(&[
        "build-model",
        "--registrations",
        regs.to_str().unwrap(),
        "--reference",
        ref_path.to_str().unwrap(),
        "--color",
        "scans",
        "-o",
        model.to_str().unwrap(),
    ]);
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{stderr}");
    assert!(stdout.contains("colours of 4 scans"), "{stdout}");
    assert!(
        stderr.contains("person4") && stderr.contains("neither vertex colours nor a texture"),
        "{stderr}"
    );
    assert!(stderr.contains("person5"), "{stderr}");
    let momo = facemorph::model::file::read_momo(&model).unwrap();
    assert_eq!(momo.color_source(), Some(ColorSource::Scans(4)));
    let mean = &momo.color.as_ref().unwrap().mean;
    let hole_vertices = reference
        .positions
        .iter()
        .filter(|p| p[0] > 15.5 && p[0] < 24.5 && p[1] > 15.5 && p[1] < 24.5)
        .count();
    assert!(hole_vertices > 10);
    for (i, p) in reference.positions.iter().enumerate() {
        let inside = |lo: f64, hi: f64| p[0] > lo && p[0] < hi && p[1] > lo && p[1] < hi;
        // Near the rims (of the plane, of the hole), a crossing may fall either side.
        let observing: Vec<usize> = if inside(15.5, 24.5) {
            vec![0, 1, 3]
        } else if inside(0.5, 39.5) && !inside(14.5, 25.5) {
            vec![0, 1, 2, 3]
        } else {
            continue;
        };
        for a in 0..3 {
            let want = observing
                .iter()
                .map(|&s| tones[s][a] as f64 / 255.0)
                .sum::<f64>()
                / observing.len() as f64;
            assert!(
                (mean[3 * i + a] - want).abs() < 1e-5,
                "vertex {i} {p:?} channel {a}: {} vs {want}",
                mean[3 * i + a]
            );
        }
    }
    let info = facemorph(&["info", model.to_str().unwrap()]);
    assert!(
        String::from_utf8_lossy(&info.stdout).contains("colours of 4 scans"),
        "{}",
        String::from_utf8_lossy(&info.stdout)
    );

    // The library call as the CLI makes it: auto takes the scans too; prior ignores them.
    let mut o = Options::new(regs.clone());
    o.reference = Some(ref_path.clone());
    let (auto, report) = build(&o, &Quiet).unwrap();
    assert_eq!(auto.color_source(), Some(ColorSource::Scans(4)));
    assert_eq!(report.color_scans.len(), 6);
    o.color = ColorPart::Prior;
    let (prior, report) = build(&o, &Quiet).unwrap();
    assert_eq!(prior.color_source(), Some(ColorSource::Prior));
    assert!(report.color_scans.is_empty());

    // Without coloured scans, auto falls back to the prior and says why; scans refuses.
    let plain = dir.path().join("plain");
    for s in 0..3 {
        let mut reg = reference.clone();
        reg.positions
            .iter_mut()
            .for_each(|p| p[2] = 0.2 * s as f64 * (p[0] / 7.0).sin());
        write_registration(&plain, &format!("p{s}"), &reg, Some(&bare));
    }
    let mut o = Options::new(plain.clone());
    let (fallback, report) = build(&o, &Quiet).unwrap();
    assert_eq!(fallback.color_source(), Some(ColorSource::Prior));
    assert_eq!(
        report.color_fallback.as_deref(),
        Some("no scan has colours")
    );
    o.color = ColorPart::Scans;
    let e = build(&o, &Quiet).unwrap_err().to_string();
    assert!(
        e.contains("--color scans") && e.contains("none of the 3"),
        "{e}"
    );
    let out = facemorph(&[
        "build-model",
        "--registrations",
        plain.to_str().unwrap(),
        "--color",
        "scans",
        "-o",
        dir.path().join("none.h5").to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    o.color_distance = f64::NAN;
    let e = build(&o, &Quiet).unwrap_err().to_string();
    assert!(e.starts_with("--color-distance"), "{e}");
}

#[test]
fn a_bad_texture_or_material_library_is_one_line_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let scan = write_textured_plane(dir.path());
    let texture = dir.path().join("plane texture.png");
    let regs = dir.path().join("registered");
    for s in 0..2 {
        let mut reg = registration();
        reg.positions
            .iter_mut()
            .for_each(|p| p[2] = 0.5 * s as f64 * (p[1] / 9.0).cos());
        write_registration(&regs, &format!("p{s}"), &reg, Some(&scan));
    }
    let run = || {
        let out = facemorph(&[
            "build-model",
            "--registrations",
            regs.to_str().unwrap(),
            "--color",
            "scans",
            "-o",
            dir.path().join("model.h5").to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr).to_string();
        assert_eq!(out.status.code(), Some(1), "{stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
        assert!(stderr.starts_with("error: "), "{stderr}");
        stderr
    };
    // A texture that is not an image.
    std::fs::write(&texture, b"\x89PNG\r\n\x1a\nnot really").unwrap();
    let e = run();
    assert!(
        e.contains("plane texture.png") && e.contains("decode"),
        "{e}"
    );
    // No texture at all.
    std::fs::remove_file(&texture).unwrap();
    let e = run();
    assert!(
        e.contains("plane texture.png") && e.contains("cannot read"),
        "{e}"
    );
    // No material library.
    std::fs::remove_file(dir.path().join("plane.mtl")).unwrap();
    let e = run();
    assert!(
        e.contains("plane.mtl") && e.contains("material library"),
        "{e}"
    );
    // The library call names the same file; a mesh read without texture is unaffected.
    let e = TexturedMesh::read(&scan).unwrap_err();
    assert_eq!(e.path(), Some(dir.path().join("plane.mtl").as_path()));
    assert!(TriangleMesh::read(&scan).is_ok());
    // A scan that is gone.
    std::fs::remove_file(&scan).unwrap();
    let e = run();
    assert!(
        e.contains("plane.obj") && e.contains("does not exist"),
        "{e}"
    );
}

/// `register` records its target as given and as an absolute path: a relative name that does not
/// resolve from where build-model runs falls back to the absolute one; neither resolving is one
/// error naming the scan.
#[test]
fn a_scan_is_found_from_any_folder() {
    use facemorph::model::color::scans::scan_of;
    use facemorph::model::training::Registration;
    let dir = tempfile::tempdir().unwrap();
    let scan = dir.path().join("scan.ply");
    std::fs::write(&scan, "ply").unwrap();
    let reg = dir.path().join("reg/a");
    std::fs::create_dir_all(&reg).unwrap();
    let registration = Registration {
        name: "a".into(),
        mesh: reg.join("registered.ply"),
    };
    let report = |v: serde_json::Value| std::fs::write(reg.join("report.json"), v.to_string());
    report(
        serde_json::json!({"name": "a", "status": "ok", "mesh": "elsewhere/scan.ply",
        "mesh_absolute": scan}),
    )
    .unwrap();
    assert_eq!(scan_of(&registration).unwrap(), Some(scan.clone()));
    report(
        serde_json::json!({"name": "a", "status": "ok", "mesh": "elsewhere/scan.ply",
        "mesh_absolute": dir.path().join("gone.ply")}),
    )
    .unwrap();
    let e = scan_of(&registration).unwrap_err().to_string();
    assert!(
        e.contains("elsewhere/scan.ply") && e.contains("does not exist"),
        "{e}"
    );
}
