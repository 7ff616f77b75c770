//! Puts a reference face into the frame the face prior expects: millimetres, its mirror plane at
//! x = 0 (the B-spline grid is symmetric about it, so the symmetric kernel stays positive definite),
//! y up, z out of the face.

use crate::error::{Error, Result};
use crate::landmarks::{self, Landmark};
use crate::mesh::TriangleMesh;
use crate::output::write_atomic;
use crate::similarity::{apply, similarity, Similarity};
use crate::vec3::{cross, dot, sub};
use std::path::{Path, PathBuf};

/// iBUG 68-point mirror partners (the left/right swap of each landmark).
pub fn ibug68_mirror() -> [usize; 68] {
    let mut m = [0usize; 68];
    for (i, e) in m.iter_mut().enumerate() {
        *e = i;
    }
    let mut pair = |a: usize, b: usize| {
        m[a] = b;
        m[b] = a;
    };
    for i in 0..8 {
        pair(i, 16 - i);
    }
    for i in 0..5 {
        pair(17 + i, 26 - i);
    }
    for (a, b) in [
        (31, 35),
        (32, 34),
        (36, 45),
        (37, 44),
        (38, 43),
        (39, 42),
        (40, 47),
        (41, 46),
    ] {
        pair(a, b);
    }
    for (a, b) in [
        (48, 54),
        (49, 53),
        (50, 52),
        (55, 59),
        (56, 58),
        (60, 64),
        (61, 63),
        (65, 67),
    ] {
        pair(a, b);
    }
    m
}

fn unit(a: [f64; 3]) -> [f64; 3] {
    let l = dot(a, a).sqrt();
    [a[0] / l, a[1] / l, a[2] / l]
}

/// The rigid frame of a face from its 68 iBUG landmarks: x = normal of the mirror plane (towards
/// the face's left), y up (chin to brows), z out of the face; origin on the plane at the landmarks'
/// centroid. Returns a map into that frame.
pub fn symmetry_frame(lms: &[[f64; 3]]) -> Result<Similarity> {
    if lms.len() != 68 {
        return Err(Error::msg(format!(
            "the symmetry frame needs the 68 iBUG landmarks, got {}",
            lms.len()
        )));
    }
    let mirror = ibug68_mirror();
    // Plane normal: the mean direction between mirror partners, oriented consistently.
    let mut n = [0.0; 3];
    let reference = sub(lms[45], lms[36]);
    for (i, &m) in mirror.iter().enumerate() {
        if m > i {
            let mut d = sub(lms[m], lms[i]);
            if dot(d, reference) < 0.0 {
                d = d.map(|v| -v);
            }
            n = [n[0] + d[0], n[1] + d[1], n[2] + d[2]];
        }
    }
    let x = unit(n);
    let centroid = {
        let mut c = [0.0; 3];
        for p in lms {
            for a in 0..3 {
                c[a] += p[a] / 68.0;
            }
        }
        c
    };
    let up = sub(lms[27], lms[8]);
    let y = unit(sub(up, x.map(|v| v * dot(up, x))));
    let mut z = cross(x, y);
    let mut x = x;
    let eyes_mid = [
        (lms[36][0] + lms[45][0]) / 2.0,
        (lms[36][1] + lms[45][1]) / 2.0,
        (lms[36][2] + lms[45][2]) / 2.0,
    ];
    if dot(sub(lms[30], eyes_mid), z) < 0.0 {
        // The nose must point out of the face: flip the handedness via x.
        x = x.map(|v| -v);
        z = cross(x, y);
    }
    // Origin on the plane: centroid moved onto the mid-plane of the partner pairs.
    let mut offset = 0.0;
    for (i, &m) in mirror.iter().enumerate() {
        offset += dot(
            [
                (lms[i][0] + lms[m][0]) / 2.0,
                (lms[i][1] + lms[m][1]) / 2.0,
                (lms[i][2] + lms[m][2]) / 2.0,
            ],
            x,
        ) / 68.0;
    }
    let origin = sub(centroid, x.map(|v| v * (dot(centroid, x) - offset)));
    let r = [x, y, z];
    let t = [-dot(x, origin), -dot(y, origin), -dot(z, origin)];
    Ok((r, 1.0, t))
}

/// Scale `mesh` and its 68 landmarks to the size of a real face (`size_from`, 68 landmarks in mm,
/// iBUG order) and move them into the symmetry frame.
pub fn normalise(
    mesh: &TriangleMesh,
    lms: &[Landmark],
    size_from: &[[f64; 3]],
) -> Result<(TriangleMesh, Vec<Landmark>)> {
    let pts: Vec<[f64; 3]> = lms.iter().map(|l| l.point).collect();
    let sim = similarity(&pts, size_from)?;
    let scaled: Vec<[f64; 3]> = pts.iter().map(|&p| apply(&sim, p)).collect();
    let frame = symmetry_frame(&scaled)?;
    let f = |p: [f64; 3]| apply(&frame, apply(&sim, p));
    let out = mesh.transformed(f);
    let lms = lms
        .iter()
        .map(|l| Landmark {
            id: l.id.clone(),
            point: f(l.point),
            noise: l.noise,
        })
        .collect();
    Ok((out, lms))
}

