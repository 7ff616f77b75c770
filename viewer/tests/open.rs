//! Loading each kind of file, and corrupt files, without any UI.

mod common;
use common::Fixtures;
use facemorph_viewer::app::{Colouring, Layout};
use facemorph_viewer::doc::{self, Document};
use facemorph_viewer::Viewer;

#[test]
fn opens_a_prior_with_kernel_info_and_sd() {
    let f = Fixtures::new();
    let d = doc::open(&f.prior()).unwrap();
    let Document::Model(m) = &d else {
        panic!("not a model")
    };
    assert!(m.is_prior);
    assert_eq!(d.kind(), "prior");
    assert_eq!(m.parts.len(), 1);
    assert_eq!(m.parts[0].gp.rank(), 25);
    assert_eq!(m.shape_sd.len(), 24 * 24);
    assert!(m.shape_sd.iter().all(|s| s.is_finite() && *s >= 0.0));
    assert!(m
        .info_lines()
        .iter()
        .any(|l| l.contains("gaussian(sigma=40)")));
    // The mean instance is the reference (the prior's mean is zero).
    let (pos, colours) = m.instance(&[vec![0.0; 25]]);
    assert!(colours.is_none());
    for (a, b) in pos.iter().zip(&m.reference.positions) {
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() < 1e-4);
        }
    }
}

#[test]
fn opens_a_mesh_and_its_landmarks() {
    let f = Fixtures::new();
    let d = doc::open(&f.mesh_with_landmarks()).unwrap();
    let Document::Mesh(m) = &d else {
        panic!("not a mesh")
    };
    let (_, lms) = m.landmarks.as_ref().expect("landmarks beside the mesh");
    assert_eq!(lms.len(), 4);
    assert_eq!(lms[0].id, "nose");
}

#[test]
fn opens_a_registration_folder_and_report_json() {
    let f = Fixtures::new();
    let dir = f.registration();
    for p in [dir.clone(), dir.join("report.json")] {
        let d = doc::open(&p).unwrap();
        let Document::Registration(r) = &d else {
            panic!("not a registration")
        };
        assert_eq!(r.levels.len(), 2);
        assert_eq!(r.levels[1].outlier_threshold, Some(1.0));
        assert_eq!(r.levels[0].outlier_threshold, None);
        assert_eq!(r.distances.len(), r.registered.positions.len());
        assert!(r.distances.iter().all(|d| d.is_finite()));
    }
}

#[test]
fn corrupt_files_give_errors_not_panics() {
    let f = Fixtures::new();
    let cases: Vec<(std::path::PathBuf, &[u8])> = vec![
        (f.path("bad.h5"), b"this is not HDF5"),
        (
            f.path("bad.ply"),
            b"ply\nformat ascii 1.0\nelement vertex 3\nend_header\n1 2\n",
        ),
        (f.path("bad.obj"), b"v 1 2 3\nf 1 2 9\n"),
        (f.path("empty.ply"), b""),
        (f.path("what.txt"), b"hello"),
    ];
    for (p, bytes) in &cases {
        std::fs::write(p, bytes).unwrap();
        let e = doc::open(p).expect_err(&p.display().to_string());
        assert!(!e.is_empty());
    }
    assert!(doc::open(&f.path("missing.h5")).is_err());
    // A registration with broken pieces.
    let dir = f.registration();
    std::fs::write(dir.join("distances.csv"), "vertex,distance\n0,abc\n").unwrap();
    assert!(doc::open(&dir).unwrap_err().contains("distances.csv"));
    std::fs::write(dir.join("report.json"), "{ not json").unwrap();
    assert!(doc::open(&dir).unwrap_err().contains("JSON"));
    // A truncated model file.
    let prior = f.prior();
    let bytes = std::fs::read(&prior).unwrap();
    std::fs::write(&prior, &bytes[..bytes.len() / 3]).unwrap();
    assert!(doc::open(&prior).is_err());
}

#[test]
fn viewer_state_shows_errors_and_re_renders_only_on_change() {
    let f = Fixtures::new();
    let bad = f.path("bad.h5");
    std::fs::write(&bad, b"garbage").unwrap();
    let mut v = Viewer::new(Some(&bad));
    assert!(v.error.is_some() && v.doc.is_none());
    assert!(!v.refresh_image(200));

    v.open(&f.prior());
    assert!(v.error.is_none());
    assert!(v.refresh_image(200));
    let first = v.image().unwrap().clone();
    assert!(!v.refresh_image(200), "nothing changed: no re-render");
    assert_eq!(v.renders, 1);
    v.camera.pan_by(0.1, 0.0);
    assert!(!v.refresh_image(200), "panning does not re-render");
    v.alphas[0][0] = 2.5;
    v.changed();
    assert!(v.refresh_image(200));
    assert_ne!(v.image().unwrap(), &first);
    v.reset();
    v.refresh_image(200);
    assert_eq!(v.image().unwrap(), &first, "reset gives the mean back");
    v.random_sample();
    assert!(v.alphas[0].iter().any(|a| *a != 0.0));
    v.toggle_heat();
    assert_eq!(v.colouring, Colouring::Heat);
    assert!(v.refresh_image(200));
    v.camera.orbit(30.0, 0.0);
    assert!(v.refresh_image(200));
    let shot = f.path("shot.png");
    v.save_view_png(&shot).unwrap();
    assert_eq!(image::open(&shot).unwrap().width(), 200);

    v.open(&f.registration());
    for layout in [
        Layout::Overlay,
        Layout::SideBySide,
        Layout::RegisteredOnly,
        Layout::TargetOnly,
    ] {
        v.layout = layout;
        v.changed();
        assert!(v.refresh_image(150));
    }
}
