//! `facemorph-viewer [FILE]`: opens a prior/model (.h5), a mesh (.ply/.obj) or a registration
//! folder. `--auto-orbit DEG` orbits by DEG degrees per frame and prints frame times (timing
//! runs); `--bench-orbit FILE` times CPU re-renders of FILE's 3D view without a window.

use facemorph_viewer::Viewer;
use std::path::PathBuf;
use std::time::Instant;

fn main() -> eframe::Result {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut file = None;
    let mut auto_orbit = None;
    let mut bench = false;
    let mut size = [1280.0f32, 800.0];
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--auto-orbit" => auto_orbit = it.next().and_then(|s| s.parse().ok()),
            "--bench-orbit" => bench = true,
            "--size" => {
                if let Some((w, h)) = it.next().and_then(|s| s.split_once('x')) {
                    size = [w.parse().unwrap_or(1280.0), h.parse().unwrap_or(800.0)];
                }
            }
            "-h" | "--help" => {
                println!("usage: facemorph-viewer [--auto-orbit DEG] [--size WxH] [--bench-orbit] [FILE]");
                return Ok(());
            }
            _ => file = Some(PathBuf::from(a)),
        }
    }
    if bench {
        let path = file.expect("--bench-orbit needs a FILE");
        let mut v = Viewer::new(Some(&path));
        if let Some(e) = &v.error {
            eprintln!("{e}");
            std::process::exit(1);
        }
        v.refresh_image(800);
        let mut times = Vec::new();
        for _ in 0..20 {
            v.camera.orbit(3.0, 0.0);
            let t = Instant::now();
            v.refresh_image(800);
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
        times.sort_by(f64::total_cmp);
        println!(
            "orbit re-render at 800 px: median {:.1} ms, min {:.1}, max {:.1} ({} renders)",
            times[times.len() / 2],
            times[0],
            times[times.len() - 1],
            v.renders
        );
        return Ok(());
    }
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size(size)
            .with_title("facemorph viewer"),
        renderer: eframe::Renderer::Wgpu,
        ..Default::default()
    };
    eframe::run_native(
        "facemorph viewer",
        options,
        Box::new(move |_cc| {
            let mut v = Viewer::new(file.as_deref());
            v.auto_orbit = auto_orbit;
            Ok(Box::new(v))
        }),
    )
}
