//! A kd-tree over points, for the nearest boundary vertex of every target vertex (the boundary of
//! a scan has thousands of vertices: brute force would be quadratic).

use glam::DVec3;

/// Stored implicitly: each subslice's median (along the depth's axis) is its root.
pub(super) struct KdTree {
    points: Vec<DVec3>,
}

impl KdTree {
    pub(super) fn new(points: impl IntoIterator<Item = [f64; 3]>) -> Self {
        fn build(pts: &mut [DVec3], depth: usize) {
            if pts.len() <= 1 {
                return;
            }
            let axis = depth % 3;
            let mid = pts.len() / 2;
            pts.select_nth_unstable_by(mid, |a, b| a[axis].total_cmp(&b[axis]));
            let (l, r) = pts.split_at_mut(mid);
            build(l, depth + 1);
            build(&mut r[1..], depth + 1);
        }
        let mut points: Vec<DVec3> = points.into_iter().map(DVec3::from).collect();
        build(&mut points, 0);
        KdTree { points }
    }

    pub(super) fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Squared distance to the nearest point (+inf for an empty tree).
    pub(super) fn nearest_d2(&self, q: [f64; 3]) -> f64 {
        fn search(pts: &[DVec3], q: DVec3, depth: usize, best: &mut f64) {
            if pts.is_empty() {
                return;
            }
            let axis = depth % 3;
            let mid = pts.len() / 2;
            *best = best.min(q.distance_squared(pts[mid]));
            let diff = q[axis] - pts[mid][axis];
            let (near, far) = if diff < 0.0 {
                (&pts[..mid], &pts[mid + 1..])
            } else {
                (&pts[mid + 1..], &pts[..mid])
            };
            search(near, q, depth + 1, best);
            if diff * diff < *best {
                search(far, q, depth + 1, best);
            }
        }
        let mut best = f64::INFINITY;
        search(&self.points, q.into(), 0, &mut best);
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kd_tree_matches_brute_force() {
        let mut s = 12345u64;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64) / ((1u64 << 53) as f64) * 100.0
        };
        let pts: Vec<[f64; 3]> = (0..500).map(|_| [next(), next(), next()]).collect();
        let tree = KdTree::new(pts.iter().copied());
        for _ in 0..200 {
            let q = [next() - 20.0, next(), next() + 10.0];
            let brute = pts
                .iter()
                .map(|&p| DVec3::from(q).distance_squared(p.into()))
                .fold(f64::INFINITY, f64::min);
            assert_eq!(tree.nearest_d2(q), brute);
        }
        assert_eq!(KdTree::new([]).nearest_d2([0.0; 3]), f64::INFINITY);
    }
}
