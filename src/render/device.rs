//! The image likelihood on the device: `shaders/{instance,normals,transform,raster,
//! shade_likelihood}.wgsl`, each beside its CPU twin (`instance`, `raster`, `shade`). The bases,
//! triangles and the photo stay resident; an evaluation uploads the coefficients that changed and
//! the 288-byte view, runs only the passes whose inputs changed (as `engine::CpuRenderer` does),
//! and reads back one (sum, count) pair per 256 pixels, which the host adds in f64.

use super::engine::{as_f32, Evaluation, Keys, Renderer, Timings};
use super::instance::{Adjacency, Update};
use super::likelihood::{PixelModel, Target};
use super::morphable::{Basis, Morphable};
use super::scene::{Scene, View};
use crate::error::{Error, Result};
use crate::gpu::{self, Binding, Context};
use std::sync::Arc;
use std::time::Instant;

pub(crate) const COMMON: &str = include_str!("../../shaders/render_common.wgsl");
pub(crate) const INSTANCE: &str = include_str!("../../shaders/instance.wgsl");
pub(crate) const NORMALS: &str = include_str!("../../shaders/normals.wgsl");
pub(crate) const TRANSFORM: &str = include_str!("../../shaders/transform.wgsl");
const RASTER: &str = include_str!("../../shaders/raster.wgsl");
pub(crate) const SHADE: &str = include_str!("../../shaders/shade_likelihood.wgsl");
pub(crate) const REDUCE: &str = include_str!("../../shaders/reduce.wgsl");
pub(crate) const DELTA: &str = include_str!("../../shaders/instance_delta.wgsl");
/// Pixels per shading invocation (`STRIP` in shade_likelihood.wgsl) and strips per partial sum
/// (`BLOCK` in reduce.wgsl).
pub(crate) const STRIP: usize = 8;
pub(crate) const BLOCK: usize = 32;