/// Mean distance between each landmark and its mirrored partner's reflection (mm): 0 for a
/// perfectly symmetric face in the frame.
pub fn asymmetry(lms: &[[f64; 3]]) -> f64 {
    let m = ibug68_mirror();
    lms.iter()
        .enumerate()
        .map(|(i, p)| {
            let q = lms[m[i]];
            dot(sub([-q[0], q[1], q[2]], *p), sub([-q[0], q[1], q[2]], *p)).sqrt()
        })
        .sum::<f64>()
        / lms.len() as f64
}

/// james.ljson lists its 68 landmarks grouped by label; this is iBUG order.
pub fn james_to_ibug() -> Vec<usize> {
    (0..17)
        .chain(29..34)
        .chain(43..48)
        .chain(34..43)
        .chain(17..23)
        .chain(23..29)
        .chain(48..68)
        .collect()
}

/// The example reference: a template face and its 68 iBUG landmarks, scaled to the size of a real
/// face's 68 landmarks (`size_from`, menpo's label order) and put in the prior's frame.
pub struct Prepared {
    pub mesh: TriangleMesh,
    pub landmarks: Vec<Landmark>,
    /// Mean distance between mirrored landmark pairs after normalisation (mm).
    pub asymmetry: f64,
}

pub fn prepare(template: &Path, template_landmarks: &Path, size_from: &Path) -> Result<Prepared> {
    let mesh = TriangleMesh::read(template)?;
    let lms = landmarks::read(template_landmarks)?;
    if lms.len() != 68 {
        return Err(Error::file(
            template_landmarks,
            format!("expected the 68 iBUG landmarks, found {}", lms.len()),
        ));
    }
    // The template is in its own units: on it means within 3% of its size (7 mm on a face).
    let (lo, hi) = mesh.bounding_box();
    let diagonal = crate::vec3::dist2(lo, hi).sqrt();
    landmarks::check_on_mesh(template_landmarks, &lms, &mesh, 0.03 * diagonal).map_err(|e| {
        Error::file(
            template_landmarks,
            format!(
                "{} (3% of the template's size): these are not landmarks of {}",
                e.message(),
                template.display()
            ),
        )
    })?;
    let james = landmarks::read(size_from)?;
    if james.len() != 68 {
        return Err(Error::file(
            size_from,
            format!("expected 68 landmarks, found {}", james.len()),
        ));
    }
    let order = james_to_ibug();
    let target: Vec<[f64; 3]> = order.iter().map(|&i| james[i].point).collect();
    // The reference is built at this size: refuse one that is no face in mm.
    let ibug: Vec<Landmark> = target
        .iter()
        .enumerate()
        .map(|(i, &point)| Landmark {
            id: i.to_string(),
            point,
            noise: None,
        })
        .collect();
    landmarks::size::check_face_size(None, Some(&ibug)).map_err(|why| {
        Error::file(
            size_from,
            format!("{why} (refused: the reference would be built at this size)"),
        )
    })?;
    let (mesh, landmarks) = normalise(&mesh, &lms, &target).map_err(|e| e.in_file(size_from))?;
    mesh.validate().map_err(|e| {
        Error::file(
            size_from,
            format!("scaling the template to these landmarks gives a degenerate mesh ({e})"),
        )
    })?;
    landmarks::size::check_face_size(Some(&mesh), None).map_err(|why| {
        Error::file(
            template_landmarks,
            format!("the template scaled by these landmarks: {why} (refused)"),
        )
    })?;
    let pts: Vec<[f64; 3]> = landmarks.iter().map(|x| x.point).collect();
    Ok(Prepared {
        mesh,
        asymmetry: asymmetry(&pts),
        landmarks,
    })
}

/// `DIR/reference.ply` and `DIR/reference.json`; returns their paths.
pub fn write(p: &Prepared, dir: &Path) -> Result<(PathBuf, PathBuf)> {
    crate::output::claim_folder(dir, "reference")?;
    let mp = dir.join("reference.ply");
    let lp = dir.join("reference.json");
    crate::output::not_a_link(&mp)?;
    crate::output::not_a_link(&lp)?;
    write_atomic(&mp, |t| p.mesh.write(t))?;
    write_atomic(&lp, |t| landmarks::write(t, &p.landmarks))?;
    Ok((mp, lp))
}
