//! `facemorph-viewer [FILE]`: opens a prior/model (.h5), a mesh (.ply/.obj), a registration
//! folder or a fit folder. `--auto-orbit DEG` orbits by DEG degrees per frame and prints frame
//! times (timing runs); `--bench-orbit FILE` times re-renders of FILE's 3D view without a window,
//! against the library's CPU preview renderer in the same process.

use facemorph_viewer::render3d::{headless_render_state, samples};
use facemorph_viewer::Viewer;
use std::path::PathBuf;
use std::time::Instant;

const USAGE: &str =
    "usage: facemorph-viewer [--auto-orbit DEG] [--size WxH] [--bench-orbit] [FILE]";

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut file = None;
    let mut auto_orbit = None;
    let mut bench = false;
    let mut size = [1280.0f32, 800.0];
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--auto-orbit" => match it.next().and_then(|s| s.parse().ok()) {
                Some(d) => auto_orbit = Some(d),
                None => fail("--auto-orbit needs a number of degrees"),
            },
            "--bench-orbit" => bench = true,
            "--size" => match it
                .next()
                .and_then(|s| s.split_once('x'))
                .and_then(|(w, h)| Some([w.parse().ok()?, h.parse().ok()?]))
            {
                Some(s) => size = s,
                None => fail("--size needs WIDTHxHEIGHT, e.g. 1280x800"),
            },
            "-h" | "--help" => {
                println!("{USAGE}");
                return;
            }
            s if s.starts_with('-') => fail(&format!("unknown option {s}\n{USAGE}")),
            _ => file = Some(PathBuf::from(a)),
        }
    }
    if bench {
        match file {
            Some(f) => bench_orbit(&f),
            None => fail("--bench-orbit needs a FILE"),
        }
        return;
    }
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size(size)
            .with_title("facemorph viewer"),
        renderer: eframe::Renderer::Wgpu,
        ..Default::default()
    };
    let r = eframe::run_native(
        "facemorph viewer",
        options,
        Box::new(move |cc| {
            let mut v = Viewer::default();
            if let Some(rs) = &cc.wgpu_render_state {
                v.attach_gpu(rs);
            }
            // In the background: the window shows at once, big models load meanwhile.
            if let Some(f) = &file {
                v.open(f);
            }
            v.auto_orbit = auto_orbit;
            Ok(Box::new(v))
        }),
    );
    if let Err(e) = r {
        fail(&format!("could not open the window: {e}"));
    }
}

fn fail(msg: &str) -> ! {
    eprintln!("facemorph-viewer: {msg}");
    std::process::exit(2);
}

/// 20 orbit steps of 3°: GPU render (waited for) vs the CPU preview renderer at the same size.
fn bench_orbit(path: &std::path::Path) {
    let rs = headless_render_state().unwrap_or_else(|e| fail(&e));
    let info = rs.adapter.get_info();
    let mut v = Viewer::new(Some(path));
    if let Some(e) = &v.error {
        fail(e);
    }
    v.attach_gpu(&rs);
    let size = [800u32, 800];
    let t = Instant::now();
    v.refresh_view(size, 4.0).unwrap_or_else(|e| fail(&e));
    let first = t.elapsed().as_secs_f64() * 1e3;
    let median = |mut t: Vec<f64>| {
        t.sort_by(f64::total_cmp);
        (t[t.len() / 2], t[0], t[t.len() - 1])
    };
    let mut gpu = Vec::new();
    for _ in 0..20 {
        v.camera.orbit(3.0, 0.0);
        let t = Instant::now();
        v.refresh_view(size, 4.0).unwrap_or_else(|e| fail(&e));
        v.wait_gpu();
        gpu.push(t.elapsed().as_secs_f64() * 1e3);
    }
    // A slider move: the instance, normals and upload, then the render.
    let mut slider = Vec::new();
    if !v.alphas.is_empty() {
        for i in 0..10 {
            v.alphas[0][0] = 0.3 * (i + 1) as f64;
            v.changed();
            let t = Instant::now();
            v.refresh_view(size, 4.0).unwrap_or_else(|e| fail(&e));
            v.wait_gpu();
            slider.push(t.elapsed().as_secs_f64() * 1e3);
        }
        v.reset();
    }
    let scene = v.build_scene().expect("a document is open");
    let item = &scene.items[0];
    let mut cpu = Vec::new();
    for i in 0..5 {
        let view = facemorph::render::preview::View {
            yaw_deg: 3.0 * i as f64,
            pitch_deg: 0.0,
        };
        let t = Instant::now();
        let _ = facemorph::render::preview::render(
            &item.positions,
            &item.triangles,
            item.colours.as_deref(),
            size[0],
            &view,
        );
        cpu.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let triangles: usize = scene.items.iter().map(|i| i.triangles.len()).sum();
    let (g, gmin, gmax) = median(gpu);
    let (c, cmin, cmax) = median(cpu);
    println!(
        "device: {} ({:?}, {:?}, driver {} {})",
        info.name, info.device_type, info.backend, info.driver, info.driver_info
    );
    println!(
        "scene: {triangles} triangles, view {}x{} px",
        size[0], size[1]
    );
    println!("first render incl. upload: {first:.1} ms");
    println!(
        "orbit re-render, wgpu ({}x MSAA): median {g:.1} ms (min {gmin:.1}, max {gmax:.1}, 20 renders)",
        samples(&rs)
    );
    println!(
        "orbit re-render, CPU preview renderer (baseline): median {c:.1} ms (min {cmin:.1}, max {cmax:.1}, 5 renders)"
    );
    println!("ratio CPU / wgpu: {:.2}", c / g);
    if !slider.is_empty() {
        let (s, smin, smax) = median(slider);
        println!(
            "slider move (instance, normals, upload, render): median {s:.1} ms (min {smin:.1}, max {smax:.1}, 10 moves)"
        );
    }
}
