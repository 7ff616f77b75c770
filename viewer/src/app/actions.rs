//! What buttons, keyboard shortcuts and menu entries do to the state; shared so that each
//! way in behaves alike.

use super::{Colouring, Layout, Viewer};
use rand::Rng;
use rand_distr::StandardNormal;

impl Viewer {
    /// Every coefficient drawn from the prior (independent standard normals).
    pub fn random_sample(&mut self) {
        for a in &mut self.alphas {
            for x in a.iter_mut() {
                *x = self.rng.sample(StandardNormal);
            }
        }
        self.status = "random sample".into();
        self.changed();
    }

    pub fn reset(&mut self) {
        for a in &mut self.alphas {
            a.iter_mut().for_each(|x| *x = 0.0);
        }
        self.status = "reset to the mean".into();
        self.changed();
    }

    pub fn toggle_landmarks(&mut self) {
        self.show_landmarks = !self.show_landmarks;
        self.changed();
    }

    pub fn toggle_heat(&mut self) {
        self.colouring = match self.colouring {
            Colouring::Plain => Colouring::Heat,
            Colouring::Heat => Colouring::Plain,
        };
        self.changed();
    }

    /// Switches the registration layout; the camera refits, since side by side is wider.
    pub(super) fn set_layout(&mut self, layout: Layout) {
        self.layout = layout;
        self.frame = None;
        self.changed();
    }
}

impl Layout {
    /// The next layout in the order the S key cycles through.
    pub(super) fn next(self) -> Layout {
        match self {
            Layout::Overlay => Layout::SideBySide,
            Layout::SideBySide => Layout::RegisteredOnly,
            Layout::RegisteredOnly => Layout::TargetOnly,
            Layout::TargetOnly => Layout::Overlay,
        }
    }
}
