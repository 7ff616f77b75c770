//! Mesh reading and writing (OBJ, PLY in all three encodings) and the mesh's geometry helpers,
//! on hand-made files and on the real faces in ../shared/data.

mod common;

use facemorph::mesh::{point_triangle_closest, TriangleMesh};
use proptest::prelude::*;
use rand::{rngs::StdRng, SeedableRng};

/// A bumpy grid whose coordinates are not f32-representable, so exact round trips mean it.
fn grid(n: u32, colours: bool) -> TriangleMesh {
    let mut positions = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let (x, y) = (i as f64 / 3.0, j as f64 / 7.0);
            positions.push([x * 1e3, -y * 1e-4, (x * 1.7 + y).sin() / 3.0]);
        }
    }
    let mut triangles = Vec::new();
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let v = j * n + i;
            triangles.push([v, v + 1, v + n + 1]);
            triangles.push([v, v + n + 1, v + n]);
        }
    }
    let mut mesh = TriangleMesh::new(positions, triangles).unwrap();
    if colours {
        let k = |v: usize, s: usize| ((v * s) % 256) as f32 / 255.0;
        mesh.colors = Some(
            (0..mesh.positions.len())
                .map(|v| [k(v, 7), k(v, 13), k(v, 31), k(v, 3)])
                .collect(),
        );
    }
    mesh
}

fn err_of(r: facemorph::error::Result<TriangleMesh>) -> String {
    match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    }
}

fn read_bytes(name: &str, bytes: &[u8]) -> facemorph::error::Result<TriangleMesh> {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(name);
    std::fs::write(&p, bytes).unwrap();
    TriangleMesh::read(&p)
}

fn expect_err(name: &str, bytes: &[u8], needle: &str) {
    let e = err_of(read_bytes(name, bytes));
    assert!(e.contains(name), "error should name the file: {e}");
    assert!(e.contains(needle), "error should mention '{needle}': {e}");
    assert!(!e.contains('\n'), "error should be one line: {e}");
}

#[test]
fn round_trips_are_exact() {
    let dir = tempfile::tempdir().unwrap();
    for colours in [false, true] {
        let mesh = grid(9, colours);
        let bin = dir.path().join("m.ply");
        mesh.write(&bin).unwrap();
        assert_eq!(TriangleMesh::read(&bin).unwrap(), mesh);
        let ascii = dir.path().join("a.ply");
        mesh.write_ply_ascii(&ascii).unwrap();
        assert_eq!(TriangleMesh::read(&ascii).unwrap(), mesh);
        assert!(std::fs::read_to_string(&ascii)
            .unwrap()
            .contains("format ascii 1.0"));
    }
    // OBJ colours are RGB: exact when alpha is 1.
    let mut mesh = grid(9, true);
    for c in mesh.colors.as_mut().unwrap() {
        c[3] = 1.0;
    }
    let obj = dir.path().join("m.obj");
    mesh.write(&obj).unwrap();
    assert_eq!(TriangleMesh::read(&obj).unwrap(), mesh);
    mesh.colors = None;
    mesh.write(&obj).unwrap();
    assert_eq!(TriangleMesh::read(&obj).unwrap(), mesh);
}

#[test]
fn extension_decides_the_format_in_any_case() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = grid(4, false);
    for name in ["m.PLY", "m.Obj"] {
        let p = dir.path().join(name);
        mesh.write(&p).unwrap();
        assert_eq!(TriangleMesh::read(&p).unwrap(), mesh);
    }
    let bad = dir.path().join("m.stl");
    assert!(mesh.write(&bad).unwrap_err().to_string().contains("m.stl"));
    std::fs::write(&bad, b"solid x").unwrap();
    assert!(err_of(TriangleMesh::read(&bad)).contains("unknown mesh format"));
    assert!(err_of(TriangleMesh::read(&dir.path().join("missing.ply"))).contains("missing.ply"));
}

