//! The real photo → scan benchmark's ground truth (`datasets::james`, `eval::scan_error`) on
//! menpo3d's james: the two cameras recovered from the texture coordinates, the scan measured
//! against itself and against a displaced copy. Skips without ../shared/data.

mod common;

use facemorph::datasets::james;
use facemorph::eval::scan_error::Scan;

#[test]
fn james_photos_have_cameras_that_reproject_the_scan_and_its_landmarks() {
    let Some(dir) =
        common::shared_file("menpo3d/james.obj").map(|p| p.parent().unwrap().to_owned())
    else {
        return;
    };
    let j = james::load(&dir).unwrap();
    assert_eq!(j.photos.len(), 2);
    assert_eq!(j.landmarks.len(), 68);
    for p in &j.photos {
        let (w, h) = p.image.dimensions();
        assert_eq!((w, h), (1200, 1600), "{}", p.name);
        // Texture coordinates are pixels of one camera: sub-pixel reprojection.
        assert!(p.residual_px[0] < 0.5, "{}: {:?}", p.name, p.residual_px);
        // A long lens from ~1.5 m (measured: 6290 and 6510 px).
        let f = p.camera.focal_px();
        assert!((5500.0..7500.0).contains(&f), "{}: focal {f}", p.name);
        let d = -p.pose.translation[2];
        assert!((1200.0..1800.0).contains(&d), "{}: distance {d}", p.name);
        assert_eq!(p.landmarks.len(), 68);
        for (id, q) in &p.landmarks {
            assert!(
                q[0] > 0.0 && q[1] > 0.0 && q[0] < w as f64 && q[1] < h as f64,
                "{} landmark {id} at {q:?}",
                p.name
            );
        }
        // The camera and pose, as this project's pinhole, put the nose tip where the DLT does.
        let (q, _) = p.camera.project(p.pose.apply(j.landmarks[30])).unwrap();
        let t = p.landmarks[30].1;
        assert!(
            (q[0] - t[0]).hypot(q[1] - t[1]) < 2.0,
            "{}: {q:?} vs {t:?}",
            p.name
        );
    }
    // One photo from each side.
    let (a, b) = (j.photos[0].pose.yaw, j.photos[1].pose.yaw);
    assert!(
        a * b < 0.0 && a.abs() > 0.2 && b.abs() > 0.2,
        "yaws {a} {b}"
    );

    // The scan against itself: no error; against a copy rippled along its normals by
    // 1.5·sin(x / 15 mm), which no similarity takes up: about the ripple's mean height (0.95).
    let mesh = &j.scan.mesh;
    let scan = Scan::new(mesh, &j.landmarks, 30).unwrap();
    let own = scan.error(mesh, &j.landmarks).unwrap();
    assert!(
        own.median_mm < 1e-6 && (own.scale - 1.0).abs() < 1e-9,
        "{own:?}"
    );
    let normals = mesh.vertex_normals();
    let mut rippled = mesh.clone();
    for (p, n) in rippled.positions.iter_mut().zip(&normals) {
        let h = 1.5 * (p[0] / 15.0).sin();
        for a in 0..3 {
            p[a] += h * n[a];
        }
    }
    let e = scan.error(&rippled, &j.landmarks).unwrap();
    assert!(e.median_mm > 0.5 && e.median_mm < 1.5, "{e:?}");
}
