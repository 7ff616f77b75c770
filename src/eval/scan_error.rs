//! A reconstructed face against the person's own scan, as the NoW benchmark measures it (Sanyal
//! et al. 2019): the scan is put on the reconstruction by a similarity from their corresponding
//! landmarks, then by ICP with scale on the scan's points within `radius` of its nose tip; the
//! error is each of those points' distance to the reconstructed surface, in the scan's units.
//! Scale is free because one photo cannot tell a face's size (a face k times larger and k times
//! farther makes the same picture); what is left is the shape.

use crate::closest_point::SurfaceIndex;
use crate::error::{Error, Result};
use crate::mesh::TriangleMesh;
use crate::similarity::{self, Similarity};

/// NoW's crop: scan points within 95 mm of the nose tip.
pub const RADIUS_MM: f64 = 95.0;
/// ICP rounds; the alignment has settled well before (its change is below 1 µm after ~20).
const ICP_ROUNDS: usize = 40;

#[derive(Clone, Debug, PartialEq)]
pub struct ScanError {
    pub median_mm: f64,
    pub mean_mm: f64,
    /// Scan points measured.
    pub points: usize,
    /// The scale the scan was given to fit the reconstruction.
    pub scale: f64,
}

/// The scan's points near its nose tip, as the error measures them.
pub struct Scan {
    points: Vec<[f64; 3]>,
    landmarks: Vec<[f64; 3]>,
}

impl Scan {
    /// `landmarks` in the order the reconstruction's will be given; `nose_tip` among them.
    pub fn new(mesh: &TriangleMesh, landmarks: &[[f64; 3]], nose_tip: usize) -> Result<Scan> {
        let Some(&tip) = landmarks.get(nose_tip) else {
            return Err(Error::msg(format!(
                "scan error: nose tip landmark {nose_tip} of {} landmarks",
                landmarks.len()
            )));
        };
        let points: Vec<[f64; 3]> = mesh
            .positions
            .iter()
            .copied()
            .filter(|p| dist(*p, tip) <= RADIUS_MM)
            .collect();
        if points.len() < 3 || landmarks.len() < 3 {
            return Err(Error::msg(format!(
                "scan error: {} scan points within {RADIUS_MM} mm of the nose tip and {} landmarks; too few to align",
                points.len(),
                landmarks.len()
            )));
        }
        Ok(Scan {
            points,
            landmarks: landmarks.to_vec(),
        })
    }

    /// The error of `reconstruction`, whose landmarks (same order as the scan's) are `landmarks`.
    pub fn error(
        &self,
        reconstruction: &TriangleMesh,
        landmarks: &[[f64; 3]],
    ) -> Result<ScanError> {
        Ok(self.align(reconstruction, landmarks)?.1)
    }

    /// The scan's points near the nose tip, as the error measures them (scan frame).
    pub fn points(&self) -> &[[f64; 3]] {
        &self.points
    }

    /// The alignment the error is measured after (scan frame → reconstruction's), and the error.
    pub fn align(
        &self,
        reconstruction: &TriangleMesh,
        landmarks: &[[f64; 3]],
    ) -> Result<(Similarity, ScanError)> {
        if landmarks.len() != self.landmarks.len() {
            return Err(Error::msg(format!(
                "scan error: {} reconstruction landmarks for {} scan landmarks",
                landmarks.len(),
                self.landmarks.len()
            )));
        }
        let surface = SurfaceIndex::new(reconstruction)?;
        let mut t = similarity::similarity(&self.landmarks, landmarks)?;
        for _ in 0..ICP_ROUNDS {
            let moved: Vec<[f64; 3]> = self
                .points
                .iter()
                .map(|p| similarity::apply(&t, *p))
                .collect();
            let hits = surface.closest_all(&moved);
            let to: Vec<[f64; 3]> = hits.iter().map(|h| h.point).collect();
            let next = similarity::similarity(&self.points, &to)?;
            let change = self
                .points
                .iter()
                .map(|p| dist(similarity::apply(&next, *p), similarity::apply(&t, *p)))
                .fold(0.0, f64::max);
            t = next;
            if change < 1e-4 {
                break;
            }
        }
        Ok((t, measure(&surface, &self.points, &t)))
    }
}

