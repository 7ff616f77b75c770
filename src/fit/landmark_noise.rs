//! How far each photo landmark may be from its model vertex's projection, per direction.
//!
//! Most iBUG-68 points are not features but stations on a curve — the jaw line, a brow, the nose
//! bridge, a lid, a lip — spaced along it by eye, so where a point lies *along* its curve differs
//! between annotators and datasets by far more than where it lies *across* it. Measured on
//! menpo3d: after aligning the template's 68 points to james's by their inner 51, the nose tip sits
//! 12 mm lower on james's bridge, the top of the bridge 9 mm higher, the outer brow ends 9–20 mm
//! off along the brows, while the eye and mouth corners agree to 1–3 mm. A fit that trusts the
//! along-curve positions stretches the nose and the brows to match; `bench fit-scans` measured
//! that as the landmark fit landing further from james's scan than the model's mean. So a curve
//! point is uncertain along its curve (the tangent of its neighbours in the photo) and certain
//! across it; the corners (eyes, mouth, nostril wings, chin) are points. The jaw line is also a
//! silhouette in a photo but fixed vertices on the model, so it is uncertain across as well.

/// A landmark's uncertainty in the image: multiples of the fit's σ along a unit direction and
/// across it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Noise {
    pub along: [f64; 2],
    pub scale: [f64; 2],
}

impl Noise {
    pub const ISOTROPIC: Noise = Noise {
        along: [1.0, 0.0],
        scale: [1.0, 1.0],
    };

    /// The whitening rows: residual r ↦ (rows[0]·r, rows[1]·r) is N(0, I).
    pub fn rows(&self, sigma: f64) -> [[f64; 2]; 2] {
        let [a, b] = self.along;
        [
            [a / (sigma * self.scale[0]), b / (sigma * self.scale[0])],
            [-b / (sigma * self.scale[1]), a / (sigma * self.scale[1])],
        ]
    }

    /// ln N(fitted − target; 0, Σ).
    pub fn log_density(&self, fitted: [f64; 2], target: [f64; 2], sigma: f64) -> f64 {
        let r = [fitted[0] - target[0], fitted[1] - target[1]];
        let w = self.rows(sigma).map(|row| row[0] * r[0] + row[1] * r[1]);
        -(2.0 * std::f64::consts::PI * sigma * sigma * self.scale[0] * self.scale[1]).ln()
            - 0.5 * (w[0] * w[0] + w[1] * w[1])
    }

    /// ∂ ln density / ∂ fitted.
    pub fn gradient(&self, fitted: [f64; 2], target: [f64; 2], sigma: f64) -> [f64; 2] {
        let r = [fitted[0] - target[0], fitted[1] - target[1]];
        let rows = self.rows(sigma);
        let w = rows.map(|row| row[0] * r[0] + row[1] * r[1]);
        [0, 1].map(|c| -(w[0] * rows[0][c] + w[1] * rows[1][c]))
    }
}

/// σ multiple along a curve, across the jaw line. On `bench fit-scans` (10 faces, landmark fit
/// with the MAP): along 1 (isotropic) 1.100 ± 0.066 mm, 3: 1.051 ± 0.034, 5: 1.087 ± 0.041 (james's
/// photos 1.14 / 1.42 → 1.05 / 1.00 → 1.11 / 1.01); the jaw's 2 across is for photos, where it
/// is a silhouette (1.068 there, where it is projected vertices: no worse within the spread).
pub const ALONG: f64 = 3.0;
pub const JAW_ACROSS: f64 = 2.0;

/// iBUG-68's curves, in order (closed ones wrap).
const CURVES: [(std::ops::RangeInclusive<usize>, bool); 9] = [
    (0..=16, false),
    (17..=21, false),
    (22..=26, false),
    (27..=30, false),
    (31..=35, false),
    (36..=41, true),
    (42..=47, true),
    (48..=59, true),
    (60..=67, true),
];
/// Points that are features, not stations: eye, mouth and inner-mouth corners, nostril wings,
/// the chin.
const CORNERS: [usize; 11] = [8, 31, 35, 36, 39, 42, 45, 48, 54, 60, 64];

