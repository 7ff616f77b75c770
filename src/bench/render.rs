//! `facemorph bench render`: image-likelihood evaluations per second and where the time goes, on
//! the device (`render::device::GpuRenderer`), on its CPU twin (`render::engine::CpuRenderer`)
//! and on a render-pipeline baseline (`bench::render_pipeline`), all in this process.
//!
//! The model is a synthetic face-sized morphable (a dome with a nose on a 224 × 224 grid, 50 176
//! vertices, 200 smooth position modes of a few mm and 100 colour modes around a skin tone); the
//! photo is a structured backdrop with that face rendered over it, so the likelihood sees a real
//! face/background split. Three proposal kinds exercise the renderers' caches: (a) new shape and
//! colour coefficients every evaluation (instance + normals + raster + shade), (b) a new pose only
//! (raster + shade), (c) a new light only (shade + reduce + read-back). The stages' costs follow
//! by differences: instance = t(a) − t(b), raster = t(b) − t(c), shade + reduce = t(c) − read-back,
//! with read-back the measured time of a submit + map round trip that does no compute. A fourth
//! kind, (d) the leading 10 shape coefficients only (the fit's block proposals, which the
//! renderers apply by the changed columns), shows what a fit's shape steps cost.

use super::render_pipeline::PipelineRenderer;
use crate::error::{Error, Result};
use crate::gpu;
use crate::render::device::GpuRenderer;
use crate::render::engine::{CpuRenderer, Renderer};
use crate::render::likelihood::{PixelModel, Target};
use crate::render::morphable::{Basis, Morphable};
use crate::render::scene::Scene;
use crate::render::sh_light::ShLight;
use image::{Rgb, RgbImage};
use rayon::prelude::*;
use std::sync::Arc;
use std::time::Instant;

/// The stated target: evaluations per second at the default fitting resolution.
pub const TARGET_RATE: f64 = 250.0;
/// The default fitting resolution (a 384 × 384 crop in which the landmarks' bounding box's longer
/// side is 256 px).
pub const DEFAULT_FITTING: u32 = 384;
/// The face's height in the model (mm) and its distance from the camera (mm).
const FACE_HEIGHT: f64 = 200.0;
const DISTANCE: f64 = 1000.0;

#[derive(Clone, Debug)]
pub struct Setup {
    /// Grid side of the synthetic face (grid² vertices).
    pub grid: usize,
    pub shape_rank: usize,
    pub color_rank: usize,
    /// Square image sides.
    pub resolutions: Vec<u32>,
    /// Wall time each (resolution, backend, proposal kind) runs for, in `batches` equal batches
    /// run in interleaved rounds over the backends, of which the fastest counts (the machine may
    /// be shared: the fastest batch is the one least disturbed).
    pub seconds: f64,
    pub batches: usize,
    pub min_evaluations: usize,
    pub max_evaluations: usize,
    /// Then the same at the default fitting resolution on a grid of this side: the mesh a fit
    /// renders (`fit --fitting-vertices`, 15000 by default, decimates the model's to about it).
    pub fitting_grid: Option<usize>,
}

impl Setup {
    /// ~50k vertices, 200 + 100 components, 256², 384², 512², ~1.5 s per measurement.
    pub fn full() -> Self {
        Setup {
            grid: 224,
            shape_rank: 200,
            color_rank: 100,
            resolutions: vec![256, DEFAULT_FITTING, 512],
            seconds: 1.5,
            batches: 3,
            min_evaluations: 5,
            max_evaluations: 20_000,
            fitting_grid: Some(123),
        }
    }

    /// Small sizes and a few evaluations (CI and tests): figures, not timings.
    pub fn quick() -> Self {
        Setup {
            grid: 48,
            shape_rank: 8,
            color_rank: 4,
            resolutions: vec![64, 128],
            seconds: 0.0,
            batches: 1,
            min_evaluations: 3,
            max_evaluations: 3,
            fitting_grid: None,
        }
    }
}

/// Which renderer a row measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// `render::device::GpuRenderer` (compute rasterizer).
    Gpu,
    /// `bench::render_pipeline::PipelineRenderer` (hardware rasterizer, same shading pass).
    RenderPipeline,
    /// `render::engine::CpuRenderer`.
    Cpu,
}