#[test]
fn writing_refuses_invalid_meshes() {
    let dir = tempfile::tempdir().unwrap();
    let mut mesh = grid(3, false);
    mesh.positions[0][1] = f64::NAN;
    let e = mesh
        .write(&dir.path().join("x.ply"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("non-finite"), "{e}");
}

#[test]
fn new_validates() {
    let p = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    assert!(TriangleMesh::new(p.clone(), vec![[0, 1, 2]]).is_ok());
    assert!(TriangleMesh::new(p.clone(), vec![[0, 1, 3]]).is_err());
    assert!(TriangleMesh::new(p.clone(), vec![[0, 1, 1]]).is_err());
    let line = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
    let e = TriangleMesh::new(line, vec![[0, 1, 2]])
        .unwrap_err()
        .to_string();
    assert!(e.contains("zero area") && e.contains("triangle 0"), "{e}");
    // Near-degenerate slivers are real and allowed.
    let sliver = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 1e-12, 0.0]];
    assert!(TriangleMesh::new(sliver, vec![[0, 1, 2]]).is_ok());
    let mut m = TriangleMesh::new(p, vec![[0, 1, 2]]).unwrap();
    m.colors = Some(vec![[0.0; 4]; 2]);
    assert!(m.validate().unwrap_err().contains("colours"));
    m.colors = Some(vec![[0.0, 0.0, 2.0, 1.0]; 3]);
    assert!(m.validate().unwrap_err().contains("outside"));
}

#[test]
fn real_template_ply() {
    let Some(p) = common::shared_file("menpo3d/template.ply") else {
        return;
    };
    let m = TriangleMesh::read(&p).unwrap();
    assert_eq!(m.positions.len(), 53349);
    assert_eq!(m.triangles.len(), 106111);
    let colours = m.colors.as_ref().expect("template has RGBA");
    assert_eq!(colours.len(), 53349);
    let (lo, hi) = m.bounding_box();
    let size = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
    assert!(
        size > 1e4 && size < 1e6,
        "the template is in units of ~1e5: {size}"
    );
    // A binary round trip keeps it exactly (f32 positions widen to f64 losslessly).
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.ply");
    m.write(&out).unwrap();
    assert_eq!(TriangleMesh::read(&out).unwrap(), m);
}

#[test]
fn real_obj_scans() {
    if let Some(p) = common::shared_file("menpo3d/james.obj") {
        let m = TriangleMesh::read(&p).unwrap();
        assert_eq!((m.positions.len(), m.triangles.len()), (6393, 12228));
        assert!(m.colors.is_none());
        // File order is kept: the first 'v' line of james.obj.
        assert_eq!(m.positions[0], [-21.514475, 138.620361, -34.341030]);
    }
    if let Some(p) = common::shared_file("meshmonk/DemoFace_10K.obj") {
        let m = TriangleMesh::read(&p).unwrap();
        assert_eq!(m.positions.len(), 10000);
        assert_eq!(m.positions[0], [-61.68225861, 9.15668583, -34.03494644]);
        assert!(
            m.boundary_vertices().iter().any(|&b| b),
            "a scan has holes and a rim"
        );
    }
}

#[test]
fn obj_face_forms_groups_and_colours() {
    let obj = b"# test\r\nmtllib x.mtl\r\no first\r\nv 0 0 0 1 0 0\r\nv 1 0 0 0 1 0\r\n\
        v 1 1 0 0 0 1\r\nv 0 1 0 0.5 0.5 0.5\r\nvt 0 0\r\nvt 1 0\r\nvn 0 0 1\r\n\
        usemtl m\r\ns 1\r\nf 1/1/1 2/2/1 3/1/1\r\ng second\r\nf 1//1 3//1 4//1 # comment\r\n\
        o third\r\nv 2 0 0 1 1 1\r\nv 3 0 0 1 1 1\r\nv 3 1e0 0 1 1 1\r\nv 2 1 0 1 1 1\r\n\
        f -4/1 -3/2 -2/1 -1/2\r\nl 1 2\r\n";
    let m = read_bytes("forms.obj", obj).unwrap();
    assert_eq!(m.positions.len(), 8);
    assert_eq!(
        m.triangles,
        vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]],
        "objects are concatenated, quads fan-triangulated, negative indices relative"
    );
    let c = m.colors.unwrap();
    assert_eq!(c[1], [0.0, 1.0, 0.0, 1.0]);
    assert_eq!(c[3], [0.5, 0.5, 0.5, 1.0]);

    // Classic-Mac line ends, homogeneous w, and unreferenced vertices are kept.
    let m = read_bytes(
        "cr.obj",
        b"v 0 0 0 2\rv 2 0 0 2\rv 0 2 0 2\rv 9 9 9\rf 1 2 3\r",
    )
    .unwrap();
    assert_eq!(m.positions[1], [1.0, 0.0, 0.0]);
    assert_eq!(m.positions.len(), 4);
}

