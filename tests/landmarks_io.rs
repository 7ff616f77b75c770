//! Landmark formats (scalismo json/csv, scalismo-faces tlms, menpo ljson, iBUG pts): real files,
//! literal examples of each layout, round trips and bad input.

mod common;

use facemorph::landmarks::{self, Landmark};
use facemorph::mesh::TriangleMesh;
use std::path::{Path, PathBuf};

struct Scratch(tempfile::TempDir);

impl Scratch {
    fn new() -> Self {
        Scratch(tempfile::tempdir().unwrap())
    }
    fn path(&self, name: &str) -> PathBuf {
        self.0.path().join(name)
    }
    fn read(&self, name: &str, text: &str) -> facemorph::error::Result<Vec<Landmark>> {
        let p = self.path(name);
        std::fs::write(&p, text).unwrap();
        landmarks::read(&p)
    }
    fn ok(&self, name: &str, text: &str) -> Vec<Landmark> {
        self.read(name, text)
            .unwrap_or_else(|e| panic!("{name} should read: {e}"))
    }
    fn err(&self, name: &str, text: &str, needle: &str) {
        match self.read(name, text) {
            Ok(l) => panic!("{name} should fail ({needle}) but read {l:?}"),
            Err(e) => {
                let e = e.to_string();
                assert!(e.contains(name), "error should name the file: {e}");
                assert!(e.contains(needle), "error should mention '{needle}': {e}");
                assert!(!e.contains('\n'), "one line: {e}");
            }
        }
    }
}

fn ids(lms: &[Landmark]) -> Vec<&str> {
    lms.iter().map(|l| l.id.as_str()).collect()
}

fn index_ids(n: usize) -> Vec<String> {
    (0..n).map(|i| i.to_string()).collect()
}

fn lm(id: &str, point: [f64; 3]) -> Landmark {
    Landmark {
        id: id.into(),
        point,
        noise: None,
    }
}

#[test]
fn real_menpo_ljson() {
    for name in ["menpo3d/template.ljson", "menpo3d/james.ljson"] {
        let Some(p) = common::shared_file(name) else {
            continue;
        };
        let lms = landmarks::read(&p).unwrap();
        assert_eq!(lms.len(), 68);
        assert_eq!(
            ids(&lms),
            index_ids(68),
            "group labels do not rename points"
        );
        assert!(lms.iter().all(|l| l.noise.is_none()));
    }
    if let Some(p) = common::shared_file("menpo3d/james.ljson") {
        let lms = landmarks::read(&p).unwrap();
        assert_eq!(
            lms[0].point,
            [-101.23593005897405, 13.975339530336022, -47.17408405367374]
        );
    }
}

#[test]
fn real_landmarks_lie_on_their_meshes() {
    // The template's landmarks sit on its surface up to f32 rounding (the mesh spans ~1e5).
    if let (Some(mesh), Some(lms)) = (
        common::shared_file("menpo3d/template.ply"),
        common::shared_file("menpo3d/template.ljson"),
    ) {
        let mesh = TriangleMesh::read(&mesh).unwrap();
        let lms = landmarks::read(&lms).unwrap();
        landmarks::check_on_mesh(Path::new("template.ljson"), &lms, &mesh, 1e-2).unwrap();
    }
    let (Some(mesh), Some(lms)) = (
        common::shared_file("menpo3d/james.obj"),
        common::shared_file("menpo3d/james.ljson"),
    ) else {
        return;
    };
    let mesh = TriangleMesh::read(&mesh).unwrap();
    let lms = landmarks::read(&lms).unwrap();
    let worst = lms
        .iter()
        .map(|l| mesh.closest_point(l.point).2)
        .fold(0.0, f64::max);
    // Measured: 0.14 mm.
    assert!(
        worst < 0.5,
        "james: farthest landmark {worst} mm from the scan"
    );
    landmarks::check_on_mesh(Path::new("james.ljson"), &lms, &mesh, 0.5).unwrap();
    let e = landmarks::check_on_mesh(Path::new("james.ljson"), &lms, &mesh, worst / 2.0)
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("james.ljson: landmark '"), "{e}");
}