impl Backend {
    pub fn label(self) -> &'static str {
        match self {
            Backend::Gpu => "GPU (compute raster)",
            Backend::RenderPipeline => "GPU (render pipeline)",
            Backend::Cpu => "CPU twin",
        }
    }
}

/// Evaluations in a timed loop (the fastest batch).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement {
    pub evaluations: usize,
    pub seconds: f64,
}

impl Measurement {
    pub fn per_second(&self) -> f64 {
        self.evaluations as f64 / self.seconds
    }

    pub fn seconds_per_evaluation(&self) -> f64 {
        self.seconds / self.evaluations as f64
    }
}

/// Seconds per evaluation of each stage, by differences of the proposal kinds' times.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Breakdown {
    /// Instance (positions and colours) and normals: t(a) − t(b).
    pub instance: f64,
    /// The instance by the changed columns of a shape block, and normals: t(d) − t(b).
    pub block_instance: f64,
    /// Transform and rasterization: t(b) − t(c).
    pub raster: f64,
    /// Shading, likelihood and the reduction to partial sums (plus the host's encoding and
    /// submit): t(c) − read-back.
    pub shade: f64,
    /// A submit + map round trip without compute (0 on the CPU twin).
    pub read_back: f64,
}

/// One backend at one resolution.
#[derive(Clone, Debug)]
pub struct Run {
    pub backend: Backend,
    /// The renderer's own description.
    pub description: String,
    /// (a) shape + colour, (b) pose only, (c) light only, (d) the leading shape block only.
    pub shape: Measurement,
    pub pose: Measurement,
    pub light: Measurement,
    pub block: Measurement,
    pub read_back: f64,
}

impl Run {
    pub fn breakdown(&self) -> Breakdown {
        let [a, b, c, d] =
            [self.shape, self.pose, self.light, self.block].map(|m| m.seconds_per_evaluation());
        Breakdown {
            instance: a - b,
            block_instance: d - b,
            raster: b - c,
            shade: c - self.read_back,
            read_back: self.read_back,
        }
    }

    /// Evaluations per second of the four kinds.
    pub fn rates(&self) -> [f64; 4] {
        [self.shape, self.pose, self.light, self.block].map(|m| m.per_second())
    }

    /// The measurement of kind `i` (0 = a … 3 = d).
    pub fn kind(&self, i: usize) -> Measurement {
        [self.shape, self.pose, self.light, self.block][i]
    }
}

/// The same scene scored by each backend.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Score {
    pub log_likelihood: f64,
    pub face_pixels: u32,
}

#[derive(Clone, Debug)]
pub struct Check {
    pub cpu: Score,
    pub gpu: Option<Score>,
    pub pipeline: Option<Score>,
    /// Σ background over all pixels: ℓ minus this is the face pixels' part.
    pub background_sum: f64,
}

impl Check {
    /// |a − b| / |b| of the totals and of the face parts.
    pub fn relative(&self, other: &Score) -> (f64, f64) {
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        (
            rel(other.log_likelihood, self.cpu.log_likelihood),
            rel(
                other.log_likelihood - self.background_sum,
                self.cpu.log_likelihood - self.background_sum,
            ),
        )
    }
}

/// Everything measured at one resolution.
#[derive(Clone, Debug)]
pub struct Resolution {
    pub size: u32,
    /// Pixels the face covers in the photo.
    pub face_pixels: u32,
    /// Each backend that ran, or why it did not.
    pub runs: Vec<(Backend, std::result::Result<Run, String>)>,
    pub check: Check,
    /// The share of the machine's CPU time other processes used while this resolution ran
    /// (0..1, NaN where unknown): figures are slower than on a quiet machine by about that much.
    pub others_cpu: f64,
}

impl Resolution {
    pub fn run(&self, backend: Backend) -> Option<&Run> {
        self.runs
            .iter()
            .find(|(b, _)| *b == backend)
            .and_then(|(_, r)| r.as_ref().ok())
    }
}

/// What the benchmark ran on and with.
#[derive(Clone, Debug)]
pub struct Header {
    pub machine: String,
    /// /proc/loadavg's 1, 5 and 15 minute figures when the run started.
    pub load: String,
    pub vertices: usize,
    pub triangles: usize,
    pub shape_rank: usize,
    pub color_rank: usize,
    /// Bytes of basis columns streamed by one shape + colour instance.
    pub basis_bytes: usize,
    /// Why the device backends do not run, if they do not.
    pub no_gpu: Option<String>,
}

