//! Our kernels reproduce scalismo's own numbers (`tests/fixtures/scalismo-kernels.json`: 24×24
//! kernel matrices computed by scalismo itself, copied from ../shared/reference so the test always
//! runs) and the face prior config builds the basel-face-pipeline kernel.

mod common;

use facemorph::kernel::{config::PriorConfig, Kernel, Point};
use std::path::PathBuf;

fn reference() -> serde_json::Value {
    let text = include_str!("fixtures/scalismo-kernels.json");
    serde_json::from_str(text).expect("reference json")
}

fn check(kernel: &Kernel, key: &str, r: &serde_json::Value) {
    let pts: Vec<[f64; 3]> = r["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let a = p.as_array().unwrap();
            [
                a[0].as_f64().unwrap(),
                a[1].as_f64().unwrap(),
                a[2].as_f64().unwrap(),
            ]
        })
        .collect();
    let m = r[key].as_array().unwrap_or_else(|| panic!("missing {key}"));
    let top = m
        .iter()
        .flat_map(|r| r.as_array().unwrap())
        .map(|v| v.as_f64().unwrap().abs())
        .fold(0.0, f64::max);
    let mut worst = 0.0f64;
    for (i, row) in m.iter().enumerate() {
        for (j, v) in row.as_array().unwrap().iter().enumerate() {
            let want = v.as_f64().unwrap();
            let got = kernel.k(Point { p: pts[i] }, Point { p: pts[j] });
            // scalismo's matrix-valued kernels are the scalar times I.
            assert_eq!(got[0][1], 0.0);
            assert_eq!(got[0][0], got[2][2]);
            if want != 0.0 {
                // Tiny entries near the B-spline support's edge lose digits to cancellation in (2 − |t|)³.
                worst = worst.max((got[0][0] - want).abs() / want.abs().max(1e-6 * top));
            } else {
                assert!(
                    got[0][0].abs() < 1e-300,
                    "{key}[{i}][{j}]: expected 0, got {}",
                    got[0][0]
                );
            }
        }
    }
    assert!(worst < 1e-12, "{key}: relative error {worst:e}");
}

#[test]
fn gaussian_matches_scalismo() {
    let r = reference();
    check(
        &Kernel::gaussian(30.0, 10.0),
        "gaussian_sigma30_scale10",
        &r,
    );
    let cfg = PriorConfig::read(&PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/gaussian-prior.toml"
    )))
    .unwrap();
    check(&cfg.kernel(None).unwrap(), "gaussian_sigma30_scale10", &r);
}

#[test]
fn bspline_levels_match_scalismo() {
    let r = reference();
    for level in -6..=-2 {
        check(
            &Kernel::bspline(level),
            &format!("bspline_order3_level{level}"),
            &r,
        );
    }
}

#[test]
fn face_levels_match_the_basel_pipeline() {
    let r = reference();
    let k = Kernel::Sum(
        [(-6, 128.0), (-5, 64.0), (-4, 32.0), (-3, 10.0), (-2, 4.0)]
            .iter()
            .map(|&(l, s)| s * Kernel::bspline(l))
            .collect(),
    );
    check(&k, "basel_face_levels_-6_to_-2", &r);
}

#[test]
fn bad_configs_are_rejected_with_a_reason() {
    let cases = [
        (
            "[[term]]\nkind = \"gaussian\"\nsigma = -1.0\nscale = 1.0\n",
            "sigma",
        ),
        (
            "[[term]]\nkind = \"bspline\"\nlevel = -3\nscale = 0.0\n",
            "scale",
        ),
        (
            "[[term]]\nkind = \"bspline\"\nlevel = -3\nscale = 1.0\nregions = [\"eyes\"]\n",
            "unknown region",
        ),
        (
            "[symmetry]\nweight = 1.5\n[[term]]\nkind = \"gaussian\"\nsigma = 1.0\nscale = 1.0\n",
            "symmetry weight",
        ),
        ("[[term]]\nkind = \"cosine\"\n", "cosine"),
        ("term = 3\n", "sequence"),
        ("", "term"),
    ];
    let lms = vec![facemorph::landmarks::Landmark {
        id: "0".into(),
        point: [0.0; 3],
        noise: None,
    }];
    for (text, want) in cases {
        let err = PriorConfig::parse(text)
            .and_then(|c| c.kernel(Some(&lms)))
            .expect_err(text);
        assert!(
            err.to_string().contains(want),
            "config {text:?}: error {err} does not mention {want}"
        );
    }
}

#[test]
fn shipped_face_prior_parses_and_needs_landmarks() {
    let path = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/face-prior.toml"
    ));
    let cfg = PriorConfig::read(&path).unwrap();
    assert!(cfg.needs_landmarks());
    let err = cfg.kernel(None).unwrap_err();
    assert!(err.to_string().contains("landmarks"));
    let lms: Vec<_> = (0..68)
        .map(|i| facemorph::landmarks::Landmark {
            id: i.to_string(),
            point: [i as f64 - 34.0, 0.0, 50.0],
            noise: None,
        })
        .collect();
    let k = cfg.kernel(Some(&lms)).unwrap();
    assert!(k.is_diagonal());
}

#[test]
fn descriptions_are_ascii() {
    // They are stored in statismo files, whose readers take strings as ASCII.
    let eyes = facemorph::kernel::region::Region {
        name: "eyes".into(),
        balls: vec![([0.0; 3], 5.0)],
        falloff: 40.0,
    };
    let k = 0.7
        * Kernel::symmetric_x(
            Kernel::weighted(eyes, 4.0 * Kernel::bspline(-2))
                + Kernel::gaussian(30.0, 10.0) * Kernel::gaussian(60.0, 1.0),
        );
    assert_eq!(
        k.describe(),
        "0.7*sym(n=[1.0, 0.0, 0.0], c=0; (w[eyes]*4*bspline3(level=-2) + \
         gaussian(sigma=30, scale=10)*gaussian(sigma=60, scale=1)))"
    );
}
