//! What the 3D view draws: meshes (each with its own camera-space shift, so that two meshes can
//! sit side by side or one can win ties in an overlay) and landmark markers.

use crate::camera::Frame;

/// Colour of meshes without colours of their own (sRGB, as the library's pictures use).
pub const GREY: f32 = facemorph::render::preview::GREY;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Item {
    pub positions: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
    /// sRGB in [0, 1] per vertex; grey when absent.
    pub colours: Option<Vec<[f32; 3]>>,
    /// Added in camera space after the view rotation (same units as the positions).
    pub shift: [f64; 3],
}

impl Item {
    pub fn new(
        positions: Vec<[f64; 3]>,
        triangles: Vec<[u32; 3]>,
        colours: Option<Vec<[f32; 3]>>,
    ) -> Self {
        Item {
            positions,
            triangles,
            colours,
            shift: [0.0; 3],
        }
    }

    /// Area-weighted vertex normals (zero for unused vertices; the shader normalises).
    pub fn normals(&self) -> Vec<[f32; 3]> {
        let mut n = vec![[0.0f64; 3]; self.positions.len()];
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| self.positions[i as usize]);
            let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
            let f = [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ];
            if f.iter().all(|x| x.is_finite()) {
                for &i in t {
                    for k in 0..3 {
                        n[i as usize][k] += f[k];
                    }
                }
            }
        }
        n.iter().map(|v| v.map(|x| x as f32)).collect()
    }
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scene {
    pub items: Vec<Item>,
    /// Landmark positions (same coordinates as the items).
    pub markers: Vec<[f64; 3]>,
}

impl Scene {
    pub fn single(item: Item) -> Scene {
        Scene {
            items: vec![item],
            markers: Vec::new(),
        }
    }

    /// `a` where both surfaces coincide: it is drawn 0.2% of the scene's radius nearer to the
    /// camera, so `b` shows only where it lies in front of `a` by more (no z-fighting).
    pub fn overlay(mut a: Item, b: Item) -> Scene {
        let r = Frame::fit(a.positions.iter().chain(&b.positions)).radius;
        a.shift = [0.0, 0.0, 0.002 * r];
        Scene {
            items: vec![a, b],
            markers: Vec::new(),
        }
    }

    /// `a` on the left, `b` on the right, whatever the orbit: the shift is in camera space.
    /// Each moves by its own bounding radius about the common centre plus a 5% gap.
    pub fn side_by_side(mut a: Item, mut b: Item) -> Scene {
        let radius = |i: &Item| Frame::fit(i.positions.iter()).radius;
        let (ra, rb) = (radius(&a), radius(&b));
        a.shift = [-1.05 * ra, 0.0, 0.0];
        b.shift = [1.05 * rb, 0.0, 0.0];
        Scene {
            items: vec![a, b],
            markers: Vec::new(),
        }
    }

    /// A sphere around everything drawn, shifts included.
    pub fn frame(&self) -> Frame {
        let base = Frame::fit(self.items.iter().flat_map(|i| i.positions.iter()));
        let extra = self
            .items
            .iter()
            .map(|i| i.shift.iter().map(|s| s * s).sum::<f64>().sqrt())
            .fold(0.0, f64::max);
        Frame {
            centre: base.centre,
            radius: base.radius + extra,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normals_point_out_of_a_counter_clockwise_triangle() {
        let i = Item::new(
            vec![
                [0.0, 0.0, 0.0],
                [2.0, 0.0, 0.0],
                [0.0, 3.0, 0.0],
                [9.0, 9.0, 9.0],
            ],
            vec![[0, 1, 2]],
            None,
        );
        let n = i.normals();
        assert_eq!(n[0], [0.0, 0.0, 6.0]);
        assert_eq!(n[3], [0.0, 0.0, 0.0]);
    }

    #[test]
    fn side_by_side_frame_holds_both_meshes() {
        let a = Item::new(vec![[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]], vec![], None);
        let s = Scene::side_by_side(a.clone(), a);
        assert_eq!(s.items[0].shift, [-1.05, 0.0, 0.0]);
        assert!((s.frame().radius - 2.05).abs() < 1e-12);
    }
}