fn measure(surface: &SurfaceIndex, points: &[[f64; 3]], t: &Similarity) -> ScanError {
    let moved: Vec<[f64; 3]> = points.iter().map(|p| similarity::apply(t, *p)).collect();
    // Distances in the reconstruction's frame, brought back to the scan's units.
    let mut d: Vec<f64> = surface
        .closest_all(&moved)
        .iter()
        .map(|h| h.distance / t.1)
        .collect();
    d.sort_by(f64::total_cmp);
    let n = d.len();
    let median = if n % 2 == 1 {
        d[n / 2]
    } else {
        0.5 * (d[n / 2 - 1] + d[n / 2])
    };
    ScanError {
        median_mm: median,
        mean_mm: d.iter().sum::<f64>() / n as f64,
        points: n,
        scale: t.1,
    }
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bumpy height field z = h(x, y) over ±120 mm, its nose tip at the origin's bump.
    fn face(n: usize, bump: f64) -> TriangleMesh {
        let mut positions = vec![];
        for j in 0..n {
            for i in 0..n {
                let (x, y) = (
                    -120.0 + 240.0 * i as f64 / (n - 1) as f64,
                    -120.0 + 240.0 * j as f64 / (n - 1) as f64,
                );
                let z = 30.0 * (-(x * x + y * y) / 800.0).exp() + bump * (x / 25.0).sin();
                positions.push([x, y, z]);
            }
        }
        TriangleMesh::new(positions, crate::mesh::grid_triangles(n)).unwrap()
    }

    fn landmarks(m: &TriangleMesh) -> Vec<[f64; 3]> {
        // The bump's tip and points around it (grid vertices, so they lie on the surface).
        let n = (m.positions.len() as f64).sqrt() as usize;
        let c = n / 2;
        [
            (c, c),
            (c - 8, c),
            (c + 8, c),
            (c, c - 8),
            (c, c + 10),
            (c - 5, c + 6),
        ]
        .iter()
        .map(|&(i, j)| m.positions[j * n + i])
        .collect()
    }

    #[test]
    fn a_moved_and_scaled_copy_has_no_error_and_a_different_shape_has_its_offset() {
        let scan = face(81, 0.0);
        let lm = landmarks(&scan);
        let s = Scan::new(&scan, &lm, 0).unwrap();
        // The reconstruction: the same surface, 1.1× larger, turned and moved.
        let t: Similarity = (
            similarity::rotation([0.3, 1.0, 0.2], 0.4),
            1.1,
            [5.0, -3.0, 700.0],
        );
        let rec = scan.transformed(|p| similarity::apply(&t, p));
        let e = s.error(&rec, &landmarks(&rec)).unwrap();
        assert!(e.median_mm < 1e-3 && e.mean_mm < 1e-3, "{e:?}");
        // The flanks are nearly flat, so points may slide on them: the scale within 2 %.
        assert!((e.scale - 1.1).abs() < 0.022, "{e:?}");
        // A surface 2 mm in front everywhere: after ICP (free translation) the offset is taken
        // up; a ripple of ±3 mm cannot be, and its mean distance is near its mean |amplitude|.
        let rippled = face(81, 3.0);
        let e = s.error(&rippled, &landmarks(&rippled)).unwrap();
        assert!(e.mean_mm > 1.0 && e.mean_mm < 3.0, "{e:?}");
        assert!(e.points > 1000, "{e:?}");
    }

    #[test]
    fn too_few_points_or_mismatched_landmarks_are_errors() {
        let scan = face(21, 0.0);
        let lm = landmarks(&scan);
        assert!(Scan::new(&scan, &lm, 9).is_err());
        let s = Scan::new(&scan, &lm, 0).unwrap();
        assert!(s.error(&scan, &lm[..4]).is_err());
    }
}
