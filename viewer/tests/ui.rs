//! Headless UI tests with egui_kittest, rendered with wgpu (lavapipe here): open each kind of
//! file, move a slider, check that the rendered image changes and matches a committed snapshot
//! (`tests/snapshots/`; `UPDATE_SNAPSHOTS=1 cargo test` rewrites them). Every test here needs the
//! device, so each skips under FACEMORPH_BACKEND=cpu.

mod common;
use common::Fixtures;
use eframe::egui_wgpu::{RenderState, RendererOptions};
use egui_kittest::kittest::Queryable;
use egui_kittest::wgpu::{create_render_state, default_wgpu_setup, WgpuTestRenderer};
use egui_kittest::{Harness, SnapshotOptions};
use facemorph_viewer::app::{Colouring, Layout};
use facemorph_viewer::Viewer;
use std::time::{Duration, Instant};

fn render_state() -> RenderState {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let dir = std::env::temp_dir().join("facemorph-viewer-xdg");
        let _ = std::fs::create_dir_all(&dir);
        // SAFETY: set before any thread of ours reads the environment.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", dir) };
    }
    create_render_state(default_wgpu_setup(), RendererOptions::PREDICTABLE)
}

/// The viewer's 3D view and the harness's snapshots share one wgpu device, as in the app.
fn harness(mut v: Viewer) -> Harness<'static, Viewer> {
    // Reproducible pictures: no timings, no temporary paths.
    v.show_status = false;
    v.open_text.clear();
    let rs = render_state();
    v.attach_gpu(&rs);
    Harness::builder()
        .with_size(egui::vec2(900.0, 640.0))
        .renderer(WgpuTestRenderer::from_render_state(rs))
        .build_ui_state(|ui, v: &mut Viewer| v.show(ui), v)
}

/// Lenient enough for a different software rasterizer; strict enough to see a moved slider.
/// The same lavapipe on another CPU (snapshots written on an AMD EPYC, run on an Intel Xeon)
/// differs by up to 2 (egui_kittest's colour distance) on up to 900 pixels of these images.
fn options() -> SnapshotOptions {
    SnapshotOptions::new().threshold(3.0).max_failed_pixels(200)
}

fn differing_pixels(a: &image::RgbaImage, b: &image::RgbaImage) -> usize {
    a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count()
}

#[test]
fn prior_slider_changes_the_face() {
    if !common::gpu_tests_enabled() {
        return;
    }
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
    if !common::gpu_tests_enabled() {
        return;
    }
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
    assert_eq!(h.state().colouring, Colouring::Heat);
}

#[test]
fn drag_orbits_the_view() {
    if !common::gpu_tests_enabled() {
        return;
    }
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
    if !common::gpu_tests_enabled() {
        return;
    }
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
    if !common::gpu_tests_enabled() {
        return;
    }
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
    if !common::gpu_tests_enabled() {
        return;
    }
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
    h.state_mut().open_now(&good);
    h.state_mut().open_text.clear();
    h.run();
    assert!(h.state().error.is_none());
    assert!(h.query_by_label("Could not open the file").is_none());
}

#[test]
fn the_view_re_renders_only_on_change_and_uploads_only_new_meshes() {
    if !common::gpu_tests_enabled() {
        return;
    }
    let f = Fixtures::new();
    let rs = render_state();
    let bad = f.path("bad.h5");
    std::fs::write(&bad, b"garbage").unwrap();
    let mut v = Viewer::new(Some(&bad));
    v.attach_gpu(&rs);
    let size = [200, 160];
    assert!(v.error.is_some() && v.doc.is_none());
    assert!(!v.refresh_view(size, 4.0).unwrap());

    v.open_now(&f.prior());
    assert!(v.error.is_none());
    assert!(v.refresh_view(size, 4.0).unwrap());
    let first = v.view_image().unwrap();
    assert_eq!(first.dimensions(), (200, 160));
    assert!(
        !v.refresh_view(size, 4.0).unwrap(),
        "nothing changed: no re-render"
    );
    assert_eq!((v.renders, v.uploads), (1, 1));
    v.camera.pan_by(0.1, 0.0);
    v.camera.orbit(20.0, 5.0);
    v.camera.zoom_by(1.5);
    assert!(v.refresh_view(size, 4.0).unwrap());
    assert_eq!(
        v.uploads, 1,
        "the camera moves without uploading the mesh again"
    );
    v.home();
    v.refresh_view(size, 4.0).unwrap();
    assert_eq!(
        v.view_image().unwrap(),
        first,
        "home gives the first view back"
    );
    v.alphas[0][0] = 2.5;
    v.changed();
    assert!(v.refresh_view(size, 4.0).unwrap());
    assert_eq!(v.uploads, 3);
    assert_ne!(v.view_image().unwrap(), first);
    v.reset();
    v.refresh_view(size, 4.0).unwrap();
    assert_eq!(v.view_image().unwrap(), first, "reset gives the mean back");
    v.toggle_heat();
    assert_eq!(v.colouring, Colouring::Heat);
    assert!(v.refresh_view(size, 4.0).unwrap());
    let shot = f.path("shot.png");
    v.save_view_png(&shot).unwrap();
    assert_eq!(image::open(&shot).unwrap().width(), 200);

    v.open_now(&f.registration());
    let mut seen = Vec::new();
    for layout in [
        Layout::Overlay,
        Layout::SideBySide,
        Layout::RegisteredOnly,
        Layout::TargetOnly,
    ] {
        v.layout = layout;
        v.frame = None;
        v.changed();
        assert!(v.refresh_view(size, 4.0).unwrap());
        let img = v.view_image().unwrap();
        assert!(
            seen.iter().all(|s| s != &img),
            "{layout:?} looks like another layout"
        );
        seen.push(img);
    }
}