pub(crate) fn source(stage: &str) -> String {
    format!("{COMMON}\n{stage}")
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct Chunk {
    dim: u32,
    k0: u32,
    count: u32,
    accumulate: u32,
}

/// Workgroup grid for `n` invocations of 1-D groups of `size` (2-D past the per-dimension limit).
pub(crate) fn grid(ctx: &Context, n: usize, size: usize) -> [u32; 3] {
    let groups = n.div_ceil(size).max(1) as u32;
    let max = ctx.limits.max_compute_workgroups_per_dimension;
    if groups <= max {
        [groups, 1, 1]
    } else {
        [max, groups.div_ceil(max), 1]
    }
}

/// One part (positions or colours) resident on the device: columns in chunks that fit a binding.
pub(crate) struct Part {
    alpha: wgpu::Buffer,
    pub(crate) rank: usize,
    pub(crate) out: wgpu::Buffer,
    /// (bind group, workgroups) per chunk, dispatched in order.
    chunks: Vec<wgpu::BindGroup>,
    groups: [u32; 3],
    /// For a basis in one chunk: the delta pass's bind group, its uniform and change list.
    delta: Option<(wgpu::BindGroup, wgpu::Buffer, wgpu::Buffer)>,
    groups_dim4: u32,
}

/// What stays on the device for a model and a photo, whatever rasterizes it: the two bases
/// (`Part`s), the triangles and their vertex adjacency, per-vertex normals and screen positions,
/// the photo with its background density, the likelihood's terms and partial sums, the view.
/// The compute renderer and the render-pipeline baseline share it.
pub(crate) struct Resident {
    pub positions: Part,
    pub colors: Part,
    pub tris: wgpu::Buffer,
    pub offsets: wgpu::Buffer,
    pub around: wgpu::Buffer,
    pub normals: wgpu::Buffer,
    pub screen: wgpu::Buffer,
    pub eye_normals: wgpu::Buffer,
    pub photo: wgpu::Buffer,
    pub terms: wgpu::Buffer,
    pub partials: wgpu::Buffer,
    pub staging: wgpu::Buffer,
    pub count: wgpu::Buffer,
    pub view: wgpu::Buffer,
    pub tiles: [u32; 3],
    pub blocks: usize,
}

impl Resident {
    pub fn new(
        ctx: &Context,
        instance: &wgpu::ComputePipeline,
        delta: &wgpu::ComputePipeline,
        m: &Morphable,
        target: &Target,
    ) -> Result<Resident> {
        let n = m.vertex_count();
        let positions = Part::new(ctx, instance, delta, &m.positions)?;
        let colors = Part::new(ctx, instance, delta, &m.colors)?;
        let storage = wgpu::BufferUsages::STORAGE;
        let tris = ctx.buffer_init(bytemuck::cast_slice(&m.triangles), storage);
        let adj = Adjacency::new(&m.triangles, n);
        let offsets = ctx.buffer_init(bytemuck::cast_slice(&adj.offsets), storage);
        let around = ctx.buffer_init(bytemuck::cast_slice(&adj.triangles), storage);
        let vec4s = |count: usize| ctx.buffer((16 * count) as u64, storage);
        let photo: Vec<[f32; 4]> = target
            .colors
            .iter()
            .zip(&target.background)
            .map(|(c, &b)| [c[0], c[1], c[2], b])
            .collect();
        let strips = target.pixels().div_ceil(STRIP);
        let blocks = strips.div_ceil(BLOCK);
        Ok(Resident {
            positions,
            colors,
            tris,
            offsets,
            around,
            normals: vec4s(n),
            screen: vec4s(n),
            eye_normals: vec4s(n),
            photo: ctx.buffer_init(bytemuck::cast_slice(&photo), storage),
            terms: ctx.buffer((8 * strips) as u64, storage),
            partials: ctx.buffer((8 * blocks) as u64, storage | wgpu::BufferUsages::COPY_SRC),
            staging: ctx.buffer(
                (8 * blocks) as u64,
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
            count: ctx.uniform(&[strips as u32, 0, 0, 0]),
            view: ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: None,
                size: std::mem::size_of::<View>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            tiles: grid(ctx, strips, 64),
            blocks,
        })
    }
}

pub struct GpuRenderer {
    ctx: &'static Context,
    pub morphable: Arc<Morphable>,
    pub target: Arc<Target>,
    pub pixel: PixelModel,
    positions: Part,
    colors: Part,
    view: wgpu::Buffer,
    depth: wgpu::Buffer,
    ids: wgpu::Buffer,
    rendered: wgpu::Buffer,
    partials: wgpu::Buffer,
    staging: wgpu::Buffer,
    tiles: [u32; 3],
    /// Keep the rendered colours for `read_colors` (off in fits: it costs bandwidth).
    pub keep_colors: bool,
    pipelines: [Arc<wgpu::ComputePipeline>; 8],
    groups: [wgpu::BindGroup; 6],
    blocks: usize,
    vertex_groups: [u32; 3],
    triangle_groups: [u32; 3],
    keys: Keys,
    last: Option<Evaluation>,
    timings: Timings,
}

/// `buffers` bound at 0, 1, … of `pipeline`'s group 0.
pub(crate) fn bind(
    ctx: &Context,
    pipeline: &wgpu::ComputePipeline,
    buffers: &[&wgpu::Buffer],
) -> wgpu::BindGroup {
    bind_layout(ctx, &pipeline.get_bind_group_layout(0), buffers)
}

pub(crate) fn bind_layout(
    ctx: &Context,
    layout: &wgpu::BindGroupLayout,
    buffers: &[&wgpu::Buffer],
) -> wgpu::BindGroup {
    let entries: Vec<_> = buffers
        .iter()
        .enumerate()
        .map(|(i, b)| wgpu::BindGroupEntry {
            binding: i as u32,
            resource: b.as_entire_binding(),
        })
        .collect();
    ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout,
        entries: &entries,
    })
}