#[test]
fn obj_errors() {
    let tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    expect_err("e.obj", b"", "empty");
    expect_err("e.obj", b"# only a comment\n", "no vertices");
    expect_err("e.obj", format!("{tri}f 0 1 2\n").as_bytes(), "start at 1");
    expect_err(
        "e.obj",
        format!("{tri}f 1 2 4\n").as_bytes(),
        "only 3 vertices",
    );
    expect_err(
        "e.obj",
        format!("{tri}f -4 1 2\n").as_bytes(),
        "before the first",
    );
    expect_err("e.obj", format!("{tri}f 1 2\n").as_bytes(), "at least 3");
    expect_err(
        "e.obj",
        format!("{tri}f 1 2 x\n").as_bytes(),
        "malformed vertex index",
    );
    expect_err(
        "e.obj",
        b"v 0 0 0\nv 1,5 0 0\nv 0 1 0\nf 1 2 3\n",
        "malformed coordinate",
    );
    expect_err(
        "e.obj",
        b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n",
        "vertex 1",
    );
    expect_err("e.obj", b"v 0 0 0\nv inf 0 0\nv 0 1 0\n", "non-finite");
    expect_err("e.obj", b"v 0 0\n", "2 values");
    expect_err("e.obj", b"v 0 0 0 1 1 1\nv 1 0 0\n", "no colour");
    expect_err("e.obj", format!("{tri}f 1 2 2\n").as_bytes(), "triangle 0");
    expect_err(
        "e.obj",
        b"v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n",
        "zero area",
    );
    expect_err(
        "e.obj",
        format!("{tri}f 1 2 \\").as_bytes(),
        "continued line",
    );
}

/// A PLY from header lines (joined by `eol`) and a body.
fn ply(eol: &str, header: &[&str], body: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    for l in header {
        out.extend_from_slice(l.as_bytes());
        out.extend_from_slice(eol.as_bytes());
    }
    out.extend_from_slice(body);
    out
}

#[test]
fn ply_big_endian_with_odd_layout() {
    let header = [
        "ply",
        "format binary_big_endian 1.0",
        "comment layout: z before x, a list inside the vertex, short y, float colours",
        "element vertex 4",
        "property double z",
        "property list uchar int neighbours",
        "property float x",
        "property short y",
        "property float red",
        "property float green",
        "property float blue",
        "element edge 1",
        "property int vertex1",
        "property int vertex2",
        "element face 1",
        "property uchar flags",
        "property list ushort uint vertex_index",
        "property list uchar float texcoord",
        "end_header",
    ];
    let mut body = Vec::new();
    let verts: [(f64, f32, i16); 4] = [(0.5, 0.0, 0), (0.5, 1.0, 0), (0.5, 1.0, 1), (0.5, 0.0, 1)];
    for (i, (z, x, y)) in verts.iter().enumerate() {
        body.extend_from_slice(&z.to_be_bytes());
        body.push(i as u8); // neighbour list of length i
        for k in 0..i {
            body.extend_from_slice(&(k as i32).to_be_bytes());
        }
        body.extend_from_slice(&x.to_be_bytes());
        body.extend_from_slice(&y.to_be_bytes());
        for c in [0.25f32, 0.5, 1.0] {
            body.extend_from_slice(&c.to_be_bytes());
        }
    }
    body.extend_from_slice(&0i32.to_be_bytes());
    body.extend_from_slice(&1i32.to_be_bytes());
    body.push(7);
    body.extend_from_slice(&4u16.to_be_bytes());
    for v in [0u32, 1, 2, 3] {
        body.extend_from_slice(&v.to_be_bytes());
    }
    body.push(2);
    body.extend_from_slice(&0.5f32.to_be_bytes());
    body.extend_from_slice(&0.5f32.to_be_bytes());
    for eol in ["\n", "\r\n", "\r"] {
        let m = read_bytes("be.ply", &ply(eol, &header, &body)).unwrap();
        assert_eq!(
            m.positions,
            vec![
                [0.0, 0.0, 0.5],
                [1.0, 0.0, 0.5],
                [1.0, 1.0, 0.5],
                [0.0, 1.0, 0.5]
            ]
        );
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(m.colors.unwrap()[3], [0.25, 0.5, 1.0, 1.0]);
    }
}