#[test]
fn overlay_shows_the_target_only_where_it_is_in_front() {
    if !common::gpu_tests_enabled() {
        return;
    }
    // The registration is the target tilted by 0.02·x: on the right (+x) it lies in front of
    // the target, on the left behind it. Overlay must show the registration's colour on the
    // right and the target's grey on the left, not a z-fighting mix.
    let f = Fixtures::new();
    let mut h = harness(Viewer::new(Some(&f.registration())));
    h.state_mut().toggle_heat(); // plain colours: registration blue-ish, target grey
    h.run();
    let img = h.state().view_image().unwrap();
    let (w, hgt) = img.dimensions();
    let blue = |x: u32| {
        let p = img.get_pixel(x, hgt / 2).0;
        p[2] as i32 - p[0] as i32 > 20
    };
    let right: usize = (w / 2 + w / 10..w / 2 + w / 4).filter(|&x| blue(x)).count();
    let left: usize = (w / 2 - w / 4..w / 2 - w / 10).filter(|&x| blue(x)).count();
    let n = (w / 4 - w / 10) as usize;
    assert!(
        right == n && left == 0,
        "right {right}/{n} blue, left {left}/{n} blue"
    );
}

#[test]
fn landmark_labels_follow_the_depth_test() {
    if !common::gpu_tests_enabled() {
        return;
    }
    // One landmark on the dome's apex, one under it (inside): from the front the dome hides the
    // second, from behind (the dome is one open sheet) both show.
    let f = Fixtures::new();
    let mesh = f.mesh_with_landmarks();
    let m = facemorph::mesh::TriangleMesh::read(&mesh).unwrap();
    let lms = [("apex", m.positions[190]), ("inside", [0.0, 0.0, 0.0])].map(|(id, point)| {
        facemorph::landmarks::Landmark {
            id: id.into(),
            point,
            noise: None,
        }
    });
    facemorph::landmarks::write(&mesh.with_extension("json"), &lms).unwrap();
    let mut h = harness(Viewer::new(Some(&mesh)));
    h.run();
    assert_eq!(h.state().landmark_visible(), [true, false]);
    assert_eq!(h.state().labels_drawn, ["apex"]);
    h.state_mut().camera.orbit(180.0, 0.0);
    h.run();
    assert_eq!(h.state().landmark_visible(), [true, true]);
    assert_eq!(h.state().labels_drawn, ["apex", "inside"]);
}

#[test]
fn bfm_layout_has_expression_and_colour_sliders() {
    if !common::gpu_tests_enabled() {
        return;
    }
    let f = Fixtures::new();
    let mut h = harness(Viewer::new(Some(&f.bfm())));
    h.run();
    assert!(h.state().error.is_none());
    let before = h.render().unwrap();
    // Expression and colour sections start collapsed.
    h.get_by_label("expression coefficients").click();
    h.run();
    h.get_by_role_and_label(egui::accesskit::Role::Slider, "expression 0")
        .set_value_accesskit(3.0);
    h.run();
    let after = h.render().unwrap();
    assert!(
        differing_pixels(&before, &after) > 300,
        "the expression moved the face"
    );
    h.get_by_label("colour coefficients").click();
    h.run();
    h.get_by_role_and_label(egui::accesskit::Role::Slider, "colour 0")
        .set_value_accesskit(-3.0);
    h.run();
    let coloured = h.render().unwrap();
    assert!(
        differing_pixels(&after, &coloured) > 300,
        "the colour changed"
    );
    h.snapshot_options("bfm_expression_colour", &options());
}

#[test]
fn fit_folder_blends_the_rendering_over_the_photo() {
    if !common::gpu_tests_enabled() {
        return;
    }
    let f = Fixtures::new();
    let mut h = harness(Viewer::new(Some(&f.fit())));
    h.run();
    assert!(h.state().error.is_none());
    let _ = h.get_by_label("Log-likelihood trace");
    let _ = h.get_by_label("trace plot");
    h.snapshot_options("fit_blend", &options());
    let before = h.render().unwrap();
    h.get_by_role_and_label(egui::accesskit::Role::Slider, "rendering over photo")
        .set_value_accesskit(0.0);
    h.run();
    let photo_only = h.render().unwrap();
    assert!(
        differing_pixels(&before, &photo_only) > 1000,
        "the blend slider fades the face"
    );
    h.get_by_label("Show landmarks (L)").click();
    h.run();
    assert!(
        differing_pixels(&photo_only, &h.render().unwrap()) > 20,
        "landmarks were drawn"
    );
}

#[test]
fn files_open_in_the_background() {
    if !common::gpu_tests_enabled() {
        return;
    }
    let f = Fixtures::new();
    let prior = f.prior();
    let mut h = harness(Viewer::new(Some(&f.mesh_with_landmarks())));
    h.run();
    h.state_mut().open(&prior);
    assert!(h.state().is_loading());
    // The old document stays on screen while the new one loads.
    assert!(matches!(
        h.state().doc,
        Some(facemorph_viewer::doc::Document::Mesh(_))
    ));
    let start = Instant::now();
    while h.state().is_loading() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "loading never finished"
        );
        std::thread::sleep(Duration::from_millis(10));
        h.step();
    }
    h.run();
    assert_eq!(h.state().doc.as_ref().unwrap().kind(), "prior");
    // A bad file opened in the background ends in the error panel.
    let bad = f.path("bad.ply");
    std::fs::write(&bad, b"ply\nnonsense").unwrap();
    h.state_mut().open(&bad);
    while h.state().is_loading() {
        std::thread::sleep(Duration::from_millis(10));
        h.step();
    }
    h.run();
    let _ = h.get_by_label("Could not open the file");
}
