//! Loading each kind of file, and corrupt files, without any UI.

mod common;
use common::Fixtures;
use facemorph_viewer::doc::{self, Document, PartKind};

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
fn opens_a_bfm_2017_layout_with_expression_and_colour() {
    let f = Fixtures::new();
    let d = doc::open(&f.bfm()).unwrap();
    let Document::Model(m) = &d else {
        panic!("not a model")
    };
    assert!(!m.is_prior);
    let kinds: Vec<_> = m.parts.iter().map(|p| p.kind).collect();
    assert_eq!(
        kinds,
        [PartKind::Shape, PartKind::Expression, PartKind::Colour]
    );
    assert_eq!(m.parts[1].gp.rank(), 6);
    // The mean: the reference shape in the colour's mean.
    let alphas: Vec<Vec<f64>> = m.parts.iter().map(|p| vec![0.0; p.gp.rank()]).collect();
    let (pos, colours) = m.instance(&alphas);
    let c = colours.expect("a colour part");
    assert!(c.iter().all(|c| c.iter().all(|v| (v - 0.6).abs() < 1e-6)));
    for (a, b) in pos.iter().zip(&m.reference.positions) {
        assert!((0..3).all(|k| (a[k] - b[k]).abs() < 1e-4));
    }
    // An expression coefficient moves the face; a colour coefficient recolours it.
    let mut moved = alphas.clone();
    moved[1][0] = 2.0;
    moved[2][0] = 2.0;
    let (pos2, c2) = m.instance(&moved);
    assert!(pos2
        .iter()
        .zip(&pos)
        .any(|(a, b)| (a[2] - b[2]).abs() > 0.1));
    assert!(c2
        .unwrap()
        .iter()
        .zip(&c)
        .any(|(a, b)| (0..3).any(|k| (a[k] - b[k]).abs() > 0.01)));
    // A /color part that does not match /shape is refused with a message naming it.
    let bad = f.path("bad-bfm.h5");
    let file = facemorph::statismo::create_file(&bad).unwrap();
    let shape = facemorph::gp::file::into_statismo(common::small_gp(24, 4), Default::default());
    let small = facemorph::gp::file::into_statismo(common::small_gp(10, 4), Default::default());
    facemorph::statismo::write_in_group(&file, "shape", &shape).unwrap();
    facemorph::statismo::write_in_group(&file, "color", &small).unwrap();
    drop(file);
    assert!(doc::open(&bad).unwrap_err().contains("/color"));
}

#[test]
fn opens_a_fit_folder_and_refuses_broken_ones() {
    let f = Fixtures::new();
    let dir = f.fit();
    for p in [dir.clone(), dir.join("fit.json")] {
        let d = doc::open(&p).unwrap();
        assert_eq!(d.kind(), "fit");
        let Document::Fit(fit) = &d else {
            unreachable!()
        };
        assert_eq!(fit.result.landmarks.len(), 3);
        assert_eq!(fit.result.trace.log_likelihood.len(), 500);
        assert_eq!(fit.photo.dimensions(), (160, 120));
    }
    std::fs::write(dir.join("rendering.png"), b"not a png").unwrap();
    assert!(doc::open(&dir).unwrap_err().contains("rendering.png"));
    std::fs::remove_file(dir.join("fit.json")).unwrap();
    assert!(doc::open(&dir).unwrap_err().contains("fit.json"));
}