#[test]
fn ply_ascii_variants() {
    let header = [
        "ply",
        "format ascii 1.0",
        "element vertex 3",
        "property float x",
        "property float y",
        "property float z",
        "property uchar red",
        "property uchar green",
        "property uchar blue",
        "property uchar alpha",
        "element face 1",
        "property list uchar int vertex_indices",
        "end_header",
    ];
    let body = b"0 0 0 255 0 0 255\n1e-3 0 0 0 255 0 0\n0 +1.5 -0 0 0 51 255\n3 0 1 2\n";
    for eol in ["\n", "\r\n", "\r"] {
        let m = read_bytes("a.ply", &ply(eol, &header, body)).unwrap();
        assert_eq!(m.positions[1], [1e-3, 0.0, 0.0]);
        assert_eq!(m.positions[2], [0.0, 1.5, 0.0]);
        assert_eq!(m.colors.as_ref().unwrap()[1], [0.0, 1.0, 0.0, 0.0]);
        assert_eq!(m.colors.as_ref().unwrap()[2][2], 0.2);
    }
    // Values may wrap across lines; only the count of values matters.
    let m = read_bytes(
        "w.ply",
        &ply(
            "\n",
            &header,
            b"0 0 0 255 0 0 255 1 0 0\n0 255 0 0 0 1 0 0 0 51 255 3 0 1 2",
        ),
    )
    .unwrap();
    assert_eq!(m.triangles, vec![[0, 1, 2]]);
}

fn ascii_tri(vertex_lines: &str, face_lines: &str, n_faces: usize) -> Vec<u8> {
    let n_verts = vertex_lines.lines().count();
    format!(
        "ply\nformat ascii 1.0\nelement vertex {n_verts}\nproperty float x\nproperty float y\n\
         property float z\nelement face {n_faces}\nproperty list uchar int vertex_indices\n\
         end_header\n{vertex_lines}{face_lines}"
    )
    .into_bytes()
}

#[test]
fn ply_errors() {
    let v = "0 0 0\n1 0 0\n0 1 0\n";
    expect_err("e.ply", b"", "empty");
    expect_err(
        "e.ply",
        b"PLY\nformat ascii 1.0\nend_header\n",
        "not a PLY file",
    );
    expect_err("e.ply", b"solid cube\n", "not a PLY file");
    expect_err(
        "e.ply",
        b"ply\nformat ascii 1.0\nelement vertex 3\n",
        "end_header",
    );
    expect_err("e.ply", b"ply\nelement vertex 0\nend_header\n", "format");
    expect_err(
        "e.ply",
        b"ply\nformat binary_middle_endian 1.0\nend_header\n",
        "unknown PLY format",
    );
    expect_err(
        "e.ply",
        b"ply\nformat ascii 1.0\nelement vertex -3\nend_header\n",
        "negative",
    );
    expect_err(
        "e.ply",
        b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float128 x\nend_header\n",
        "unknown property type",
    );
    expect_err(
        "e.ply",
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n",
        "x, y or z",
    );
    expect_err(
        "e.ply",
        &ascii_tri("0 0 0\n1 0 0\n", "3 0 1 2\n", 1),
        "only 2 vertices",
    );
    expect_err("e.ply", &ascii_tri(v, "3 0 1 5\n", 1), "triangle 0");
    expect_err(
        "e.ply",
        &ascii_tri(v, "3 0 1 2\n3 0 2 2\n", 2),
        "triangle 1",
    );
    expect_err(
        "e.ply",
        &ascii_tri("0 0 0\n1 0 0\n2 0 0\n", "3 0 1 2\n", 1),
        "zero area",
    );
    expect_err(
        "e.ply",
        &ascii_tri("0 0 0\n1,5 0 0\n0 1 0\n", "3 0 1 2\n", 1),
        "malformed number '1,5'",
    );
    expect_err(
        "e.ply",
        &ascii_tri("0 0 0\nnan 0 0\n0 1 0\n", "", 0),
        "non-finite",
    );
    expect_err(
        "e.ply",
        &ascii_tri("0 0 0\n1 0 inf\n0 1 0\n", "", 0),
        "non-finite",
    );
    expect_err("e.ply", &ascii_tri(v, "3 0 1 -2\n", 1), "negative");
    expect_err("e.ply", &ascii_tri(v, "256 0 1 2\n", 1), "does not fit");
    expect_err("e.ply", &ascii_tri(v, "2 0 1\n", 1), "at least 3");
    expect_err("e.ply", &ascii_tri(v, "3 0 1 2\n", 2), "truncated");
    expect_err("e.ply", &ascii_tri(v, "3 0 1\n", 1), "truncated");
    expect_err(
        "e.ply",
        &ascii_tri(v, "3 0 1 2 7\n", 1),
        "after the last element",
    );
    expect_err(
        "e.ply",
        &ascii_tri(v, "3 0 1 2.5\n", 1),
        "malformed integer",
    );

    // Binary: truncation anywhere, and absurd counts that must not be allocated.
    let mesh = grid(5, true);
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("g.ply");
    mesh.write(&good).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let header_len = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11;
    for cut in [
        bytes.len() - 1,
        bytes.len() - 13,
        bytes.len() / 2,
        header_len + 10,
        header_len,
    ] {
        expect_err("t.ply", &bytes[..cut], "truncated");
    }
    let huge = b"ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\n\
        property float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0";
    expect_err("h.ply", huge, "only 4 bytes follow");
    let huge_list = b"ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\n\
        property float y\nproperty float z\nelement face 1\nproperty list uint int vertex_indices\n\
        end_header\n\xff\xff\xff\xff";
    expect_err("l.ply", huge_list, "truncated");
    let huge_ascii =
        b"ply\nformat ascii 1.0\nelement vertex 18446744073709551615\nproperty float x\n\
        property float y\nproperty float z\nend_header\n0 0 0\n";
    expect_err("ha.ply", huge_ascii, "truncated");
}

