//! Headless UI tests with egui_kittest, rendered with wgpu (lavapipe here): open each kind of
//! file, move a slider, check that the rendered image changes and matches a committed snapshot
//! (`tests/snapshots/`; `UPDATE_SNAPSHOTS=1 cargo test` rewrites them).

mod common;
use common::Fixtures;
use egui_kittest::kittest::Queryable;
use egui_kittest::{Harness, SnapshotOptions};
use facemorph_viewer::Viewer;

fn harness(mut v: Viewer) -> Harness<'static, Viewer> {
    // Reproducible pictures: no timings, no temporary paths.
    v.show_status = false;
    v.open_text.clear();
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let dir = std::env::temp_dir().join("facemorph-viewer-xdg");
        let _ = std::fs::create_dir_all(&dir);
        // SAFETY: set before any thread of ours reads the environment.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", dir) };
    }
    Harness::builder()
        .with_size(egui::vec2(900.0, 640.0))
        .wgpu()
        .build_ui_state(|ui, v: &mut Viewer| v.show(ui), v)
}

/// Lenient enough for a different software rasterizer; strict enough to see a moved slider.
fn options() -> SnapshotOptions {
    SnapshotOptions::new().threshold(1.0).max_failed_pixels(200)
}

fn differing_pixels(a: &image::RgbaImage, b: &image::RgbaImage) -> usize {
    a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count()
}

#[test]
fn prior_slider_changes_the_face() {
    let f = Fixtures::new();
    let mut h = harness(Viewer::new(Some(&f.prior())));
    h.run();
    assert!(h.state().error.is_none());
    let before = h.render().expect("render");
    let renders = h.state().renders;
    h.snapshot_options("prior_mean", &options());

    // Move the first shape slider through accesskit, as a screen reader would.
    h.get_by_role_and_label(egui::accesskit::Role::Slider, "shape 0")
        .set_value_accesskit(2.5);
    h.run();
    assert!((h.state().alphas[0][0] - 2.5).abs() < 1e-9);
    assert!(h.state().renders > renders, "moving a slider re-renders");
    let after = h.render().expect("render");
    assert!(differing_pixels(&before, &after) > 500, "the face changed");
    h.snapshot_options("prior_shape0", &options());

    // Heat map of the marginal standard deviation, then a random sample and a reset.
    h.get_by_label("Marginal std. dev. heat map (H)").click();
    h.run();
    h.snapshot_options("prior_sd_heat", &options());
    h.get_by_label("Random sample (R)").click();
    h.run();
    assert!(h.state().alphas[0].iter().all(|a| *a != 0.0));
    h.get_by_label("Reset (0)").click();
    h.run();
    assert!(h.state().alphas[0].iter().all(|a| *a == 0.0));
}

#[test]
fn keyboard_shortcuts_and_idle_frames() {
    let f = Fixtures::new();
    let mut h = harness(Viewer::new(Some(&f.prior())));
    h.run();
    let renders = h.state().renders;
    // Idle frames do not re-render.
    h.run_steps(5);
    assert_eq!(h.state().renders, renders);
    h.key_press(egui::Key::R);
    h.run();
    assert!(h.state().alphas[0][0] != 0.0);
    h.key_press(egui::Key::Num0);
    h.run();
    assert_eq!(h.state().alphas[0][0], 0.0);
    let yaw = h.state().camera.yaw_deg;
    h.key_press(egui::Key::ArrowRight);
    h.run();
    assert!(h.state().camera.yaw_deg > yaw);
    h.key_press(egui::Key::H);
    h.run();
    assert_eq!(h.state().colouring, facemorph_viewer::app::Colouring::Heat);
}

#[test]
fn drag_orbits_the_view() {
    let f = Fixtures::new();
    let mut h = harness(Viewer::new(Some(&f.mesh_with_landmarks())));
    h.run();
    let before = h.render().unwrap();
    let view = h.get_by_label("3D view").rect();
    let c = view.center();
    h.drag_at(c);
    h.run();
    h.hover_at(c + egui::vec2(60.0, 20.0));
    h.run();
    h.drop_at(c + egui::vec2(60.0, 20.0));
    h.run();
    assert!(h.state().camera.yaw_deg != 0.0, "dragging orbits");
    let after = h.render().unwrap();
    assert!(differing_pixels(&before, &after) > 500);
}

#[test]
fn mesh_with_landmarks() {
    let f = Fixtures::new();
    let mut h = harness(Viewer::new(Some(&f.mesh_with_landmarks())));
    h.run();
    let with = h.render().unwrap();
    h.snapshot_options("mesh_landmarks", &options());
    h.get_by_label("Show landmarks (L)").click();
    h.run();
    assert!(!h.state().show_landmarks);
    let without = h.render().unwrap();
    assert!(
        differing_pixels(&with, &without) > 20,
        "landmarks were drawn"
    );
}

#[test]
fn registration_folder() {
    let f = Fixtures::new();
    let mut h = harness(Viewer::new(Some(&f.registration())));
    h.run();
    assert!(h.state().error.is_none());
    h.snapshot_options("registration_overlay", &options());
    let overlay = h.render().unwrap();
    h.get_by_label("Side by side").click();
    h.run();
    let side = h.render().unwrap();
    assert!(differing_pixels(&overlay, &side) > 500);
    h.snapshot_options("registration_side_by_side", &options());
    // The per-level report is shown.
    let _ = h.get_by_label("Per-level report");
}

#[test]
fn corrupt_file_shows_the_error_panel() {
    let f = Fixtures::new();
    let bad = f.path("corrupt.h5");
    std::fs::write(&bad, b"definitely not HDF5").unwrap();
    let mut v = Viewer::new(Some(&bad));
    // Reproducible picture: the message names the temporary folder.
    let tmp = f.dir.path().display().to_string();
    v.error = v.error.map(|e| e.replace(&tmp, "/tmp/fixtures"));
    let mut h = harness(v);
    h.run();
    let _ = h.get_by_label("Could not open the file");
    h.snapshot_options("corrupt_error_panel", &options());
    // The viewer keeps working: open a good file from the path field.
    let good = f.mesh_with_landmarks();
    h.state_mut().open(&good);
    h.state_mut().open_text.clear();
    h.run();
    assert!(h.state().error.is_none());
    assert!(h.query_by_label("Could not open the file").is_none());
}
