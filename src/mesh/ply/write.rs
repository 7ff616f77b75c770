//! Writing PLY: ascii or binary little endian.

use crate::mesh::TriangleMesh;
use std::fmt::Write as _;

#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum WriteFormat {
    Ascii,
    BinaryLittleEndian,
}

/// Doubles for coordinates so that reading back is exact; uchar RGBA colours.
pub(crate) fn write(mesh: &TriangleMesh, format: WriteFormat) -> Vec<u8> {
    let index_type = if mesh.positions.len() <= i32::MAX as usize {
        "int"
    } else {
        "uint"
    };
    let mut h = String::new();
    h.push_str("ply\n");
    h.push_str(match format {
        WriteFormat::Ascii => "format ascii 1.0\n",
        WriteFormat::BinaryLittleEndian => "format binary_little_endian 1.0\n",
    });
    h.push_str("comment facemorph\n");
    let _ = writeln!(h, "element vertex {}", mesh.positions.len());
    for c in ["x", "y", "z"] {
        let _ = writeln!(h, "property double {c}");
    }
    if mesh.colors.is_some() {
        for c in ["red", "green", "blue", "alpha"] {
            let _ = writeln!(h, "property uchar {c}");
        }
    }
    let _ = writeln!(h, "element face {}", mesh.triangles.len());
    let _ = writeln!(h, "property list uchar {index_type} vertex_indices");
    h.push_str("end_header\n");

    let to_u8 = |c: f32| (c.clamp(0.0, 1.0) * 255.0).round() as u8;
    match format {
        WriteFormat::Ascii => {
            for (i, p) in mesh.positions.iter().enumerate() {
                let _ = write!(h, "{:?} {:?} {:?}", p[0], p[1], p[2]);
                if let Some(colors) = &mesh.colors {
                    for c in colors[i] {
                        let _ = write!(h, " {}", to_u8(c));
                    }
                }
                h.push('\n');
            }
            for t in &mesh.triangles {
                let _ = writeln!(h, "3 {} {} {}", t[0], t[1], t[2]);
            }
            h.into_bytes()
        }
        WriteFormat::BinaryLittleEndian => {
            let per_vertex = 24 + if mesh.colors.is_some() { 4 } else { 0 };
            let mut out = h.into_bytes();
            out.reserve(mesh.positions.len() * per_vertex + mesh.triangles.len() * 13);
            for (i, p) in mesh.positions.iter().enumerate() {
                for x in p {
                    out.extend_from_slice(&x.to_le_bytes());
                }
                if let Some(colors) = &mesh.colors {
                    out.extend(colors[i].map(to_u8));
                }
            }
            for t in &mesh.triangles {
                out.push(3);
                for v in t {
                    out.extend_from_slice(&v.to_le_bytes());
                }
            }
            out
        }
    }
}