#[test]
fn area_normals_boundary_bbox() {
    // Unit square in z = 0 as two triangles, then closed into a tetrahedron.
    let sq = TriangleMesh::new(
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [5.0, 5.0, 5.0],
        ],
        vec![[0, 1, 2], [0, 2, 3]],
    )
    .unwrap();
    assert!((sq.area() - 1.0).abs() < 1e-15);
    let n = sq.vertex_normals();
    assert_eq!(n[..4], [[0.0, 0.0, 1.0]; 4]);
    assert_eq!(n[4], [0.0; 3], "a vertex in no triangle has no normal");
    assert_eq!(sq.boundary_vertices(), vec![true, true, true, true, false]);
    assert_eq!(sq.bounding_box(), ([0.0; 3], [5.0; 3]));

    let tet = TriangleMesh::new(
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ],
        vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    )
    .unwrap();
    assert_eq!(tet.boundary_vertices(), vec![false; 4]);
    let expected = 1.5 + 3f64.sqrt() / 2.0;
    assert!((tet.area() - expected).abs() < 1e-14);
    // Outward normals: the vertex at the origin points to (-1,-1,-1)/√3.
    let n0 = tet.vertex_normals()[0];
    for c in n0 {
        assert!((c + 1.0 / 3f64.sqrt()).abs() < 1e-12, "{n0:?}");
    }

    let moved = tet.transformed(|p| [p[0] + 1.0, 2.0 * p[1], p[2]]);
    assert_eq!(moved.triangles, tet.triangles);
    assert_eq!(moved.positions[2], [1.0, 2.0, 0.0]);
    let empty = TriangleMesh::new(vec![], vec![]).unwrap();
    assert_eq!(empty.bounding_box().0, [f64::INFINITY; 3]);
    assert_eq!(empty.closest_point([0.0; 3]).1, u32::MAX);
    assert!(empty
        .sample_surface(10, &mut StdRng::seed_from_u64(1))
        .is_empty());
}

#[test]
fn point_triangle_closest_in_every_region() {
    let (a, b, c) = ([0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]);
    let cases: [([f64; 3], [f64; 3], [f64; 3]); 7] = [
        ([0.5, 0.5, 3.0], [0.5, 0.5, 0.0], [0.5, 0.25, 0.25]),
        ([-1.0, -1.0, 1.0], a, [1.0, 0.0, 0.0]),
        ([3.0, -1.0, 0.0], b, [0.0, 1.0, 0.0]),
        ([-1.0, 3.0, 0.0], c, [0.0, 0.0, 1.0]),
        ([1.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.5, 0.5, 0.0]),
        ([-1.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.5, 0.0, 0.5]),
        ([2.0, 2.0, -1.0], [1.0, 1.0, 0.0], [0.0, 0.5, 0.5]),
    ];
    for (p, q, bary) in cases {
        let (got, w) = point_triangle_closest(p, a, b, c);
        for k in 0..3 {
            assert!((got[k] - q[k]).abs() < 1e-15, "{p:?}: {got:?} vs {q:?}");
            assert!((w[k] - bary[k]).abs() < 1e-15, "{p:?}: {w:?} vs {bary:?}");
        }
    }
    // Degenerate triangles do not produce NaN.
    let (q, w) = point_triangle_closest([1.0, 1.0, 0.0], a, b, [4.0, 0.0, 0.0]);
    assert!(q.iter().chain(&w).all(|x| x.is_finite()));
    assert!((q[0] - 1.0).abs() < 1e-15 && q[1] == 0.0);
    let (q, _) = point_triangle_closest([1.0, 1.0, 1.0], a, a, a);
    assert_eq!(q, a);
}

