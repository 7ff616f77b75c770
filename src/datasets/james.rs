//! menpo3d's james as photos with ground truth: its texture (`james.jpg`, 2400 × 1600) is two raw
//! camera photographs side by side, and every vertex's texture coordinate is that vertex's pixel
//! in one of them. So each half's camera follows exactly from the scan (a DLT from the vertices to
//! their pixels), and the scan's 68 landmarks projected by it are landmarks on a real photograph
//! of a person whose 3-D face is known.

use super::reference::james_to_ibug;
use crate::error::{Error, Result};
use crate::mesh::texture::TexturedMesh;
use crate::render::camera::Camera;
use crate::render::pose::Pose;
use image::RgbImage;
use std::path::Path;

/// One half of the texture as a photograph.
pub struct Photo {
    pub name: String,
    pub image: RgbImage,
    /// The scan's 68 landmarks projected, iBUG ids "0"–"67", pixels of `image`.
    pub landmarks: Vec<(String, [f64; 2])>,
    /// The recovered camera: this project's pinhole and the scan's pose in front of it.
    pub camera: Camera,
    pub pose: Pose,
    /// Median and largest reprojection error of the vertices the camera was fitted to (px).
    pub residual_px: [f64; 2],
}

pub struct James {
    /// The scan with its texture coordinates and texture.
    pub scan: TexturedMesh,
    /// The scan's 68 landmarks in iBUG order (mm).
    pub landmarks: Vec<[f64; 3]>,
    pub photos: Vec<Photo>,
}

/// Reads `james.obj`, its texture and `james.ljson` from `dir` (menpo3d's data folder).
pub fn load(dir: &Path) -> Result<James> {
    let obj = dir.join("james.obj");
    let textured = TexturedMesh::read(&obj)?;
    let texture = textured
        .textures
        .first()
        .ok_or_else(|| Error::file(&obj, "no texture: its material names no map_Kd image"))?;
    let image = texture.to_image();
    let lm_path = dir.join("james.ljson");
    let raw = crate::landmarks::read(&lm_path)?;
    if raw.len() != 68 {
        return Err(Error::file(
            &lm_path,
            format!("expected 68 landmarks, found {}", raw.len()),
        ));
    }
    let landmarks: Vec<[f64; 3]> = james_to_ibug().iter().map(|&i| raw[i].point).collect();
    // Every (vertex, texture coordinate) pair the triangles use: a vertex on the seam between
    // the halves has one in each.
    let mut pairs = std::collections::BTreeSet::new();
    for (t, uv) in textured.uv_triangles.iter().enumerate() {
        if let Some(uv) = uv {
            for (v, c) in textured.mesh.triangles[t].iter().zip(uv) {
                pairs.insert((*v, *c));
            }
        }
    }
    let (w, h) = image.dimensions();
    let half = w / 2;
    let mut photos = vec![];
    for (k, name) in ["james-left", "james-right"].into_iter().enumerate() {
        let x0 = k as f64 * half as f64;
        let (mut points, mut pixels) = (vec![], vec![]);
        for &(v, c) in &pairs {
            let uv = textured.uvs[c as usize];
            let px = [uv[0] * w as f64 - x0, (1.0 - uv[1]) * h as f64];
            if px[0] >= 0.0 && px[0] < half as f64 {
                points.push(textured.mesh.positions[v as usize]);
                pixels.push(px);
            }
        }
        let p = robust_dlt(&points, &pixels).ok_or_else(|| {
            Error::file(
                &obj,
                format!("no camera explains {name}'s texture coordinates"),
            )
        })?;
        let residuals = sorted_residuals(&p, &points, &pixels);
        let inliers = residuals.len();
        let (camera, pose) = decompose(&p, half, h)
            .ok_or_else(|| Error::file(&obj, format!("{name}'s camera is degenerate")))?;
        let photo = image::imageops::crop_imm(&image, k as u32 * half, 0, half, h).to_image();
        let lms = landmarks
            .iter()
            .enumerate()
            .map(|(i, x)| (i.to_string(), project(&p, *x)))
            .collect();
        photos.push(Photo {
            name: name.into(),
            image: photo,
            landmarks: lms,
            camera,
            pose,
            residual_px: [residuals[inliers / 2], residuals[inliers - 1]],
        });
    }
    Ok(James {
        scan: textured,
        landmarks,
        photos,
    })
}

/// The 3 × 4 projection (rows) with pixel = (P·[x, 1])₀₁ / (P·[x, 1])₂.
pub type Projection = [[f64; 4]; 3];

pub fn project(p: &Projection, x: [f64; 3]) -> [f64; 2] {
    let h = [x[0], x[1], x[2], 1.0];
    let r = p.map(|row| (0..4).map(|j| row[j] * h[j]).sum::<f64>());
    [r[0] / r[2], r[1] / r[2]]
}