impl Part {
    pub(crate) fn new(
        ctx: &Context,
        pipeline: &wgpu::ComputePipeline,
        delta_pipeline: &wgpu::ComputePipeline,
        basis: &Basis,
    ) -> Result<Part> {
        let dim = basis.dim();
        // Whole vec4s per column for the shader's 4-wide loads.
        let dim4 = dim.div_ceil(4);
        let padded = |v: &[f32]| -> Vec<f32> {
            let mut out = Vec::with_capacity(4 * dim4 * v.len().div_ceil(dim.max(1)).max(1));
            for c in v.chunks(dim) {
                out.extend_from_slice(c);
                out.resize(out.len() + 4 * dim4 - dim, 0.0);
            }
            out
        };
        let rank = basis.rank();
        if 16 * dim4 > ctx.max_binding() as usize {
            return Err(Error::gpu(format!(
                "a model of {} vertices does not fit one {} MiB binding",
                dim / 3,
                ctx.max_binding() >> 20
            )));
        }
        let max = (ctx.max_binding() as usize / (16 * dim4)).max(1);
        let mean = ctx.buffer_init(
            bytemuck::cast_slice(&padded(&basis.mean)),
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::empty(),
        );
        let alpha = ctx.buffer_init(
            &vec![0u8; 4 * rank],
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        );
        let out = ctx.buffer((16 * dim4) as u64, wgpu::BufferUsages::STORAGE);
        let mut chunks = vec![];
        let ranges: Vec<(usize, usize)> = if rank == 0 {
            vec![(0, 0)]
        } else {
            gpu::chunks(rank, max).collect()
        };
        let single = ranges.len() == 1 && rank > 0;
        let mut delta = None;
        for (i, (k0, count)) in ranges.into_iter().enumerate() {
            let columns = ctx.buffer_init(
                bytemuck::cast_slice(&padded(&basis.columns[k0 * dim..(k0 + count) * dim])),
                wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::empty(),
            );
            let params = ctx.uniform(&Chunk {
                dim: dim4 as u32,
                k0: k0 as u32,
                count: count as u32,
                accumulate: (i > 0) as u32,
            });
            chunks.push(bind(
                ctx,
                pipeline,
                &[&params, &columns, &alpha, &mean, &out],
            ));
            if single {
                let uniform = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: None,
                    size: 16,
                    usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
                let changes = ctx.buffer_init(
                    &vec![0u8; 8 * rank],
                    wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                );
                let group = bind(ctx, delta_pipeline, &[&uniform, &columns, &changes, &out]);
                delta = Some((group, uniform, changes));
            }
        }
        Ok(Part {
            alpha,
            rank,
            out,
            chunks,
            groups: grid(ctx, dim4, 64),
            groups_dim4: dim4 as u32,
            delta,
        })
    }

    /// Uploads what `update` needs and returns whether the delta pass applies (else the full one).
    pub(crate) fn prepare(&self, q: &wgpu::Queue, update: Update, new: &[f32]) -> bool {
        if self.rank == 0 {
            return false;
        }
        match (update, &self.delta) {
            (Update::Delta(c), Some((_, uniform, changes))) => {
                let list: Vec<[u32; 2]> = c.iter().map(|&(k, d)| [k, d.to_bits()]).collect();
                q.write_buffer(changes, 0, bytemuck::cast_slice(&list));
                let count = [self.groups_dim4, list.len() as u32, 0, 0];
                q.write_buffer(uniform, 0, bytemuck::cast_slice(&count));
                true
            }
            _ => {
                q.write_buffer(&self.alpha, 0, bytemuck::cast_slice(new));
                false
            }
        }
    }

    pub(crate) fn encode_delta(
        &self,
        pass: &mut wgpu::ComputePass,
        pipeline: &wgpu::ComputePipeline,
    ) {
        let (group, _, _) = self.delta.as_ref().expect("prepared for a delta");
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, group, &[]);
        pass.dispatch_workgroups(self.groups[0], self.groups[1], self.groups[2]);
    }

    pub(crate) fn encode(&self, pass: &mut wgpu::ComputePass, pipeline: &wgpu::ComputePipeline) {
        pass.set_pipeline(pipeline);
        for g in &self.chunks {
            pass.set_bind_group(0, g, &[]);
            pass.dispatch_workgroups(self.groups[0], self.groups[1], self.groups[2]);
        }
    }
}

/// Refuses, before any buffer exists, an image or mesh whose per-pixel or per-vertex buffers
/// (16 bytes each) would exceed the device's storage binding limit: wgpu would panic in validation.
fn check_limits(ctx: &Context, morphable: &Morphable, target: &Target) -> Result<()> {
    let max = ctx.max_binding();
    let mib = |b: u64| b as f64 / (1024.0 * 1024.0);
    let pixel_bytes = 16 * target.pixels() as u64;
    if pixel_bytes > max {
        let side = ((max / 16) as f64).sqrt().floor();
        return Err(Error::usage(format!(
            "--size {}: the {} × {} fitting image needs {:.0} MiB per buffer on the GPU, over the \
             device's storage binding limit of {:.0} MiB (the largest --size here is {side}; or \
             use --backend cpu)",
            target.width,
            target.width,
            target.height,
            mib(pixel_bytes),
            mib(max)
        )));
    }
    let vertex_bytes = 16 * morphable.vertex_count() as u64;
    if vertex_bytes > max {
        return Err(Error::usage(format!(
            "--fitting-vertices: {} rendered vertices need {:.0} MiB per buffer on the GPU, over \
             the device's storage binding limit of {:.0} MiB",
            morphable.vertex_count(),
            mib(vertex_bytes),
            mib(max)
        )));
    }
    Ok(())
}

