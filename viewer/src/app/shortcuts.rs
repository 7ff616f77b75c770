//! Keyboard shortcuts (listed in the Help menu and the README).

use super::Viewer;
use egui::{Key, Modifiers};

impl Viewer {
    pub(super) fn shortcuts(&mut self, ctx: &egui::Context) {
        // Typing a path must not also orbit the view or toggle the heat map.
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        let (mut random, mut reset, mut heat_t, mut lms, mut layout, mut shot, mut wshot) =
            (false, false, false, false, false, false, false);
        let mut orbit = (0.0, 0.0);
        let mut zoom = 1.0;
        let mut home = false;
        // Only collect keys under the input lock: some actions call back into the context
        // (the window screenshot), which would deadlock inside it.
        ctx.input_mut(|i| {
            random = i.consume_key(Modifiers::NONE, Key::R);
            reset = i.consume_key(Modifiers::NONE, Key::Num0);
            heat_t = i.consume_key(Modifiers::NONE, Key::H);
            lms = i.consume_key(Modifiers::NONE, Key::L);
            layout = i.consume_key(Modifiers::NONE, Key::S);
            shot = i.consume_key(Modifiers::COMMAND, Key::S);
            wshot = i.consume_key(Modifiers::COMMAND | Modifiers::SHIFT, Key::S);
            home = i.consume_key(Modifiers::NONE, Key::Home);
            if i.consume_key(Modifiers::NONE, Key::ArrowLeft) {
                orbit.0 -= 10.0;
            }
            if i.consume_key(Modifiers::NONE, Key::ArrowRight) {
                orbit.0 += 10.0;
            }
            if i.consume_key(Modifiers::NONE, Key::ArrowUp) {
                orbit.1 += 10.0;
            }
            if i.consume_key(Modifiers::NONE, Key::ArrowDown) {
                orbit.1 -= 10.0;
            }
            // `=` too: it is the `+` key without Shift on many layouts.
            if i.consume_key(Modifiers::NONE, Key::Plus)
                || i.consume_key(Modifiers::NONE, Key::Equals)
            {
                zoom *= 1.25;
            }
            if i.consume_key(Modifiers::NONE, Key::Minus) {
                zoom /= 1.25;
            }
        });
        if random {
            self.random_sample();
        }
        if reset {
            self.reset();
        }
        if heat_t {
            self.toggle_heat();
        }
        if lms {
            self.toggle_landmarks();
        }
        if layout {
            self.set_layout(self.layout.next());
        }
        if shot {
            self.save_view_shot();
        }
        if wshot {
            self.request_window_screenshot(ctx);
        }
        if home {
            self.home();
        }
        if orbit != (0.0, 0.0) {
            self.camera.orbit(orbit.0, orbit.1);
        }
        if zoom != 1.0 {
            self.camera.zoom_by(zoom);
        }
    }
}