fn sorted_residuals(p: &Projection, points: &[[f64; 3]], pixels: &[[f64; 2]]) -> Vec<f64> {
    let mut r: Vec<f64> = points
        .iter()
        .zip(pixels)
        .map(|(x, u)| {
            let q = project(p, *x);
            ((q[0] - u[0]).powi(2) + (q[1] - u[1]).powi(2)).sqrt()
        })
        .collect();
    r.sort_by(f64::total_cmp);
    r
}

/// The DLT, refitted three times without the pairs more than max(2 px, 3 × median) off (texture
/// seams and vertices whose texel came from the other camera): a far outlier skews the first fit
/// enough to hide a nearer one.
pub fn robust_dlt(points: &[[f64; 3]], pixels: &[[f64; 2]]) -> Option<Projection> {
    let mut p = dlt(points, pixels)?;
    for _ in 0..3 {
        let r = sorted_residuals(&p, points, pixels);
        let cut = (3.0 * r[r.len() / 2]).max(2.0);
        let (x, u): (Vec<_>, Vec<_>) = points
            .iter()
            .zip(pixels)
            .filter(|(x, u)| {
                let q = project(&p, **x);
                ((q[0] - u[0]).powi(2) + (q[1] - u[1]).powi(2)).sqrt() <= cut
            })
            .map(|(x, u)| (*x, *u))
            .unzip();
        p = dlt(&x, &u)?;
    }
    Some(p)
}

/// Hartley-normalised direct linear transform: the P minimising the algebraic error.
pub fn dlt(points: &[[f64; 3]], pixels: &[[f64; 2]]) -> Option<Projection> {
    let n = points.len();
    if n < 6 || n != pixels.len() {
        return None;
    }
    // Normalise: centroid at 0, mean distance √3 (3-D) and √2 (2-D).
    let c3: [f64; 3] = std::array::from_fn(|a| points.iter().map(|p| p[a]).sum::<f64>() / n as f64);
    let c2: [f64; 2] = std::array::from_fn(|a| pixels.iter().map(|p| p[a]).sum::<f64>() / n as f64);
    let d3 = points
        .iter()
        .map(|p| (0..3).map(|a| (p[a] - c3[a]).powi(2)).sum::<f64>().sqrt())
        .sum::<f64>()
        / n as f64;
    let d2 = pixels
        .iter()
        .map(|p| (0..2).map(|a| (p[a] - c2[a]).powi(2)).sum::<f64>().sqrt())
        .sum::<f64>()
        / n as f64;
    if !(d3 > 0.0 && d2 > 0.0) {
        return None;
    }
    let (s3, s2) = (3f64.sqrt() / d3, 2f64.sqrt() / d2);
    let mut ata = faer::Mat::<f64>::zeros(12, 12);
    for (p, u) in points.iter().zip(pixels) {
        let x = [
            (p[0] - c3[0]) * s3,
            (p[1] - c3[1]) * s3,
            (p[2] - c3[2]) * s3,
            1.0,
        ];
        let (a, b) = ((u[0] - c2[0]) * s2, (u[1] - c2[1]) * s2);
        let mut r1 = [0.0; 12];
        let mut r2 = [0.0; 12];
        for j in 0..4 {
            r1[j] = x[j];
            r1[8 + j] = -a * x[j];
            r2[4 + j] = x[j];
            r2[8 + j] = -b * x[j];
        }
        for i in 0..12 {
            for j in 0..12 {
                ata[(i, j)] += r1[i] * r1[j] + r2[i] * r2[j];
            }
        }
    }
    let evd = ata.self_adjoint_eigen(faer::Side::Lower).ok()?;
    let s = evd.S().column_vector();
    let k = (0..12).min_by(|&a, &b| s[a].total_cmp(&s[b]))?;
    let u = evd.U();
    let pn: [[f64; 4]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| u[(4 * i + j, k)]));
    // Undo the normalisations: P = T₂⁻¹ · Pn · T₃.
    let t3 = [
        [s3, 0.0, 0.0, -s3 * c3[0]],
        [0.0, s3, 0.0, -s3 * c3[1]],
        [0.0, 0.0, s3, -s3 * c3[2]],
        [0.0, 0.0, 0.0, 1.0],
    ];
    let t2inv = [
        [1.0 / s2, 0.0, c2[0]],
        [0.0, 1.0 / s2, c2[1]],
        [0.0, 0.0, 1.0],
    ];
    let mut pt = [[0.0; 4]; 3];
    for i in 0..3 {
        for j in 0..4 {
            pt[i][j] = (0..4).map(|k| pn[i][k] * t3[k][j]).sum();
        }
    }
    let mut p = [[0.0; 4]; 3];
    for i in 0..3 {
        for j in 0..4 {
            p[i][j] = (0..3).map(|k| t2inv[i][k] * pt[k][j]).sum();
        }
    }
    // The scan in front of the camera: a positive depth.
    let depth = (0..4)
        .map(|j| p[2][j] * [c3[0], c3[1], c3[2], 1.0][j])
        .sum::<f64>();
    if depth < 0.0 {
        p = p.map(|row| row.map(|v| -v));
    }
    p.iter().flatten().all(|v| v.is_finite()).then_some(p)
}