/// Each landmark's noise given their ids and photo positions: iBUG-68 ids "0"–"67" as above,
/// with the tangent taken from the neighbours that are present; any other id is isotropic.
pub fn ibug(ids: &[String], targets: &[[f64; 2]]) -> Vec<Noise> {
    // iBUG number of each landmark ("7", not "07"), and where each number's landmark is.
    let number: Vec<Option<usize>> = ids
        .iter()
        .map(|id| id.parse::<usize>().ok().filter(|i| *id == i.to_string()))
        .collect();
    let mut position = [None; 68];
    for (k, i) in number.iter().enumerate() {
        if let Some(slot) = i.and_then(|i| position.get_mut(i)) {
            *slot = Some(targets[k]);
        }
    }
    let at = |i: usize| position[i];
    number
        .iter()
        .map(|&i| {
            let Some(i) = i else {
                return Noise::ISOTROPIC;
            };
            let Some((curve, closed)) = CURVES.iter().find(|(c, _)| c.contains(&i)) else {
                return Noise::ISOTROPIC;
            };
            let across = if curve.contains(&0) { JAW_ACROSS } else { 1.0 };
            if CORNERS.contains(&i) {
                return Noise {
                    scale: [across; 2],
                    ..Noise::ISOTROPIC
                };
            }
            let (lo, hi) = (*curve.start(), *curve.end());
            let neighbour = |step: isize| {
                let j = i as isize + step;
                if j < lo as isize || j > hi as isize {
                    if !closed {
                        return None;
                    }
                    let n = (hi - lo + 1) as isize;
                    return at((lo as isize + (j - lo as isize).rem_euclid(n)) as usize);
                }
                at(j as usize)
            };
            let here = at(i).unwrap_or([0.0; 2]);
            let (a, b) = match (neighbour(-1), neighbour(1)) {
                (Some(p), Some(n)) => (p, n),
                (None, Some(n)) => (here, n),
                (Some(p), None) => (p, here),
                (None, None) => return Noise::ISOTROPIC,
            };
            let d = [b[0] - a[0], b[1] - a[1]];
            let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
            if len.is_nan() || len <= 1e-9 {
                return Noise::ISOTROPIC;
            }
            Noise {
                along: [d[0] / len, d[1] / len],
                scale: [ALONG.max(across), across],
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_density_is_a_normalised_gaussian_with_its_gradient() {
        let n = Noise {
            along: [0.6, 0.8],
            scale: [3.0, 1.5],
        };
        let (t, s) = ([10.0, 20.0], 2.0);
        // Numerical integral over the plane ≈ 1.
        let mut total = 0.0;
        let h = 0.25;
        for i in -200..200 {
            for j in -200..200 {
                let p = [t[0] + h * i as f64, t[1] + h * j as f64];
                total += n.log_density(p, t, s).exp() * h * h;
            }
        }
        assert!((total - 1.0).abs() < 1e-3, "{total}");
        // Along the direction the σ is 3 × 2, across 1.5 × 2.
        let along = n.log_density([t[0] + 0.6 * 6.0, t[1] + 0.8 * 6.0], t, s);
        let across = n.log_density([t[0] - 0.8 * 3.0, t[1] + 0.6 * 3.0], t, s);
        assert!((along - across).abs() < 1e-12, "{along} vs {across}");
        let p = [13.0, 18.5];
        let g = n.gradient(p, t, s);
        for c in 0..2 {
            let mut a = p;
            let mut b = p;
            a[c] += 1e-6;
            b[c] -= 1e-6;
            let fd = (n.log_density(a, t, s) - n.log_density(b, t, s)) / 2e-6;
            assert!((g[c] - fd).abs() < 1e-6, "{c}: {} vs {fd}", g[c]);
        }
    }

    #[test]
    fn curve_points_slide_along_their_neighbours_and_corners_do_not() {
        let ids: Vec<String> = (0..68).map(|i| i.to_string()).collect();
        // Points on a circle, in order: each curve's tangent is known.
        let targets: Vec<[f64; 2]> = (0..68)
            .map(|i| {
                let t = i as f64 * 0.09;
                [100.0 * t.cos(), 100.0 * t.sin()]
            })
            .collect();
        let n = ibug(&ids, &targets);
        let t = |i: usize| [-(i as f64 * 0.09).sin(), (i as f64 * 0.09).cos()];
        for i in [3, 19, 28, 33] {
            let d = n[i].along[0] * t(i)[0] + n[i].along[1] * t(i)[1];
            assert!(d.abs() > 0.99, "{i}: {:?} vs {:?}", n[i].along, t(i));
            assert!(n[i].scale[0] > n[i].scale[1]);
        }
        assert_eq!(n[36].scale, [1.0, 1.0]);
        assert_eq!(n[3].scale, [ALONG, JAW_ACROSS]);
        assert_eq!(n[8].scale, [JAW_ACROSS; 2]);
        // Ids outside iBUG-68's numbering are isotropic.
        let other = ibug(&["nose".into(), "07".into()], &[[0.0; 2]; 2]);
        assert_eq!(other, vec![Noise::ISOTROPIC; 2]);
    }
}