/// A synthetic face-sized morphable: a dome with a nose on a `grid × grid` vertex grid (±80 mm
/// wide, ±100 mm tall), `shape` smooth position modes (plane-wave products of wavelengths
/// 100–500 mm in varied directions, 4 mm for the first, decaying as 1/√(1 + k/4)) and `color`
/// smooth colour modes around a skin tone that varies over the face.
pub fn face_model(grid: usize, shape: usize, color: usize) -> Morphable {
    assert!(grid >= 2, "a grid needs 2 × 2 vertices");
    let xy: Vec<[f64; 2]> = (0..grid * grid)
        .map(|v| {
            let (i, j) = (v % grid, v / grid);
            [
                -80.0 + 160.0 * i as f64 / (grid - 1) as f64,
                -100.0 + 200.0 * j as f64 / (grid - 1) as f64,
            ]
        })
        .collect();
    let mean: Vec<f32> = xy
        .iter()
        .flat_map(|&[x, y]| {
            let r2 = (x / 90.0).powi(2) + (y / 115.0).powi(2);
            let nose = 25.0 * (-(x * x + (y + 5.0).powi(2) / 4.0) / 150.0).exp();
            [x, y, 80.0 * (1.0 - r2).max(0.0).sqrt() + nose].map(|v| v as f32)
        })
        .collect();
    let wave = |k: usize, [x, y]: [f64; 2], c: usize| -> f64 {
        let theta = 2.399963 * k as f64 + 1.1 * c as f64;
        let f = 0.012 + 0.0015 * (k % 32) as f64;
        let (s, co) = theta.sin_cos();
        let (u, v) = (co * x + s * y, -s * x + co * y);
        (f * u + 0.7 * k as f64 + 1.3 * c as f64).sin()
            * (0.6 * f * v + 0.4 * k as f64 - 0.3 * c as f64).cos()
    };
    let columns = |rank: usize, amplitude: &(dyn Fn(usize) -> f64 + Sync), offset: usize| {
        (0..rank)
            .into_par_iter()
            .flat_map_iter(|k| {
                let a = amplitude(k);
                xy.iter()
                    .flat_map(move |&p| (0..3).map(move |c| (a * wave(k + offset, p, c)) as f32))
            })
            .collect::<Vec<f32>>()
    };
    let positions = columns(shape, &|k| 4.0 / (1.0 + k as f64 / 4.0).sqrt(), 0);
    let colors = columns(color, &|_| 0.04, 7);
    let cmean: Vec<f32> = xy
        .iter()
        .flat_map(|&[x, y]| {
            let t = 0.5 + 0.3 * (x * 0.05).sin() * (y * 0.04).cos();
            [0.55 + 0.3 * t, 0.4 + 0.2 * t, 0.3 + 0.15 * t].map(|v| v as f32)
        })
        .collect();
    Morphable {
        triangles: crate::mesh::grid_triangles(grid),
        positions: Basis::new(mean, positions),
        colors: Basis::new(cmean, colors),
    }
}

/// A photo with structure everywhere (so the background histogram spreads over many bins).
pub fn backdrop(w: u32, h: u32) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| {
        let v = |a: u32, b: u32, m: u32| ((a * 37 + b * 91 + (a * b) % 53) % m) as u8;
        let band = ((x / 24 + y / 32) % 3) as u8 * 20;
        Rgb([
            50 + band + v(x, y, 120),
            40 + v(y, x, 150),
            80 + band + v(x + 3, y * 2, 100),
        ])
    })
}

/// The true scene at `size`²: slightly turned, the face's 200 mm height at 1 m spanning 2/3 of the
/// image height, a frontal light with some direction.
pub fn scene(size: u32) -> Scene {
    let mut s = Scene::new(size, size);
    s.pose.yaw = 0.15;
    s.pose.pitch = 0.05;
    s.pose.roll = -0.03;
    s.pose.translation = [2.0, -3.0, -DISTANCE];
    // focal_px = (2/3)·size·distance/height, and focal_px = focal_length / sensor · width.
    s.camera.focal_length = s.camera.sensor_width * (2.0 / 3.0) * DISTANCE / FACE_HEIGHT;
    let mut light = ShLight::ambient(0.8);
    light.coefficients[1] = [0.3, 0.25, 0.2];
    light.coefficients[3] = [0.4, 0.35, 0.3];
    light.coefficients[2] = [0.2, 0.2, 0.2];
    light.coefficients[6] = [-0.1, -0.05, 0.0];
    s.light = light;
    s
}

