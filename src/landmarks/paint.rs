//! Brows, eyes and lips painted on a face mesh at its own iBUG-68 landmarks: the colours a
//! rendered face needs for a face detector trained on photos to read it as one (a textureless
//! rendering has no brows to find). The regions are in the mesh's frontal (x, y) plane, with y up
//! and z towards the viewer.

/// Half the painted brows' height (mm): brows are about 10 mm tall.
pub const BROW_HALF_WIDTH_MM: f64 = 5.0;
pub const IRIS_RADIUS_MM: f64 = 5.5;
const BROW: [f32; 3] = [0.22, 0.15, 0.1];
const IRIS: [f32; 3] = [0.15, 0.1, 0.08];
const SCLERA: [f32; 3] = [0.85, 0.82, 0.8];
const LIPS: [f32; 3] = [0.62, 0.33, 0.33];

/// Per vertex, its paint, or None to keep the skin. `at` gives iBUG landmark `i`'s position.
pub fn features(
    positions: &[[f64; 3]],
    at: &dyn Fn(usize) -> Option<[f64; 3]>,
) -> Vec<Option<[f32; 3]>> {
    let chain =
        |ids: std::ops::RangeInclusive<usize>| -> Vec<[f64; 3]> { ids.filter_map(at).collect() };
    let brows = [chain(17..=21), chain(22..=26)];
    let lips_outer = chain(48..=59);
    let lips_inner = chain(60..=67);
    let eyes = [chain(36..=41), chain(42..=47)];
    positions
        .iter()
        .map(|p| {
            if brows
                .iter()
                .any(|b| near_polyline(*p, b, BROW_HALF_WIDTH_MM))
            {
                Some(BROW)
            } else if let Some(e) = eyes.iter().find(|e| inside_xy(*p, e)) {
                let c = centroid(e);
                let r = (p[0] - c[0]).hypot(p[1] - c[1]);
                Some(if r < IRIS_RADIUS_MM { IRIS } else { SCLERA })
            } else if inside_xy(*p, &lips_outer) && !inside_xy(*p, &lips_inner) {
                Some(LIPS)
            } else {
                None
            }
        })
        .collect()
}

fn centroid(p: &[[f64; 3]]) -> [f64; 3] {
    let n = p.len().max(1) as f64;
    [0, 1, 2].map(|a| p.iter().map(|q| q[a]).sum::<f64>() / n)
}

/// Within `r` of the polyline, in the frontal (x, y) plane.
fn near_polyline(p: [f64; 3], line: &[[f64; 3]], r: f64) -> bool {
    line.windows(2).any(|w| {
        let (a, b) = (w[0], w[1]);
        let d = [b[0] - a[0], b[1] - a[1]];
        let len2 = (d[0] * d[0] + d[1] * d[1]).max(1e-12);
        let t = (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / len2).clamp(0.0, 1.0);
        let q = [a[0] + t * d[0], a[1] + t * d[1]];
        (p[0] - q[0]).hypot(p[1] - q[1]) <= r
    })
}

/// Inside the polygon's outline in the frontal (x, y) plane (even–odd rule); only points in front
/// of its mean depth minus 15 mm, so the back of the head is not painted.
fn inside_xy(p: [f64; 3], poly: &[[f64; 3]]) -> bool {
    if poly.len() < 3 || p[2] < centroid(poly)[2] - 15.0 {
        return false;
    }
    let mut inside = false;
    let mut j = poly.len() - 1;
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[j]);
        if (a[1] > p[1]) != (b[1] > p[1])
            && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0]
        {
            inside = !inside;
        }
        j = i;
    }
    inside
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat face with brows at y = 40, eyes around y = 25 and lips around y = −30: each region
    /// gets its paint, the cheek none.
    #[test]
    fn each_feature_is_painted_where_its_landmarks_are() {
        let mut lm = [[0.0f64; 3]; 68];
        for (k, i) in (17..=21).enumerate() {
            lm[i] = [-50.0 + 8.0 * k as f64, 40.0, 0.0];
        }
        for (k, i) in (22..=26).enumerate() {
            lm[i] = [18.0 + 8.0 * k as f64, 40.0, 0.0];
        }
        let ring = |c: [f64; 2], r: [f64; 2], n: usize, k: usize| {
            let t = std::f64::consts::TAU * k as f64 / n as f64;
            [c[0] + r[0] * t.cos(), c[1] + r[1] * t.sin(), 0.0]
        };
        for k in 0..6 {
            lm[36 + k] = ring([-30.0, 25.0], [15.0, 8.0], 6, k);
            lm[42 + k] = ring([30.0, 25.0], [15.0, 8.0], 6, k);
        }
        for k in 0..12 {
            lm[48 + k] = ring([0.0, -30.0], [25.0, 10.0], 12, k);
        }
        for k in 0..8 {
            lm[60 + k] = ring([0.0, -30.0], [18.0, 3.0], 8, k);
        }
        let at = |i: usize| Some(lm[i]);
        let p = features(
            &[
                [-34.0, 41.0, 0.0],
                [-30.0, 25.0, 0.0],
                [-42.0, 25.0, 0.0],
                [0.0, -37.0, 0.0],
                [0.0, -30.0, 0.0],
                [50.0, -5.0, 0.0],
            ],
            &at,
        );
        assert_eq!(
            p,
            vec![Some(BROW), Some(IRIS), Some(SCLERA), Some(LIPS), None, None]
        );
    }
}