/// P = K·[R | t] (RQ by Gram–Schmidt from the last row), as this project's camera (looking down
/// −z, y up) and the pose of the scan's frame in it; skew and the difference between the two
/// focal lengths (both below 0.1 % for james) are dropped.
pub fn decompose(p: &Projection, width: u32, height: u32) -> Option<(Camera, Pose)> {
    use glam::{DMat3, DVec3};
    let m = |i: usize| DVec3::new(p[i][0], p[i][1], p[i][2]);
    let (m0, m1, m2) = (m(0), m(1), m(2));
    let k22 = m2.length();
    let r2 = m2 / k22;
    let k12 = m1.dot(r2);
    let r1v = m1 - k12 * r2;
    let k11 = r1v.length();
    let r1 = r1v / k11;
    let k02 = m0.dot(r2);
    let k01 = m0.dot(r1);
    let r0v = m0 - k01 * r1 - k02 * r2;
    let k00 = r0v.length();
    let r0 = r0v / k00;
    if !(k00 > 0.0 && k11 > 0.0) {
        return None;
    }
    // A left-handed triple means a mirrored texture: no camera.
    if r0.cross(r1).dot(r2) < 0.0 {
        return None;
    }
    let t_cv = DVec3::new(p[0][3], p[1][3], p[2][3]);
    // K⁻¹·p₃ with K = [[k00, k01, k02], [0, k11, k12], [0, 0, k22]].
    let tz = t_cv.z / k22;
    let ty = (t_cv.y - k12 * tz) / k11;
    let tx = (t_cv.x - k01 * ty - k02 * tz) / k00;
    let (fx, fy) = (k00 / k22, k11 / k22);
    let (cx, cy) = (k02 / k22, k12 / k22);
    let camera = Camera::from_pixels(width, height, 0.5 * (fx + fy), [cx, cy]);
    // OpenCV's camera frame (x right, y down, z forward) to this project's (y up, z backward).
    let flip = DMat3::from_diagonal(DVec3::new(1.0, -1.0, -1.0));
    let r = flip * DMat3::from_cols(r0, r1, r2).transpose();
    let (yaw, pitch, roll) = crate::render::pose::angles(r);
    let t = flip * DVec3::new(tx, ty, tz);
    Some((
        camera,
        Pose {
            yaw,
            pitch,
            roll,
            translation: t.to_array(),
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_camera_and_pose_from_projected_points() {
        let camera = Camera::from_pixels(1200, 1600, 5000.0, [610.0, 790.0]);
        let pose = Pose {
            yaw: 0.4,
            pitch: -0.1,
            roll: 0.05,
            translation: [20.0, -10.0, -1400.0],
        };
        let points: Vec<[f64; 3]> = (0..200)
            .map(|i| {
                let t = i as f64 * 0.37;
                [
                    80.0 * t.sin(),
                    90.0 * (1.7 * t).cos(),
                    40.0 * (0.3 * t).sin(),
                ]
            })
            .collect();
        let mut pixels: Vec<[f64; 2]> = points
            .iter()
            .map(|x| camera.project(pose.apply(*x)).unwrap().0)
            .collect();
        // Two seam vertices with their texel from elsewhere.
        pixels[3] = [10.0, 10.0];
        pixels[50][0] += 40.0;
        let p = robust_dlt(&points, &pixels).unwrap();
        let r = sorted_residuals(&p, &points, &pixels);
        assert!(r[r.len() - 3] < 1e-6, "{:?}", &r[r.len() - 3..]);
        let (c, q) = decompose(&p, 1200, 1600).unwrap();
        assert!((c.focal_px() - 5000.0).abs() < 1e-3, "{c:?}");
        let centre = c.centre_px();
        assert!((centre[0] - 610.0).abs() < 1e-3 && (centre[1] - 790.0).abs() < 1e-3);
        assert!(
            (q.yaw - 0.4).abs() < 1e-8 && (q.pitch + 0.1).abs() < 1e-8,
            "{q:?}"
        );
        assert!((q.roll - 0.05).abs() < 1e-8, "{q:?}");
        for a in 0..3 {
            assert!(
                (q.translation[a] - pose.translation[a]).abs() < 1e-4,
                "{q:?}"
            );
        }
    }
}
