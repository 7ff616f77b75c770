//! What each kind of document draws in the 3D view, given the coefficients, colouring and layout.

use super::{Colouring, Layout, Viewer};
use crate::doc::Document;
use crate::scene::{Item, Scene, GREY};
use facemorph::render::colormap::heat;

/// Registrations without a heat map: a light blue that stands apart from the grey target.
const REGISTRATION_BLUE: [f32; 3] = [0.55, 0.7, 0.9];

impl Viewer {
    /// The meshes and markers to draw for the current document and state.
    pub fn build_scene(&self) -> Option<Scene> {
        let heat_on = self.colouring == Colouring::Heat;
        match self.doc.as_ref()? {
            Document::Model(m) => {
                let (pos, colours) = m.instance(&self.alphas);
                let colours = if heat_on {
                    let max = m.shape_sd.iter().cloned().fold(0.0, f64::max).max(1e-12);
                    Some(m.shape_sd.iter().map(|&s| heat(s, max)).collect())
                } else {
                    colours
                };
                Some(Scene::single(Item::new(
                    pos,
                    m.reference.triangles.clone(),
                    colours,
                )))
            }
            Document::Mesh(m) => {
                let colours = m
                    .mesh
                    .colors
                    .as_ref()
                    .map(|c| c.iter().map(|c| [c[0], c[1], c[2]]).collect());
                let mut s = Scene::single(Item::new(
                    m.mesh.positions.clone(),
                    m.mesh.triangles.clone(),
                    colours,
                ));
                if self.show_landmarks {
                    if let Some((_, lms)) = &m.landmarks {
                        s.markers = lms.iter().map(|l| l.point).collect();
                    }
                }
                Some(s)
            }
            // A fit shows its photo and rendering as images, not a 3D scene.
            Document::Fit(_) => None,
            Document::Registration(r) => {
                let target =
                    Item::new(r.target.positions.clone(), r.target.triangles.clone(), None);
                let reg_colours = if heat_on {
                    r.distances
                        .iter()
                        .map(|&d| {
                            // Vertices distances.csv leaves out (NaN) stay neutral.
                            if d.is_finite() {
                                heat(d, self.heat_max)
                            } else {
                                [GREY; 3]
                            }
                        })
                        .collect()
                } else {
                    vec![REGISTRATION_BLUE; r.registered.positions.len()]
                };
                let reg = Item::new(
                    r.registered.positions.clone(),
                    r.registered.triangles.clone(),
                    Some(reg_colours),
                );
                Some(match self.layout {
                    Layout::Overlay => Scene::overlay(reg, target),
                    Layout::SideBySide => Scene::side_by_side(target, reg),
                    Layout::RegisteredOnly => Scene::single(reg),
                    Layout::TargetOnly => Scene::single(target),
                })
            }
        }
    }
}
