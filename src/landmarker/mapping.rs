//! Which point of a model each of MediaPipe's 468 points is, and the model's iBUG-68 landmarks
//! as fixed weighted sums of them. MediaPipe's points are vertices of its own canonical mesh,
//! which neither of its packages ships, so a model's mapping is measured, not looked up:
//! `fit::dense_mapping` renders the model's faces, runs the landmarker on them, and takes for each
//! point the reference vertex its detections land on (the spread of those landings is the point's
//! uncertainty). This file is that measurement, written as JSON beside the model.

use crate::error::Error;
use crate::Result;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One MediaPipe point on the model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// The reference vertex nearest the point's median landing.
    pub vertex: u32,
    /// RMS distance of the landings from their median, mm: how consistently the point lands.
    pub spread_mm: f64,
    /// Renderings whose detection gave this point a landing on the face.
    pub hits: usize,
}

/// An iBUG-68 landmark as a weighted sum of MediaPipe points (weights sum to 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Combination {
    pub id: String,
    pub terms: Vec<(usize, f64)>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mapping {
    /// The model it was measured on (as given).
    pub model: String,
    /// The model file's SHA-256 (absent in mappings written before it was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model_sha256: Option<String>,
    pub renderings: usize,
    /// One per MediaPipe point; None where no rendering landed it on the face.
    pub points: Vec<Option<Point>>,
    pub ibug: Vec<Combination>,
}

impl Mapping {
    pub fn read(path: &Path) -> Result<Mapping> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::file(path, e))?;
        let m: Mapping = serde_json::from_str(&text)
            .map_err(|e| Error::file(path, format!("not a landmark mapping: {e}")))?;
        m.check().map_err(|e| Error::file(path, e))?;
        Ok(m)
    }

    pub fn write(&self, path: &Path) -> Result<()> {
        crate::output::write_atomic(path, |tmp| {
            std::fs::write(tmp, self.to_json()).map_err(|e| Error::file(tmp, e))
        })
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("plain data serialises")
    }

    /// Why this mapping is not that of the model file with SHA-256 `model_sha256` (None: it is,
    /// or it does not say).
    pub fn other_model(&self, model_sha256: &str) -> Option<String> {
        match &self.model_sha256 {
            Some(s) if s != model_sha256 => Some(format!(
                "measured on another model file than this one (sha256 {}…, this one's {}…)",
                &s[..s.len().min(12)],
                &model_sha256[..model_sha256.len().min(12)]
            )),
            _ => None,
        }
    }

    fn check(&self) -> std::result::Result<(), String> {
        if self.points.len() != super::NUM_LANDMARKS {
            return Err(format!(
                "{} points, MediaPipe's face mesh has {}",
                self.points.len(),
                super::NUM_LANDMARKS
            ));
        }
        for c in &self.ibug {
            let sum: f64 = c.terms.iter().map(|t| t.1).sum();
            if c.terms.is_empty()
                || (sum - 1.0).abs() > 1e-6
                || c.terms.iter().any(|t| t.0 >= self.points.len())
            {
                return Err(format!(
                    "landmark '{}': its weights must name MediaPipe points and sum to 1",
                    c.id
                ));
            }
        }
        Ok(())
    }

    /// The iBUG landmarks from one face's 468 points (photo pixels): (id, [x, y]).
    pub fn ibug(&self, points: &[[f32; 3]]) -> Vec<(String, [f64; 2])> {
        self.ibug
            .iter()
            .filter_map(|c| {
                let mut p = [0.0; 2];
                for &(i, w) in &c.terms {
                    let q = points.get(i)?;
                    p[0] += w * q[0] as f64;
                    p[1] += w * q[1] as f64;
                }
                Some((c.id.clone(), p))
            })
            .collect()
    }

    /// Weights that write `target` as an affine combination of the `k` nearest `centres`
    /// (None where a point has none): least squares with a small pull towards equal weights,
    /// so nearly collinear neighbours do not get huge opposite weights.
    pub fn combination(
        target: [f64; 3],
        centres: &[Option<[f64; 3]>],
        k: usize,
    ) -> Vec<(usize, f64)> {
        let mut near: Vec<(usize, f64)> = centres
            .iter()
            .enumerate()
            .filter_map(|(i, c)| {
                let c = (*c)?;
                Some((i, (0..3).map(|a| (c[a] - target[a]).powi(2)).sum::<f64>()))
            })
            .collect();
        near.sort_by(|a, b| a.1.total_cmp(&b.1));
        near.truncate(k);
        let n = near.len();
        if n == 0 {
            return vec![];
        }
        // Minimise |Σ wⱼ cⱼ − t|² + λ Σ (wⱼ − 1/n)² subject to Σ wⱼ = 1 (KKT system).
        let scale = near.iter().map(|t| t.1).fold(0.0, f64::max).max(1e-12);
        let lambda = 1e-2 * scale;
        let c: Vec<[f64; 3]> = near.iter().map(|&(i, _)| centres[i].unwrap()).collect();
        let m = n + 1;
        let mut a = vec![vec![0.0; m]; m];
        let mut b = vec![0.0; m];
        for i in 0..n {
            for j in 0..n {
                a[i][j] = 2.0 * (0..3).map(|x| c[i][x] * c[j][x]).sum::<f64>();
            }
            a[i][i] += 2.0 * lambda;
            a[i][n] = 1.0;
            a[n][i] = 1.0;
            b[i] = 2.0 * (0..3).map(|x| c[i][x] * target[x]).sum::<f64>() + 2.0 * lambda / n as f64;
        }
        b[n] = 1.0;
        let w = solve(a, b).unwrap_or_else(|| vec![1.0 / n as f64; m]);
        near.iter().zip(w).map(|(&(i, _), w)| (i, w)).collect()
    }
}