impl GpuRenderer {
    /// On the process's GPU; an error if there is none.
    pub fn new(morphable: Arc<Morphable>, target: Arc<Target>, pixel: PixelModel) -> Result<Self> {
        let ctx = gpu::required()?;
        check_limits(ctx, &morphable, &target)?;
        use Binding::{Read as R, ReadWrite as W, Uniform as U};
        let pipelines = [
            ctx.pipeline(&source(INSTANCE), &[U, R, R, R, W])?,
            ctx.pipeline(&source(NORMALS), &[U, R, R, R, R, W])?,
            ctx.pipeline(&source(TRANSFORM), &[U, R, R, W, W])?,
            ctx.pipeline(&source(RASTER), &[U, R, R, W, W])?,
            ctx.pipeline(
                &source(&RASTER.replace("const MODE: u32 = 0u;", "const MODE: u32 = 1u;")),
                &[U, R, R, W, W],
            )?,
            ctx.pipeline(&source(SHADE), &[U, R, R, R, R, R, R, W, W])?,
            ctx.pipeline(REDUCE, &[U, R, W])?,
            ctx.pipeline(&source(DELTA), &[U, R, R, W])?,
        ];
        let Resident {
            positions,
            colors,
            tris,
            offsets,
            around,
            normals,
            screen,
            eye_normals,
            photo,
            terms,
            partials,
            staging,
            count,
            view,
            tiles,
            blocks,
        } = Resident::new(ctx, &pipelines[0], &pipelines[7], &morphable, &target)?;
        let (m, n) = (&morphable, morphable.vertex_count());
        let pixels = target.pixels();
        let clearable = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_DST
            | wgpu::BufferUsages::COPY_SRC;
        let depth = ctx.buffer((4 * pixels) as u64, clearable);
        let ids = ctx.buffer((4 * pixels) as u64, clearable);
        let rendered = ctx.buffer(
            (16 * pixels) as u64,
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        );
        let groups = [
            bind(
                ctx,
                &pipelines[1],
                &[&view, &positions.out, &tris, &offsets, &around, &normals],
            ),
            bind(
                ctx,
                &pipelines[2],
                &[&view, &positions.out, &normals, &screen, &eye_normals],
            ),
            bind(ctx, &pipelines[3], &[&view, &screen, &tris, &depth, &ids]),
            bind(ctx, &pipelines[4], &[&view, &screen, &tris, &depth, &ids]),
            bind(
                ctx,
                &pipelines[5],
                &[
                    &view,
                    &screen,
                    &eye_normals,
                    &colors.out,
                    &tris,
                    &ids,
                    &photo,
                    &terms,
                    &rendered,
                ],
            ),
            bind(ctx, &pipelines[6], &[&count, &terms, &partials]),
        ];
        Ok(GpuRenderer {
            ctx,
            vertex_groups: grid(ctx, n, 256),
            triangle_groups: grid(ctx, m.triangles.len(), 64),
            morphable,
            target,
            pixel,
            positions,
            colors,
            view,
            depth,
            ids,
            rendered,
            partials,
            staging,
            tiles,
            keep_colors: false,
            pipelines,
            groups,
            blocks,
            keys: Keys::default(),
            last: None,
            timings: Timings::default(),
        })
    }

    /// `new` when a hardware GPU context exists (None without one, on a CPU device, or on
    /// FACEMORPH_BACKEND=cpu): what `--backend auto` fits with.
    pub fn auto(
        morphable: Arc<Morphable>,
        target: Arc<Target>,
        pixel: PixelModel,
    ) -> Result<Option<Self>> {
        match gpu::context() {
            // A software Vulkan device (lavapipe) rasterizes on the same cores as the CPU twin,
            // and slower: one full fit took 60–66 s on llvmpipe against 27–28 s on the twin
            // (2-core Xeon, `bench fit`).
            Some(c) if c.info.device_type == wgpu::DeviceType::Cpu => Ok(None),
            Some(_) => Self::new(morphable, target, pixel).map(Some),
            None => Ok(None),
        }
    }

    fn read(&self, buffer: &wgpu::Buffer, bytes: usize) -> Result<Vec<u8>> {
        let out = self.ctx.buffer(
            (bytes) as u64,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        );
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(buffer, 0, &out, 0, bytes as u64);
        self.ctx.queue.submit([enc.finish()]);
        let mut data = gpu::read_mapped(&self.ctx.device, &out)?;
        data.truncate(bytes);
        Ok(data)
    }

    /// The last evaluation's triangle per pixel (`count − index`, 0 = none), as
    /// `raster::Visibility::ids`.
    pub fn read_ids(&self) -> Result<Vec<u32>> {
        let d = self.read(&self.ids, 4 * self.target.pixels())?;
        Ok(bytemuck::cast_slice(&d).to_vec())
    }