#[test]
fn real_pts_and_csv() {
    if let Some(p) = common::shared_file("images/astronaut_dlib68.pts") {
        let lms = landmarks::read(&p).unwrap();
        assert_eq!(ids(&lms), index_ids(68));
        assert_eq!(lms[0].point, [180.0, 105.0, 0.0]);
        assert_eq!(lms[67].point, [218.0, 151.0, 0.0]);
    }
    for name in [
        "meshmonk/DemoFaceLandmarks.csv",
        "meshmonk/TemplateLandmarks.csv",
    ] {
        let Some(p) = common::shared_file(name) else {
            continue;
        };
        let lms = landmarks::read(&p).unwrap();
        assert_eq!(ids(&lms), index_ids(5));
        if name.contains("Demo") {
            assert_eq!(lms[0].point, [-5.7554, 60.053, 77.29]);
        }
    }
}

#[test]
fn scalismo_json_reads_uncertainty_like_scalismo() {
    let s = Scratch::new();
    let lms = s.ok(
        "lm.json",
        r#"[{"id":"nose","coordinates":[1.5,-2,3e-1],"description":"tip",
             "uncertainty":{"stddevs":[1,2,3],"pcvectors":[[1,0,0],[0,1,0],[0,0,1]]},
             "extensions":{"x":1}},
            {"id":"chin","coordinates":[0,0,0]},
            {"id":"tilted","coordinates":[0,0,0],
             "uncertainty":{"stddevs":[2,1,0],
               "pcvectors":[[0.7071067811865476,0.7071067811865476,0],
                            [-0.7071067811865476,0.7071067811865476,0],[0,0,1]]}},
            {"id":"flat","coordinates":[4,5],"uncertainty":null}]"#,
    );
    assert_eq!(ids(&lms), ["nose", "chin", "tilted", "flat"]);
    assert_eq!(lms[0].point, [1.5, -2.0, 0.3]);
    assert_eq!(
        lms[0].noise,
        Some([[1.0, 0.0, 0.0], [0.0, 4.0, 0.0], [0.0, 0.0, 9.0]])
    );
    assert_eq!(lms[1].noise, None);
    // Σ sᵢ² vᵢvᵢᵀ: variance 4 along (1,1)/√2 and 1 along (-1,1)/√2.
    let c = lms[2].noise.unwrap();
    let want = [[2.5, 1.5, 0.0], [1.5, 2.5, 0.0], [0.0, 0.0, 0.0]];
    for r in 0..3 {
        for k in 0..3 {
            assert!((c[r][k] - want[r][k]).abs() < 1e-12, "{c:?}");
        }
    }
    assert_eq!(lms[3].point, [4.0, 5.0, 0.0]);
}

#[test]
fn scalismo_json_round_trip() {
    let s = Scratch::new();
    let noise = [[2.5, 1.5, -0.25], [1.5, 2.5, 0.1], [-0.25, 0.1, 1.0]];
    let lms = vec![
        Landmark {
            id: "a \"quoted\" id".into(),
            point: [0.1, -1e-300, 12345.678901234567],
            noise: Some(noise),
        },
        lm("b", [1.0, 2.0, 3.0]),
        Landmark {
            id: "iso".into(),
            point: [0.0; 3],
            noise: Some([[3.0, 0.0, 0.0], [0.0, 3.0, 0.0], [0.0, 0.0, 3.0]]),
        },
    ];
    let p = s.path("out.json");
    landmarks::write(&p, &lms).unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(
        text.contains("\"stddevs\"") && text.contains("\"pcvectors\""),
        "{text}"
    );
    let back = landmarks::read(&p).unwrap();
    assert_eq!(ids(&back), ids(&lms));
    for (a, b) in lms.iter().zip(&back) {
        assert_eq!(a.point, b.point, "coordinates are exact");
        match (a.noise, b.noise) {
            (None, None) => {}
            (Some(x), Some(y)) => {
                for r in 0..3 {
                    for k in 0..3 {
                        assert!((x[r][k] - y[r][k]).abs() < 1e-12, "{x:?} vs {y:?}");
                    }
                }
            }
            other => panic!("noise lost: {other:?}"),
        }
    }
    let bad = vec![Landmark {
        id: "neg".into(),
        point: [0.0; 3],
        noise: Some([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]),
    }];
    let e = landmarks::write(&p, &bad).unwrap_err().to_string();
    assert!(
        e.contains("positive semidefinite") && e.contains("neg"),
        "{e}"
    );
}