/// The solution of the small dense system a·x = b (LU with partial pivoting); None when it is
/// singular (a non-finite solution).
pub fn solve(a: Vec<Vec<f64>>, b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    let m = faer::Mat::<f64>::from_fn(n, n, |i, j| a[i][j]);
    let rhs = faer::Mat::<f64>::from_fn(n, 1, |i, _| b[i]);
    let x = faer::linalg::solvers::Solve::solve(&m.partial_piv_lu(), &rhs);
    let out: Vec<f64> = (0..n).map(|i| x[(i, 0)]).collect();
    out.iter().all(|v| v.is_finite()).then_some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A point inside a triangle of centres is their barycentric combination; the weights sum
    /// to one and reproduce it.
    #[test]
    fn a_point_between_centres_is_their_weighted_sum() {
        let centres = vec![
            Some([0.0, 0.0, 0.0]),
            Some([10.0, 0.0, 0.0]),
            None,
            Some([0.0, 10.0, 0.0]),
            Some([50.0, 50.0, 0.0]),
        ];
        let t = [2.0, 3.0, 0.0];
        let w = Mapping::combination(t, &centres, 3);
        let ids: Vec<usize> = w.iter().map(|x| x.0).collect();
        assert_eq!(ids, vec![0, 3, 1], "nearest first");
        let sum: f64 = w.iter().map(|x| x.1).sum();
        assert!((sum - 1.0).abs() < 1e-9);
        let p = w.iter().fold([0.0; 3], |p, &(i, wi)| {
            let c = centres[i].unwrap();
            [p[0] + wi * c[0], p[1] + wi * c[1], p[2] + wi * c[2]]
        });
        for a in 0..3 {
            assert!((p[a] - t[a]).abs() < 0.2, "{p:?} vs {t:?}");
        }
    }

    #[test]
    fn applying_a_mapping_and_reading_a_bad_one() {
        let mut m = Mapping {
            model: "m.h5".into(),
            model_sha256: None,
            renderings: 1,
            points: vec![None; super::super::NUM_LANDMARKS],
            ibug: vec![Combination {
                id: "30".into(),
                terms: vec![(1, 0.25), (4, 0.75)],
            }],
        };
        let mut pts = vec![[0.0f32; 3]; super::super::NUM_LANDMARKS];
        pts[1] = [4.0, 8.0, 0.0];
        pts[4] = [8.0, 0.0, 0.0];
        assert_eq!(m.ibug(&pts), vec![("30".to_string(), [7.0, 2.0])]);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("map.json");
        m.write(&path).unwrap();
        assert_eq!(Mapping::read(&path).unwrap(), m);
        m.ibug[0].terms[0].1 = 0.5;
        m.write(&path).unwrap();
        let e = Mapping::read(&path).unwrap_err().to_string();
        assert!(e.contains("map.json") && e.contains("sum to 1"), "{e}");
    }
}