/// A deterministic value in [−1, 1] for (i, k).
fn noise(i: usize, k: usize) -> f64 {
    let mut z = (i as u64)
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add((k as u64).wrapping_mul(0xBF58_476D_1CE4_E5B9))
        .wrapping_add(0x94D0_49BB_1331_11EB);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// The truth the photo was made from and the proposals around it.
struct Proposals {
    scene: Scene,
    shape: Vec<f64>,
    color: Vec<f64>,
}

#[derive(Clone, Copy)]
enum Kind {
    Shape,
    Pose,
    Light,
    Block,
}

/// Coefficients the block proposal (d) moves: the fit's leading-shape proposals' block.
pub const BLOCK: usize = 10;

impl Proposals {
    fn new(size: u32, shape_rank: usize, color_rank: usize) -> Self {
        Proposals {
            scene: scene(size),
            shape: (0..shape_rank).map(|k| 0.8 * noise(0, k)).collect(),
            color: (0..color_rank).map(|k| 0.8 * noise(1, k)).collect(),
        }
    }

    /// The i-th proposal of a kind; consecutive proposals always differ in what the kind changes.
    fn get(&self, kind: Kind, i: usize) -> (Scene, Vec<f64>, Vec<f64>) {
        let mut s = self.scene;
        let (mut a, mut c) = (self.shape.clone(), self.color.clone());
        let step = 1e-6 * (i % 1000 + 1) as f64;
        match kind {
            Kind::Shape => {
                for (k, v) in a.iter_mut().enumerate() {
                    *v += 0.05 * noise(i + 2, k) + step;
                }
                for (k, v) in c.iter_mut().enumerate() {
                    *v += 0.05 * noise(i + 2, k + 100_000) + step;
                }
            }
            Kind::Pose => {
                s.pose.yaw += 0.004 * noise(i, 1) + step;
                s.pose.pitch += 0.004 * noise(i, 2);
                s.pose.translation[0] += 1.0 * noise(i, 3);
            }
            Kind::Light => {
                s.light.coefficients[0][0] += 0.05 * noise(i, 4) + step;
                s.light.coefficients[3][1] += 0.05 * noise(i, 5);
            }
            Kind::Block => {
                for (k, v) in a.iter_mut().take(BLOCK).enumerate() {
                    *v += 0.05 * noise(i + 2, k) + step;
                }
            }
        }
        (s, a, c)
    }
}

/// One batch of `kind` on `r`: two warm-up evaluations (the first may redo other stages, or
/// compile), then `n` timed ones; without `n`, one timed evaluation first sets it to fill a
/// batch's share of `setup.seconds`. Returns (n, seconds).
fn batch(
    r: &mut dyn Renderer,
    p: &Proposals,
    kind: Kind,
    n: Option<usize>,
    setup: &Setup,
) -> Result<(usize, f64)> {
    let mut i = 0usize;
    let mut eval = |r: &mut dyn Renderer| -> Result<()> {
        let (s, a, c) = p.get(kind, i);
        i += 1;
        let e = r.evaluate(&s, &a, &c)?;
        if !e.log_likelihood.is_finite() {
            return Err(Error::msg(format!(
                "{}: log-likelihood {} is not finite",
                r.backend(),
                e.log_likelihood
            )));
        }
        Ok(())
    };
    eval(r)?;
    eval(r)?;
    let n = match n {
        Some(n) => n,
        None => {
            let t = Instant::now();
            eval(r)?;
            let one = t.elapsed().as_secs_f64().max(1e-6);
            let per_batch = setup.seconds / setup.batches.max(1) as f64;
            ((per_batch / one).ceil() as usize).clamp(setup.min_evaluations, setup.max_evaluations)
        }
    };
    let t = Instant::now();
    for _ in 0..n {
        eval(r)?;
    }
    Ok((n, t.elapsed().as_secs_f64()))
}

/// Every backend and kind in `setup.batches` interleaved rounds (so a burst of other work on
/// the machine hits all of them alike); each keeps its fastest batch.
fn measure_all(
    renderers: &mut [(Backend, Built)],
    p: &Proposals,
    setup: &Setup,
) -> Vec<std::result::Result<[Measurement; 4], String>> {
    let kinds = [Kind::Shape, Kind::Pose, Kind::Light, Kind::Block];
    let mut best: Vec<std::result::Result<[Option<Measurement>; 4], String>> = renderers
        .iter()
        .map(|(_, r)| r.as_ref().map(|_| [None; 4]).map_err(|e| e.clone()))
        .collect();
    for _ in 0..setup.batches.max(1) {
        for ((_, r), slot) in renderers.iter_mut().zip(best.iter_mut()) {
            let (Ok(r), Ok(kept)) = (r.as_mut(), slot.as_mut()) else {
                continue;
            };
            for (k, &kind) in kinds.iter().enumerate() {
                match batch(r.as_mut(), p, kind, kept[k].map(|m| m.evaluations), setup) {
                    Ok((n, seconds)) => {
                        if kept[k].is_none_or(|m| seconds < m.seconds) {
                            kept[k] = Some(Measurement {
                                evaluations: n,
                                seconds,
                            });
                        }
                    }
                    Err(e) => {
                        *slot = Err(e.to_string());
                        break;
                    }
                }
            }
        }
    }
    best.into_iter()
        .map(|b| b.map(|m| m.map(|m| m.expect("every kind ran"))))
        .collect()
}

/// Seconds per submit + map round trip that does no compute: a copy of `bytes` (the
/// partials an evaluation reads back) into a mapped buffer, submitted, mapped and read.
pub fn round_trip(ctx: &gpu::Context, bytes: usize, setup: &Setup) -> Result<f64> {
    let size = (bytes.max(16) as u64).next_multiple_of(4);
    let src = ctx.output(size);
    let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let once = || -> Result<()> {
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(&src, 0, &staging, 0, size);
        ctx.queue.submit([enc.finish()]);
        gpu::read_mapped(&ctx.device, &staging).map(|_| ())
    };
    for _ in 0..3 {
        once()?;
    }
    let t = Instant::now();
    once()?;
    let one = t.elapsed().as_secs_f64().max(1e-6);
    // A fifth of a measurement's time is plenty for a figure this stable.
    let n =
        ((0.2 * setup.seconds / one).ceil() as usize).clamp(setup.min_evaluations.max(10), 2000);
    let mut best = f64::INFINITY;
    for _ in 0..setup.batches.max(1) {
        let t = Instant::now();
        for _ in 0..n {
            once()?;
        }
        best = best.min(t.elapsed().as_secs_f64());
    }
    Ok(best / n as f64)
}

/// The header, and why the device backends are skipped (if they are).
pub fn header(setup: &Setup) -> Header {
    let n = setup.grid * setup.grid;
    Header {
        machine: super::machine(),
        load: std::fs::read_to_string("/proc/loadavg")
            .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
            .unwrap_or_else(|_| "unknown".into()),
        vertices: n,
        triangles: 2 * (setup.grid - 1) * (setup.grid - 1),
        shape_rank: setup.shape_rank,
        color_rank: setup.color_rank,
        basis_bytes: 4 * 3 * n * (setup.shape_rank + setup.color_rank),
        no_gpu: gpu::context()
            .is_none()
            .then(|| "no GPU device: GPU and render-pipeline rows skipped".to_string()),
    }
}

/// A renderer, or why it could not be made.
type Built = std::result::Result<Box<dyn Renderer>, String>;

/// Runs every resolution of `setup`, calling `done` as each finishes.
pub fn run(setup: &Setup, done: &mut dyn FnMut(&Resolution)) -> Result<Vec<Resolution>> {
    let model = Arc::new(face_model(setup.grid, setup.shape_rank, setup.color_rank));
    let pixel = PixelModel::default();
    let mut out = vec![];
    for &size in &setup.resolutions {
        let (start, ticks) = (Instant::now(), super::cpu_ticks());
        let p = Proposals::new(size, setup.shape_rank, setup.color_rank);
        let back = backdrop(size, size);
        let mut cpu = CpuRenderer::new(model.clone(), Arc::new(Target::new(&back)), pixel);
        let buffers = cpu.buffers(&p.scene, &p.shape, &p.color);
        let face_pixels = buffers.covered() as u32;
        let target = Arc::new(Target::new(&buffers.over(&back, 1.0)));
        let mut renderers: Vec<(Backend, Built)> = vec![];
        if gpu::context().is_some() {
            renderers.push((
                Backend::Gpu,
                GpuRenderer::new(model.clone(), target.clone(), pixel)
                    .map(|r| Box::new(r) as Box<dyn Renderer>)
                    .map_err(|e| e.to_string()),
            ));
            renderers.push((
                Backend::RenderPipeline,
                PipelineRenderer::new(model.clone(), target.clone(), pixel)
                    .map(|r| Box::new(r) as Box<dyn Renderer>)
                    .map_err(|e| e.to_string()),
            ));
        }
        renderers.push((
            Backend::Cpu,
            Ok(Box::new(CpuRenderer::new(
                model.clone(),
                target.clone(),
                pixel,
            ))),
        ));
        let read_back = match gpu::context() {
            Some(ctx) => {
                use crate::render::device::{BLOCK, STRIP};
                let pixels = (size * size) as usize;
                let blocks = pixels.div_ceil(STRIP).div_ceil(BLOCK);
                Some(round_trip(ctx, 8 * blocks, setup)?)
            }
            None => None,
        };
        let measured = measure_all(&mut renderers, &p, setup);
        let mut runs = vec![];
        let mut scores = vec![];
        for ((backend, r), m) in renderers.iter_mut().zip(measured) {
            let result = m.and_then(|[shape, pose, light, block]| {
                let r = r.as_mut().map_err(|e| e.clone())?;
                let e = r
                    .evaluate(&p.scene, &p.shape, &p.color)
                    .map_err(|e| e.to_string())?;
                let run = Run {
                    backend: *backend,
                    description: r.backend(),
                    shape,
                    pose,
                    light,
                    block,
                    read_back: match backend {
                        Backend::Cpu => 0.0,
                        _ => read_back.unwrap_or(0.0),
                    },
                };
                let score = Score {
                    log_likelihood: e.log_likelihood,
                    face_pixels: e.face_pixels,
                };
                Ok((run, score))
            });
            match result {
                Ok((run, score)) => {
                    scores.push((*backend, score));
                    runs.push((*backend, Ok(run)));
                }
                Err(e) => runs.push((*backend, Err(e))),
            }
        }
        drop(renderers);
        let score = |b: Backend| scores.iter().find(|(x, _)| *x == b).map(|(_, s)| *s);
        let cpu_score = score(Backend::Cpu).ok_or_else(|| Error::msg("the CPU twin failed"))?;
        let res = Resolution {
            size,
            face_pixels,
            runs,
            check: Check {
                cpu: cpu_score,
                gpu: score(Backend::Gpu),
                pipeline: score(Backend::RenderPipeline),
                background_sum: target.background_sum,
            },
            others_cpu: super::others_share(
                ticks,
                super::cpu_ticks(),
                start.elapsed().as_secs_f64(),
            ),
        };
        done(&res);
        out.push(res);
    }
    Ok(out)
}

fn ms(s: f64) -> String {
    format!("{:.2}", 1e3 * s)
}

impl Header {
    /// What ran, how, and how to read the table.
    pub fn lines(&self, setup: &Setup) -> Vec<String> {
        let sizes: Vec<String> = setup
            .resolutions
            .iter()
            .map(|&s| {
                if s == DEFAULT_FITTING {
                    format!(
                        "{s}² (the default fitting resolution: a {s}×{s} crop in which the \
                         landmarks' bounding box's longer side is {} px)",
                        s * 2 / 3
                    )
                } else {
                    format!("{s}²")
                }
            })
            .collect();
        let mut l = vec![
            format!("machine: {}", self.machine),
            if setup.seconds > 0.0 {
                format!(
                    "load average at the start: {} (other work on this machine slows every \
                     figure; each is the fastest of {} interleaved batches of ~{:.1} s)",
                    self.load,
                    setup.batches.max(1),
                    setup.seconds / setup.batches.max(1) as f64
                )
            } else {
                format!(
                    "load average at the start: {}; quick run: {} evaluations per figure, not \
                     timings",
                    self.load, setup.min_evaluations
                )
            },
            format!(
                "model: synthetic dome face, {} vertices, {} triangles, {} position + {} colour \
                 components ({:.1} MB of f32 basis columns read per shape+colour instance)",
                self.vertices,
                self.triangles,
                self.shape_rank,
                self.color_rank,
                self.basis_bytes as f64 / 1e6
            ),
            format!(
                "photo: structured synthetic backdrop with the face rendered over it; the face \
                 ({FACE_HEIGHT} mm tall at {DISTANCE} mm) fills 2/3 of the image height"
            ),
            format!("resolutions: {}", sizes.join(", ")),
            format!(
                "proposals: (a) all shape + colour coefficients new every evaluation (full \
                 instance, normals, raster, shade); (b) pose only (raster, shade); (c) light only \
                 (shade, reduce, read-back); (d) the leading {BLOCK} shape coefficients only, as \
                 the fit's block proposals (instance by the changed columns, normals, raster, \
                 shade)"
            ),
            "breakdown (ms per evaluation, by differences): instance = t(a) − t(b), block = \
             t(d) − t(b), raster = t(b) − t(c), shade (+ reduce) = t(c) − read-back, read-back \
             = a submit + map round trip of the partial sums without compute (measured); ×CPU = \
             evaluations/s over the CPU twin's in this process"
                .into(),
        ];
        if let Some(n) = &self.no_gpu {
            l.push(format!("note: {n}"));
        }
        l.push(String::new());
        l.push(format!(
            "{:>5} {:<22} {:>8} {:>5} {:>8} {:>5} {:>8} {:>5} {:>8} {:>5} | {:>8} {:>6} {:>6} {:>6} {:>9}",
            "size",
            "backend",
            "(a) ev/s",
            "×CPU",
            "(b) ev/s",
            "×CPU",
            "(c) ev/s",
            "×CPU",
            "(d) ev/s",
            "×CPU",
            "instance",
            "block",
            "raster",
            "shade",
            "read-back"
        ));
        l
    }
}

impl Resolution {
    /// The table rows of this resolution and its GPU = CPU check line.
    pub fn lines(&self) -> Vec<String> {
        let mut l = vec![];
        let cpu = self.run(Backend::Cpu).map(|r| r.rates());
        for (backend, r) in &self.runs {
            let size = format!("{}²", self.size);
            match r {
                Err(e) => l.push(format!("{size:>5} {:<22} failed: {e}", backend.label())),
                Ok(r) => {
                    let rates = r.rates();
                    let ratio = |i: usize| match cpu {
                        Some(c) => format!("{:.2}", rates[i] / c[i]),
                        None => "-".into(),
                    };
                    let b = r.breakdown();
                    let rb = match backend {
                        Backend::Cpu => "-".to_string(),
                        _ => ms(b.read_back),
                    };
                    l.push(format!(
                        "{size:>5} {:<22} {:>8.1} {:>5} {:>8.1} {:>5} {:>8.1} {:>5} {:>8.1} {:>5} | {:>8} {:>6} {:>6} {:>6} {:>9}",
                        backend.label(),
                        rates[0],
                        ratio(0),
                        rates[1],
                        ratio(1),
                        rates[2],
                        ratio(2),
                        rates[3],
                        ratio(3),
                        ms(b.instance),
                        ms(b.block_instance),
                        ms(b.raster),
                        ms(b.shade),
                        rb
                    ));
                }
            }
        }
        let c = &self.check;
        let mut check = format!(
            "check {}²: same scene, ℓ CPU twin {:.3} ({} face pixels; photo {})",
            self.size, c.cpu.log_likelihood, c.cpu.face_pixels, self.face_pixels
        );
        for (name, s) in [("GPU", c.gpu), ("render pipeline", c.pipeline)] {
            if let Some(s) = s {
                let (rel, face) = c.relative(&s);
                check += &format!(
                    "; {name} {:.3}: rel. difference {rel:.1e} (face part {face:.1e}), {} face pixels",
                    s.log_likelihood, s.face_pixels
                );
            }
        }
        l.push(check);
        if self.others_cpu.is_finite() {
            l.push(format!(
                "load {}²: other processes used {:.0}% of the machine's CPU time meanwhile",
                self.size,
                100.0 * self.others_cpu
            ));
        }
        l
    }
}

/// `run`, printing each resolution's rows as it finishes.
fn run_printing(setup: &Setup, out: &mut dyn FnMut(String)) -> Result<Vec<Resolution>> {
    run(setup, &mut |r| {
        for l in r.lines() {
            out(l);
        }
    })
}

/// `bench render` as lines: the header, each resolution's rows as it finishes, the summary.
pub fn report(setup: &Setup, out: &mut dyn FnMut(String)) -> Result<()> {
    let header = header(setup);
    for l in header.lines(setup) {
        out(l);
    }
    let done = run_printing(setup, out)?;
    out(String::new());
    for l in summary(&header, &done) {
        out(l);
    }
    if let Some(grid) = setup.fitting_grid {
        let fitting = Setup {
            grid,
            resolutions: vec![DEFAULT_FITTING],
            fitting_grid: None,
            ..setup.clone()
        };
        let header = self::header(&fitting);
        out(String::new());
        out(format!(
            "the same at {DEFAULT_FITTING}² on the mesh a fit renders (`fit --fitting-vertices` \
             15000 decimates the model to about that): {} vertices, {} triangles ({:.1} MB of \
             basis columns per shape+colour instance)",
            header.vertices,
            header.triangles,
            header.basis_bytes as f64 / 1e6
        ));
        let done = run_printing(&fitting, out)?;
        for l in summary(&header, &done) {
            out(l);
        }
    }
    Ok(())
}

/// Which proposal kinds reach the target at the default fitting resolution, and what limits
/// the rest (the largest stage of each kind that misses it).
pub fn summary(header: &Header, resolutions: &[Resolution]) -> Vec<String> {
    let mut l = vec![format!(
        "target: ≥ {TARGET_RATE} evaluations/s at {DEFAULT_FITTING}² (the default fitting resolution) on this machine"
    )];
    let Some(res) = resolutions.iter().find(|r| r.size == DEFAULT_FITTING) else {
        l.push(format!("  ({DEFAULT_FITTING}² was not run)"));
        return l;
    };
    let names = ["(a) shape", "(b) pose", "(c) light", "(d) shape block"];
    for (backend, r) in &res.runs {
        let Ok(r) = r else {
            l.push(format!("  {}: did not run", backend.label()));
            continue;
        };
        let rates = r.rates();
        let b = r.breakdown();
        let reach: Vec<String> = (0..4)
            .filter(|&i| rates[i] >= TARGET_RATE)
            .map(|i| format!("{} {:.0}/s", names[i], rates[i]))
            .collect();
        let mut miss = vec![];
        for i in (0..4).filter(|&i| rates[i] < TARGET_RATE) {
            let instance = match i {
                0 => vec![("instance + normals", b.instance)],
                3 => vec![("block instance + normals", b.block_instance)],
                _ => vec![],
            };
            let later = [
                ("transform + raster", b.raster),
                ("shade + reduce", b.shade),
                ("read-back", b.read_back),
            ];
            let skip = if i == 2 { 1 } else { 0 };
            let stages: Vec<(&str, f64)> = instance
                .into_iter()
                .chain(later.into_iter().skip(skip))
                .collect();
            let (stage, t) = stages
                .iter()
                .copied()
                .max_by(|x, y| x.1.total_cmp(&y.1))
                .unwrap_or(("?", 0.0));
            let total = r.kind(i).seconds_per_evaluation();
            let mut why = format!(
                "{} {:.0}/s, limited by {stage} ({} of {} ms",
                names[i],
                rates[i],
                ms(t),
                ms(total)
            );
            if t > 0.0 {
                match stage {
                    "instance + normals" => {
                        why += &format!(
                            "; it reads the {:.0} MB basis every evaluation: {:.1} GB/s",
                            header.basis_bytes as f64 / 1e6,
                            header.basis_bytes as f64 / t / 1e9
                        )
                    }
                    "transform + raster" => {
                        why +=
                            &format!("; {:.2} µs per triangle", 1e6 * t / header.triangles as f64)
                    }
                    "shade + reduce" => {
                        why += &format!(
                            "; {:.0} ns per pixel",
                            1e9 * t / (res.size as f64 * res.size as f64)
                        )
                    }
                    _ => {}
                }
            }
            why += ")";
            miss.push(why);
        }
        let mut line = format!("  {}: ", backend.label());
        if reach.is_empty() {
            line += "no kind reaches it";
        } else {
            line += &format!("reaches it for {}", reach.join(", "));
        }
        if !miss.is_empty() {
            line += &format!("; misses it for {}", miss.join("; "));
        }
        l.push(line);
    }
    l
}