#[test]
fn ljson_layouts() {
    let s = Scratch::new();
    // v2, with a missing point: indices still count it.
    let v2 = s.ok(
        "v2.ljson",
        r#"{"version":2,"landmarks":{"points":[[1,2,3],[null,null,null],[4,5,6]],
            "connectivity":[[0,1]]},"labels":[{"label":"all","mask":[0,1,2]}]}"#,
    );
    assert_eq!(ids(&v2), ["0", "2"]);
    assert_eq!(v2[1].point, [4.0, 5.0, 6.0]);
    // v1: landmarks inside groups, concatenated; 2D points are (y, x).
    let v1 = s.ok(
        "v1.ljson",
        r#"{"version":1,"groups":[{"label":"chin","connectivity":[],
            "landmarks":[{"point":[10,20]},{"point":[null,null]}]},
            {"label":"leye","landmarks":[{"point":[30,40]}]}]}"#,
    );
    assert_eq!(ids(&v1), ["0", "2"]);
    assert_eq!(v1[0].point, [20.0, 10.0, 0.0]);
    // v3 with one label per point: the labels are the ids.
    let named = s.ok(
        "n.ljson",
        r#"{"version":3,"groups":{"LJSON":{"landmarks":{"points":[[1,1,1],[2,2,2]]},
            "labels":[{"label":"right","mask":[1]},{"label":"left","mask":[0]}]}}}"#,
    );
    assert_eq!(ids(&named), ["left", "right"]);
    // Several v3 groups: ids carry the group name.
    let multi = s.ok(
        "m.ljson",
        r#"{"groups":{"a":{"landmarks":{"points":[[1,1,1]]}},"b":{"landmarks":{"points":[[2,2,2]]}}}}"#,
    );
    assert_eq!(ids(&multi), ["a/0", "b/0"]);

    s.err("e.ljson", r#"{"groups":{}}"#, "no landmark groups");
    s.err(
        "e.ljson",
        r#"{"landmarks":{"points":[[1,2,3],[1,2]]}}"#,
        "mixes 2D and 3D",
    );
    s.err(
        "e.ljson",
        r#"{"landmarks":{"points":[[1,2,3,4]]}}"#,
        "4 coordinates",
    );
    s.err(
        "e.ljson",
        r#"{"landmarks":{"points":[[1,"2",3]]}}"#,
        "non-number",
    );
    s.err(
        "e.ljson",
        r#"{"landmarks":{"points":[[1,2,3]]},"labels":[{"label":"x","mask":[3]}]}"#,
        "mask",
    );
    s.err(
        "e.ljson",
        r#"{"landmarks":{"points":[[null,null,null]]}}"#,
        "no landmarks",
    );
    s.err("e.ljson", r#"[1,2,3]"#, "JSON object");
    s.err(
        "e.ljson",
        r#"{"landmarks":{"points":[[1,2,3]]}"#,
        "invalid JSON",
    );
}

#[test]
fn ljson_round_trip_keeps_ids() {
    let s = Scratch::new();
    for lms in [
        vec![lm("0", [1.0, 2.0, 3.0]), lm("1", [0.1, 0.2, 0.3])],
        vec![
            lm("nose", [1.0, 2.0, 3.0]),
            lm("chin", [0.1, 0.2, 0.3]),
            lm("7", [0.0; 3]),
        ],
    ] {
        let p = s.path("r.ljson");
        landmarks::write(&p, &lms).unwrap();
        assert_eq!(landmarks::read(&p).unwrap(), lms);
    }
}

#[test]
fn pts_read_write() {
    let s = Scratch::new();
    let lms = s.ok(
        "a.pts",
        "version: 1\r\nn_points:  3\r\n{\r\n1.5 2\r\n\r\n3e1 4\r\n5 6 7\r\n}\r\n",
    );
    assert_eq!(ids(&lms), ["0", "1", "2"]);
    assert_eq!(lms[1].point, [30.0, 4.0, 0.0]);
    assert_eq!(lms[2].point, [5.0, 6.0, 7.0]);
    // As image landmarks, 300-W's 1-based pixels become continuous ones: (1, 1) is the first
    // pixel's centre, (0.5, 0.5).
    let img = s.path("img.pts");
    std::fs::write(&img, "version: 1\nn_points: 2\n{\n1 1\n10.5 3\n}\n").unwrap();
    assert_eq!(
        landmarks::read_2d(&img).unwrap(),
        vec![
            ("0".to_string(), [0.5, 0.5]),
            ("1".to_string(), [10.0, 2.5])
        ]
    );

    let flat = vec![lm("0", [0.5, 1e-7, 0.0]), lm("1", [1e20, -3.0, 0.0])];
    let p = s.path("w.pts");
    landmarks::write(&p, &flat).unwrap();
    assert_eq!(landmarks::read(&p).unwrap(), flat);
    let e = landmarks::write(&p, &[lm("0", [0.0, 0.0, 1.0])])
        .unwrap_err()
        .to_string();
    assert!(e.contains("2D"), "{e}");
    let e = landmarks::write(&p, &[lm("nose", [0.0; 3])])
        .unwrap_err()
        .to_string();
    assert!(e.contains("no ids"), "{e}");

    s.err(
        "e.pts",
        "version: 1\nn_points: 2\n{\n1 2\n}\n",
        "n_points says 2",
    );
    s.err(
        "e.pts",
        "version: 1\nn_points: 1\n{\n1 2\n3 4\n}\n",
        "more points",
    );
    s.err("e.pts", "version: 1\nn_points: 1\n{\n1 2\n", "truncated");
    s.err(
        "e.pts",
        "version: 1\nn_points: 1\n{\n1,5 2\n}\n",
        "malformed number '1,5'",
    );
    s.err(
        "e.pts",
        "version: 1\nn_points: 1\n{\nnan 2\n}\n",
        "non-finite",
    );
    s.err(
        "e.pts",
        "version: 1\nn_points: -1\n{\n}\n",
        "malformed n_points",
    );
    s.err("e.pts", "version: 1\n{\n1 2\n}\n", "no n_points");
    s.err("e.pts", "n_points: 1\n{\n1 2 3 4\n}\n", "expected 'x y'");
    s.err(
        "e.pts",
        "n_points: 1\n{\n1 2\n}\nmore\n",
        "after the closing",
    );
    s.err("e.pts", "1 2\n3 4\n", "key: value");
}

#[test]
fn tlms_read_write() {
    let s = Scratch::new();
    let two = s.ok(
        "a.tlms",
        "left.eye 1 10.5 20\nright.eye 0 -1 -1\n\nnose 1 3 4\n",
    );
    assert_eq!(
        ids(&two),
        ["left.eye", "nose"],
        "invisible landmarks are left out"
    );
    assert_eq!(two[0].point, [10.5, 20.0, 0.0]);
    let three = s.ok("b.tlms", "a 1 1 2 3\r\nb 1 4 5 6\r\n");
    assert_eq!(three[1].point, [4.0, 5.0, 6.0]);

    let lms = vec![lm("x", [0.1, 0.2, 0.3]), lm("y", [1e-9, 2.0, -3.0])];
    let p = s.path("w.tlms");
    landmarks::write(&p, &lms).unwrap();
    assert_eq!(landmarks::read(&p).unwrap(), lms);
    let e = landmarks::write(&p, &[lm("two words", [0.0; 3])])
        .unwrap_err()
        .to_string();
    assert!(e.contains("whitespace"), "{e}");

    s.err("e.tlms", "a 1 1 2\nb 1 1 2 3\n", "mixes 2D and 3D");
    s.err("e.tlms", "a 1 1\n", "expected 'id visible x y'");
    s.err("e.tlms", "a yes 1 2\n", "malformed visibility");
    s.err("e.tlms", "a 1 1 2,5\n", "malformed number");
    s.err("e.tlms", "a 1 1 2\na 1 3 4\n", "more than once");
    s.err("e.tlms", "a 0 1 2\n", "no landmarks");
}

#[test]
fn csv_read_write() {
    let s = Scratch::new();
    let scalismo = s.ok("a.csv", "# comment\nnose, 1.0, 2.0, 3.0\n\"chin\",4,5,6,\n");
    assert_eq!(ids(&scalismo), ["nose", "chin"]);
    assert_eq!(scalismo[1].point, [4.0, 5.0, 6.0]);
    let header = s.ok("h.csv", "id,x,y,z\r\nnose,1,2,3\r\n");
    assert_eq!(ids(&header), ["nose"]);
    let bare = s.ok("b.csv", "x,y,z\n1,2,3\n4,5,6e-1\n");
    assert_eq!(ids(&bare), ["0", "1"]);
    assert_eq!(bare[1].point, [4.0, 5.0, 0.6]);
    let two = s.ok("t.csv", "nose,1,2\n");
    assert_eq!(two[0].point, [1.0, 2.0, 0.0]);

    let lms = vec![lm("nose tip", [0.1, 0.2, 0.3]), lm("1", [1e-9, 2.0, -3.0])];
    let p = s.path("w.csv");
    landmarks::write(&p, &lms).unwrap();
    assert_eq!(landmarks::read(&p).unwrap(), lms);
    let e = landmarks::write(&p, &[lm("a,b", [0.0; 3])])
        .unwrap_err()
        .to_string();
    assert!(e.contains("commas"), "{e}");

    s.err("e.csv", "nose,1,2,3\n4,5,6\n", "form");
    s.err("e.csv", "nose,1,2.o,3\n", "malformed number '2.o'");
    s.err("e.csv", "x,y,z\n1,2\n", "2 fields");
    s.err("e.csv", "1,2,3\n4,5,nan\n", "non-finite");
    s.err("e.csv", "id,x,y,z\n", "no landmarks");
    s.err("e.csv", "a,1,2,3\na,4,5,6\n", "more than once");
}

#[test]
fn bad_input_in_every_format() {
    let s = Scratch::new();
    for name in ["e.json", "e.ljson", "e.pts", "e.tlms", "e.csv"] {
        s.err(name, "", "empty file");
        s.err(name, "  \n\n", "empty file");
    }
    let p = s.path("bin.csv");
    std::fs::write(&p, [0x6e, 0xff, 0xfe, 0x2c]).unwrap();
    assert!(landmarks::read(&p)
        .unwrap_err()
        .to_string()
        .contains("UTF-8"));
    s.err("e.txt", "1 2 3", "unknown landmark format");
    s.err(
        "e.json",
        "[{\"id\":\"a\",\"coordinates\":[1,2,NaN]}]",
        "invalid JSON",
    );
    s.err(
        "e.json",
        "[{\"id\":\"a\",\"coordinates\":[1,2,1e999]}]",
        "invalid JSON",
    );
    s.err(
        "e.json",
        "[{\"id\":\"a\",\"coordinates\":[1,2,3]}",
        "invalid JSON",
    );
    s.err("e.json", "{\"id\":\"a\"}", "JSON array");
    s.err("e.json", "[{\"coordinates\":[1,2,3]}]", "no \"id\"");
    s.err(
        "e.json",
        "[{\"id\":7,\"coordinates\":[1,2,3]}]",
        "not a string",
    );
    s.err(
        "e.json",
        "[{\"id\":\"a\",\"coordinates\":[1,2,3,4]}]",
        "4 coordinates",
    );
    s.err(
        "e.json",
        "[{\"id\":\"a\",\"coordinates\":[1,2,3]},{\"id\":\"a\",\"coordinates\":[1,2,3]}]",
        "more than once",
    );
    s.err(
        "e.json",
        "[{\"id\":\"a\",\"coordinates\":[1,2,3],\"uncertainty\":{\"stddevs\":[1,2],\"pcvectors\":[[1,0],[0,1]]}}]",
        "2 stddevs",
    );
    s.err(
        "e.json",
        "[{\"id\":\"a\",\"coordinates\":[1,2,3],\"uncertainty\":{\"stddevs\":[1,2,3],\"pcvectors\":[[1,0,0],[0,1],[0,0,1]]}}]",
        "entries",
    );
    s.err("e.json", "[]", "no landmarks");
    // Writing refuses what no reader would accept.
    let e = landmarks::write(&s.path("x.csv"), &[lm("a", [f64::NAN, 0.0, 0.0])]).unwrap_err();
    assert!(e.to_string().contains("non-finite"));
    let e =
        landmarks::write(&s.path("x.json"), &[lm("a", [0.0; 3]), lm("a", [1.0; 3])]).unwrap_err();
    assert!(e.to_string().contains("more than once"));
}

#[test]
fn find_and_check_on_mesh() {
    let mesh = TriangleMesh::new(
        vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        vec![[0, 1, 2]],
    )
    .unwrap();
    let lms = vec![
        lm("on", [0.2, 0.2, 0.0]),
        lm("near", [0.2, 0.2, 0.01]),
        lm("far", [0.2, 0.2, 2.5]),
    ];
    assert_eq!(landmarks::find(&lms, "near").unwrap().point[2], 0.01);
    assert!(landmarks::find(&lms, "nowhere").is_none());
    landmarks::check_on_mesh(Path::new("f.json"), &lms[..2], &mesh, 0.1).unwrap();
    let e = landmarks::check_on_mesh(Path::new("f.json"), &lms, &mesh, 0.1)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("f.json") && e.contains("'far'") && e.contains("2.5"),
        "{e}"
    );
    let e = landmarks::check_on_mesh(Path::new("f.json"), &lms, &mesh, 0.001)
        .unwrap_err()
        .to_string();
    assert!(e.contains("'far'") && e.contains("2 of 3"), "{e}");
    let empty = TriangleMesh::new(vec![], vec![]).unwrap();
    assert!(landmarks::check_on_mesh(Path::new("f.json"), &lms, &empty, 1.0).is_err());
}
