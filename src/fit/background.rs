//! Which pixels of the fitting image model the background: those outside the landmarks' convex
//! hull, grown about its centroid. The likelihood's background density is the photo's own colour
//! histogram; built from every pixel, the face's own skin fills its densest bins, and a face pixel
//! then scores below the background even where the rendering matches it exactly. Measured on a
//! `bench fit` face (yaw 34°, target = the truth's own rendering): 79 % of the true face pixels had
//! a negative term, and the fit gained by uncovering 15812 of them.

/// How far the hull grows about its centroid: the iBUG-68 hull ends at the brows and the jaw
/// line, and the forehead and cheeks beyond it are face too.
pub const GROW: f64 = 1.3;

/// Per pixel of a `width` × `height` image (row-major), true where it is outside the grown hull
/// of `points` (pixel coordinates). All true when the points span no area.
pub fn outside_face(points: &[[f64; 2]], width: usize, height: usize) -> Vec<bool> {
    let hull = convex_hull(points);
    if hull.len() < 3 {
        return vec![true; width * height];
    }
    let n = hull.len() as f64;
    let c = hull
        .iter()
        .fold([0.0; 2], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
    let grown: Vec<[f64; 2]> = hull
        .iter()
        .map(|p| [c[0] + GROW * (p[0] - c[0]), c[1] + GROW * (p[1] - c[1])])
        .collect();
    (0..width * height)
        .map(|i| {
            let q = [(i % width) as f64 + 0.5, (i / width) as f64 + 0.5];
            !inside(&grown, q)
        })
        .collect()
}

fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Andrew's monotone chain, counter-clockwise (in x-right, y-up terms), no collinear points.
fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = points
        .iter()
        .copied()
        .filter(|q| q[0].is_finite() && q[1].is_finite())
        .collect();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// Inside or on a convex polygon given in either orientation.
fn inside(poly: &[[f64; 2]], q: [f64; 2]) -> bool {
    let mut sign = 0.0f64;
    for k in 0..poly.len() {
        let c = cross(poly[k], poly[(k + 1) % poly.len()], q);
        if c != 0.0 {
            if sign != 0.0 && c.signum() != sign {
                return false;
            }
            sign = c.signum();
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_a_square_with_inner_points_grows_about_its_centre() {
        let pts = [
            [10.0, 10.0],
            [30.0, 10.0],
            [30.0, 30.0],
            [10.0, 30.0],
            [20.0, 20.0],
            [15.0, 25.0],
        ];
        assert_eq!(convex_hull(&pts).len(), 4);
        let out = outside_face(&pts, 40, 40);
        // Grown by 1.3 about (20, 20): the square spans 7 … 33.
        let at = |x: usize, y: usize| out[y * 40 + x];
        assert!(!at(20, 20) && !at(7, 7) && !at(32, 32));
        assert!(at(6, 20) && at(33, 20) && at(20, 33) && at(0, 0));
        assert_eq!(out.iter().filter(|&&o| !o).count(), 26 * 26);
        // Collinear points span nothing: every pixel is background.
        assert!(outside_face(&[[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]], 5, 5)
            .iter()
            .all(|&o| o));
    }
}
