//! The landmarker's 468 points as fit landmarks: point `i` is the photo landmark `mp:i`, its vertex
//! the one the model's mapping measured for it, and its noise grows with how consistently it
//! landed there (the mapping's spread, in mm, turned into pixels at the face's scale in the image).

use super::landmark_noise::Noise;
use crate::landmarker::mapping::Mapping;

/// MediaPipe's face oval (`face_mesh_connections.py`'s FACEMESH_FACE_OVAL): the silhouette.
pub const FACE_OVAL: [usize; 36] = [
    10, 338, 297, 332, 284, 251, 389, 356, 454, 323, 361, 288, 397, 365, 379, 378, 400, 377, 152,
    148, 176, 149, 150, 136, 172, 58, 132, 93, 234, 127, 162, 21, 54, 103, 67, 109,
];

/// The photo landmark id of MediaPipe point `i`.
pub fn id(i: usize) -> String {
    format!("mp:{i}")
}

fn index(id: &str) -> Option<usize> {
    id.strip_prefix("mp:")?.parse().ok()
}

/// The landmarker's points (photo pixels) as photo landmarks, those the mapping has a vertex for.
pub fn landmarks(points: &[[f32; 3]], mapping: &Mapping) -> Vec<(String, [f64; 2])> {
    points
        .iter()
        .enumerate()
        .filter(|(i, _)| mapping.points.get(*i).is_some_and(|p| p.is_some()))
        .map(|(i, p)| (id(i), [p[0] as f64, p[1] as f64]))
        .collect()
}

/// The mapping's vertex for each `mp:i` id, `vertices` kept for the others.
pub fn vertices(ids: &[String], vertices: Vec<Option<u32>>, mapping: &Mapping) -> Vec<Option<u32>> {
    ids.iter()
        .zip(vertices)
        .map(|(id, v)| match index(id) {
            Some(i) => mapping
                .points
                .get(i)
                .and_then(|p| p.as_ref())
                .map(|p| p.vertex),
            None => v,
        })
        .collect()
}

/// Pixels per mm of a face whose model points `model` (mm) appear at `image` (px): the ratio of
/// their RMS distances from their centroids, x and y only (the face seen roughly frontally).
pub fn pixels_per_mm(model: &[[f64; 3]], image: &[[f64; 2]]) -> f64 {
    let n = model.len().min(image.len()) as f64;
    let rms = |pts: &mut dyn Iterator<Item = [f64; 2]>| {
        let v: Vec<[f64; 2]> = pts.collect();
        let c = [0, 1].map(|a| v.iter().map(|p| p[a]).sum::<f64>() / n);
        (v.iter()
            .map(|p| (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2))
            .sum::<f64>()
            / n)
            .sqrt()
    };
    let m = rms(&mut model.iter().map(|p| [p[0], p[1]]));
    let i = rms(&mut image.iter().copied());
    if m > 0.0 {
        i / m
    } else {
        1.0
    }
}

/// How a dense point's noise follows its spread (σᵢ² = σ² + (SPREAD · spreadᵢ · px/mm)²) and how
/// much all of them are tempered (σᵢ × TEMPER: neighbouring points' errors go together, so 468
/// points are not 468 independent observations). Measured on `bench fit-scans --detected`
/// (landmark fits, 10 faces, mm from the scans, Xeon; the 68 alone: 1.216, james's photos
/// 0.836 / 0.767):
///
/// | spread × | temper | mean | james's photos |
/// |---|---|---|---|
/// | 1 | 2 | 1.178 | 0.851 / 0.753 |
/// | **2** | **2** | **1.181** | **0.798 / 0.743** |
/// | 2 | 3 | 1.189 | 0.812 / 0.759 |
///
/// Untempered (1, 1) and the dense points without the 68 were worse than the 68 alone on the
/// FaceKit's own model (`datasets::facekit_model`) fitted to james's four faces.
pub const SPREAD: f64 = 2.0;
pub const TEMPER: f64 = 2.0;

/// `noise` of each `mp:i` landmark widened by its spread ([`SPREAD`], [`TEMPER`]), as a multiple
/// of σ.
pub fn widen(ids: &[String], noise: &mut [Noise], mapping: &Mapping, sigma: f64, px_per_mm: f64) {
    widen_by(ids, noise, mapping, sigma, px_per_mm, SPREAD, TEMPER)
}

fn widen_by(
    ids: &[String],
    noise: &mut [Noise],
    mapping: &Mapping,
    sigma: f64,
    px_per_mm: f64,
    k: f64,
    temper: f64,
) {
    for (id, n) in ids.iter().zip(noise) {
        let Some(p) = index(id).and_then(|i| mapping.points.get(i)?.as_ref()) else {
            continue;
        };
        let s = (sigma * sigma + (k * p.spread_mm * px_per_mm).powi(2)).sqrt() / sigma;
        n.scale = [temper * s; 2];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::landmarker::mapping::Point;

    fn mapping() -> Mapping {
        let mut points = vec![None; crate::landmarker::NUM_LANDMARKS];
        points[3] = Some(Point {
            vertex: 7,
            spread_mm: 0.0,
            hits: 1,
        });
        points[5] = Some(Point {
            vertex: 9,
            spread_mm: 3.0,
            hits: 1,
        });
        Mapping {
            model: "m".into(),
            model_sha256: None,
            renderings: 1,
            points,
            ibug: vec![],
        }
    }

    #[test]
    fn points_become_landmarks_on_their_vertices_with_their_spread() {
        let m = mapping();
        let pts: Vec<[f32; 3]> = (0..468).map(|i| [i as f32, 2.0 * i as f32, 0.0]).collect();
        let l = landmarks(&pts, &m);
        assert_eq!(l, vec![(id(3), [3.0, 6.0]), (id(5), [5.0, 10.0])]);
        let ids = vec![id(3), "30".to_string(), id(5), id(4)];
        let v = vertices(&ids, vec![None, Some(1), None, Some(2)], &m);
        assert_eq!(v, vec![Some(7), Some(1), Some(9), None]);
        // A face twice its size in millimetres is two pixels per mm.
        let model = [[0.0, 0.0, 5.0], [10.0, 0.0, 0.0], [0.0, 20.0, 1.0]];
        let image = [[50.0, 50.0], [70.0, 50.0], [50.0, 90.0]];
        assert!((pixels_per_mm(&model, &image) - 2.0).abs() < 1e-12);
        let mut noise = vec![Noise::ISOTROPIC; 4];
        widen_by(&ids, &mut noise, &m, 4.0, 2.0, 1.0, 1.5);
        assert_eq!(noise[0].scale, [1.5; 2], "no spread: only the temper");
        assert_eq!(noise[1], Noise::ISOTROPIC, "not a dense point");
        // σ² = 4² + (3 mm · 2 px/mm)² = 52.
        let s = 1.5 * 52f64.sqrt() / 4.0;
        assert!((noise[2].scale[0] - s).abs() < 1e-12 && (noise[2].scale[1] - s).abs() < 1e-12);
        assert_eq!(noise[3], Noise::ISOTROPIC, "no vertex in the mapping");
    }
}