#[test]
fn closest_point_matches_dense_search() {
    let mesh = grid(6, false);
    let mut rng = StdRng::seed_from_u64(7);
    let samples = mesh.sample_surface(20000, &mut rng);
    for query in [[500.0, -1e-5, 2.0], [-3.0, 0.0, 0.0], [1000.0, -2e-4, -1.0]] {
        let (q, t, d) = mesh.closest_point(query);
        let dist = |p: [f64; 3]| {
            ((p[0] - query[0]).powi(2) + (p[1] - query[1]).powi(2) + (p[2] - query[2]).powi(2))
                .sqrt()
        };
        assert!((dist(q) - d).abs() < 1e-9);
        let dense = samples
            .iter()
            .map(|(p, _)| dist(*p))
            .fold(f64::INFINITY, f64::min);
        assert!(
            d <= dense + 1e-9,
            "exact {d} must not exceed sampled {dense}"
        );
        // The returned point lies on the returned triangle.
        let [a, b, c] = mesh.triangles[t as usize].map(|v| mesh.positions[v as usize]);
        let (on, _) = point_triangle_closest(q, a, b, c);
        assert!(dist(on) - d < 1e-9 && (on[0] - q[0]).abs() < 1e-9);
    }
}

#[test]
fn sampling_is_area_weighted_and_on_the_surface() {
    // One triangle of area 0.5 and one of area 4.5.
    let mesh = TriangleMesh::new(
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [10.0, 0.0, 1.0],
            [13.0, 0.0, 1.0],
            [10.0, 3.0, 1.0],
        ],
        vec![[0, 1, 2], [3, 4, 5]],
    )
    .unwrap();
    let mut rng = StdRng::seed_from_u64(3);
    let s = mesh.sample_surface(20000, &mut rng);
    assert_eq!(s.len(), 20000);
    let big = s.iter().filter(|(_, t)| *t == 1).count() as f64 / s.len() as f64;
    assert!(
        (big - 0.9).abs() < 0.01,
        "fraction on the big triangle {big}"
    );
    let mut mean_x_small = 0.0;
    let mut n_small = 0.0;
    for (p, t) in &s {
        let (_, tri, d) = mesh.closest_point(*p);
        assert!(d < 1e-12 && tri == *t);
        if *t == 0 {
            mean_x_small += p[0];
            n_small += 1.0;
        }
    }
    // Uniform over a triangle: the mean is the centroid (1/3).
    assert!((mean_x_small / n_small - 1.0 / 3.0).abs() < 0.02);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

    /// The exact answer is no farther than any point of a dense barycentric grid, and its
    /// barycentric coordinates reproduce it.
    #[test]
    fn point_triangle_closest_is_optimal(
        p in prop::array::uniform3(-3.0..3.0f64),
        a in prop::array::uniform3(-1.0..1.0f64),
        b in prop::array::uniform3(-1.0..1.0f64),
        c in prop::array::uniform3(-1.0..1.0f64),
    ) {
        let (q, w) = point_triangle_closest(p, a, b, c);
        let d2 = |x: [f64; 3]| (0..3).map(|k| (x[k] - p[k]).powi(2)).sum::<f64>();
        prop_assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        prop_assert!(w.iter().all(|&x| x >= -1e-9));
        for k in 0..3 {
            prop_assert!((w[0] * a[k] + w[1] * b[k] + w[2] * c[k] - q[k]).abs() < 1e-9);
        }
        let n = 24;
        for i in 0..=n {
            for j in 0..=n - i {
                let (u, v) = (i as f64 / n as f64, j as f64 / n as f64);
                let s: [f64; 3] = std::array::from_fn(|k| a[k] + u * (b[k] - a[k]) + v * (c[k] - a[k]));
                prop_assert!(d2(q) <= d2(s) + 1e-12, "{:?} beats {:?}", s, q);
            }
        }
    }
}