    /// The last evaluation's rendered colours: Some(rgb) on face pixels (with `keep_colors`).
    pub fn read_colors(&self) -> Result<Vec<Option<[f32; 3]>>> {
        let d = self.read(&self.rendered, 16 * self.target.pixels())?;
        let px: &[[f32; 4]] = bytemuck::cast_slice(&d);
        Ok(px
            .iter()
            .map(|p| (p[3] != 0.0).then_some([p[0], p[1], p[2]]))
            .collect())
    }
}

impl Renderer for GpuRenderer {
    fn evaluate(&mut self, scene: &Scene, positions: &[f64], colors: &[f64]) -> Result<Evaluation> {
        let t0 = Instant::now();
        let m = self.morphable.clone();
        let mut view = View::new(scene, m.triangles.len(), m.vertex_count(), &self.pixel);
        view.offset[3] = self.keep_colors as u32 as f32;
        let q = &self.ctx.queue;
        let pa = as_f32(positions, self.positions.rank);
        let ca = as_f32(colors, self.colors.rank);
        let c = self.keys.advance(view, scene, pa, ca);
        let (new_shape, new_colors, new_geometry) =
            (c.positions.is_some(), c.colors.is_some(), c.geometry);
        let shape_delta = c.positions.is_some_and(|u| {
            self.positions
                .prepare(q, u, self.keys.positions.as_deref().unwrap())
        });
        let color_delta = c.colors.is_some_and(|u| {
            self.colors
                .prepare(q, u, self.keys.colors.as_deref().unwrap())
        });
        let reshade = c.shading;
        self.timings.evaluations += 1;
        if let (false, Some(last)) = (reshade, self.last) {
            return Ok(last);
        }
        q.write_buffer(&self.view, 0, bytemuck::bytes_of(&view));
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        if new_geometry {
            enc.clear_buffer(&self.depth, 0, None);
            enc.clear_buffer(&self.ids, 0, None);
        }
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            let [vg, tg] = [self.vertex_groups, self.triangle_groups];
            if shape_delta {
                self.positions.encode_delta(&mut pass, &self.pipelines[7]);
            } else if new_shape {
                self.positions.encode(&mut pass, &self.pipelines[0]);
            }
            if new_shape {
                pass.set_pipeline(&self.pipelines[1]);
                pass.set_bind_group(0, &self.groups[0], &[]);
                pass.dispatch_workgroups(vg[0], vg[1], vg[2]);
            }
            if color_delta {
                self.colors.encode_delta(&mut pass, &self.pipelines[7]);
            } else if new_colors {
                self.colors.encode(&mut pass, &self.pipelines[0]);
            }
            if new_geometry {
                for (p, g, n) in [(2, 1, vg), (3, 2, tg), (4, 3, tg)] {
                    pass.set_pipeline(&self.pipelines[p]);
                    pass.set_bind_group(0, &self.groups[g], &[]);
                    pass.dispatch_workgroups(n[0], n[1], n[2]);
                }
            }
            pass.set_pipeline(&self.pipelines[5]);
            pass.set_bind_group(0, &self.groups[4], &[]);
            pass.dispatch_workgroups(self.tiles[0], self.tiles[1], self.tiles[2]);
            pass.set_pipeline(&self.pipelines[6]);
            pass.set_bind_group(0, &self.groups[5], &[]);
            pass.dispatch_workgroups(self.blocks.div_ceil(64) as u32, 1, 1);
        }
        let bytes = (8 * self.blocks) as u64;
        enc.copy_buffer_to_buffer(&self.partials, 0, &self.staging, 0, bytes);
        q.submit([enc.finish()]);
        let t1 = Instant::now();
        let data = gpu::read_mapped(&self.ctx.device, &self.staging).inspect_err(|_| {
            // What the device holds is unknown now: the next evaluation redoes everything.
            self.keys = Keys::default();
            self.last = None;
        })?;
        let partials: &[[f32; 2]] = bytemuck::cast_slice(&data[..bytes as usize]);
        let (mut sum, mut count) = (0.0f64, 0u32);
        for p in partials {
            sum += p[0] as f64;
            count += p[1] as u32;
        }
        self.timings.read_back += t1.elapsed();
        self.timings.shade += t1 - t0;
        let e = Evaluation {
            log_likelihood: self.target.background_sum + sum,
            face_pixels: count,
        };
        self.last = Some(e);
        Ok(e)
    }

    fn timings(&self) -> Timings {
        self.timings
    }

    fn backend(&self) -> String {
        self.ctx.describe()
    }
}
