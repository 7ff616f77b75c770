//! A baseline for `bench render` (bench-only, no CPU twin): the likelihood of
//! `render::device::GpuRenderer` with visibility from wgpu's render pipeline instead of the
//! two-pass atomic compute rasterizer. The same WGSL sources (`shaders/{instance,instance_delta,
//! normals,transform,shade_likelihood,reduce}.wgsl`, the render stages after `render_common.wgsl`)
//! compute the instance (in full or by the changed columns, as the device renderer decides with
//! `render::instance::plan`), normals, screen positions and the reduced likelihood, with the
//! device renderer's buffer layouts; a vertex + fragment pipeline draws the transformed triangles
//! (vertex pulling from the `screen` and triangle buffers, `3 · triangles` vertices, no index
//! buffer) with a hardware depth test (Depth32Float, greater 1/w wins) into an R32Uint target
//! holding `count − triangle` (0 = none), exactly what the compute rasterizer leaves in its ids
//! buffer; a copy moves that texture into the buffer the shade pass reads.
//!
//! Differences from the compute rasterizer, acceptable for a timing baseline: coverage follows
//! the device's top-left fill rule rather than "centre inside or on an edge", and depth is the
//! rasterizer's interpolation of 1/w, so pixels on shared edges and exact depth ties may name
//! the neighbouring triangle. The copy needs rows of a multiple of 256 bytes: widths are
//! multiples of 64.

use crate::error::{Error, Result};
use crate::gpu::{self, Binding, Context};
use crate::render::device::{
    bind_layout as bind, grid, source, Part, Resident, DELTA, INSTANCE, NORMALS, REDUCE, SHADE,
    TRANSFORM,
};
use crate::render::engine::{as_f32, Evaluation, Keys, Renderer, Timings};
use crate::render::likelihood::{PixelModel, Target};
use crate::render::morphable::Morphable;
use crate::render::scene::{Scene, View};
use std::sync::Arc;
use std::time::Instant;

/// The transformed triangles through the fixed-function rasterizer: pixel coordinates to NDC,
/// depth = near/w in (0, 1] so the nearest surface has the greatest depth; undrawable triangles
/// (a vertex outside near/far) collapse to a point off screen.
const RASTER: &str = r#"
@group(0) @binding(0) var<uniform> view: View;
@group(0) @binding(1) var<storage, read> screen: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> triangles: array<u32>;

struct Varyings {
    @builtin(position) position: vec4<f32>,
    @location(0) @interpolate(flat) id: u32,
}

@vertex
fn vs(@builtin(vertex_index) i: u32) -> Varyings {
    let t = i / 3u;
    let a = screen[triangles[3u * t]];
    let b = screen[triangles[3u * t + 1u]];
    let c = screen[triangles[3u * t + 2u]];
    var out: Varyings;
    out.id = view.size.z - t;
    if (a.w == 0.0 || b.w == 0.0 || c.w == 0.0) {
        out.position = vec4<f32>(-2.0, -2.0, 0.5, 1.0);
        return out;
    }
    let p = screen[triangles[i]];
    let w = f32(view.size.x);
    let h = f32(view.size.y);
    out.position = vec4<f32>(2.0 * p.x / w - 1.0, 1.0 - 2.0 * p.y / h, p.z * view.centre_near_far.z, 1.0);
    return out;
}

@fragment
fn fs(v: Varyings) -> @location(0) u32 {
    return v.id;
}
"#;

pub struct PipelineRenderer {
    ctx: &'static Context,
    pub morphable: Arc<Morphable>,
    pub target: Arc<Target>,
    pub pixel: PixelModel,
    positions: Part,
    colors: Part,
    view: wgpu::Buffer,
    ids: wgpu::Buffer,
    ids_texture: wgpu::Texture,
    ids_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
    partials: wgpu::Buffer,
    staging: wgpu::Buffer,
    /// Shading workgroups (64 invocations of `STRIP` pixels each) and partial sums.
    tiles: [u32; 3],
    blocks: usize,
    /// instance, normals, transform, shade, reduce, instance delta.
    compute: [Arc<wgpu::ComputePipeline>; 6],
    raster: wgpu::RenderPipeline,
    /// normals, transform, raster, shade, reduce.
    groups: [wgpu::BindGroup; 5],
    vertex_groups: [u32; 3],
    keys: Keys,
    last: Option<Evaluation>,
    timings: Timings,
}

impl PipelineRenderer {
    /// On the process's GPU; an error if there is none or the width is not a multiple of 64.
    pub fn new(morphable: Arc<Morphable>, target: Arc<Target>, pixel: PixelModel) -> Result<Self> {
        let ctx = gpu::required()?;
        let (width, height) = (target.width, target.height);
        if (4 * width) % wgpu::COPY_BYTES_PER_ROW_ALIGNMENT != 0 {
            return Err(Error::gpu(format!(
                "the render-pipeline baseline copies rows of 256-byte multiples: width {width} \
                 is not a multiple of 64"
            )));
        }
        use Binding::{Read as R, ReadWrite as W, Uniform as U};
        let compute = [
            ctx.pipeline(&source(INSTANCE), &[U, R, R, R, W])?,
            ctx.pipeline(&source(NORMALS), &[U, R, R, R, R, W])?,
            ctx.pipeline(&source(TRANSFORM), &[U, R, R, W, W])?,
            ctx.pipeline(&source(SHADE), &[U, R, R, R, R, R, R, W, W])?,
            ctx.pipeline(REDUCE, &[U, R, W])?,
            ctx.pipeline(&source(DELTA), &[U, R, R, W])?,
        ];
        let scope = ctx.device.push_error_scope(wgpu::ErrorFilter::Validation);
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
        } = Resident::new(ctx, &compute[0], &compute[5], &morphable, &target)?;
        let n = morphable.vertex_count();
        let pixels = target.pixels();
        let ids = ctx.buffer(
            (4 * pixels) as u64,
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        );
        let rendered = ctx.buffer((16 * pixels) as u64, wgpu::BufferUsages::STORAGE);
        let texture = |format: wgpu::TextureFormat, usage: wgpu::TextureUsages| {
            ctx.device.create_texture(&wgpu::TextureDescriptor {
                label: None,
                size: wgpu::Extent3d {
                    width,
                    height,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let ids_texture = texture(
            wgpu::TextureFormat::R32Uint,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        );
        let depth = texture(
            wgpu::TextureFormat::Depth32Float,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        );
        let module = ctx
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("raster pipeline baseline"),
                source: wgpu::ShaderSource::Wgsl(source(RASTER).into()),
            });
        let raster = ctx
            .device
            .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some("raster pipeline baseline"),
                layout: None,
                vertex: wgpu::VertexState {
                    module: &module,
                    entry_point: Some("vs"),
                    compilation_options: Default::default(),
                    buffers: &[],
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    cull_mode: None,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: wgpu::TextureFormat::Depth32Float,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::Greater),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &module,
                    entry_point: Some("fs"),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: wgpu::TextureFormat::R32Uint,
                        blend: None,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            });
        let layout = |p: &wgpu::ComputePipeline| p.get_bind_group_layout(0);
        let groups = [
            bind(
                ctx,
                &layout(&compute[1]),
                &[&view, &positions.out, &tris, &offsets, &around, &normals],
            ),
            bind(
                ctx,
                &layout(&compute[2]),
                &[&view, &positions.out, &normals, &screen, &eye_normals],
            ),
            bind(
                ctx,
                &raster.get_bind_group_layout(0),
                &[&view, &screen, &tris],
            ),
            bind(
                ctx,
                &layout(&compute[3]),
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
            bind(ctx, &layout(&compute[4]), &[&count, &terms, &partials]),
        ];
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(Error::gpu(format!("render-pipeline baseline setup: {e}")));
        }
        Ok(PipelineRenderer {
            ctx,
            vertex_groups: grid(ctx, n, 256),
            morphable,
            target,
            pixel,
            positions,
            colors,
            view,
            ids,
            ids_view: ids_texture.create_view(&Default::default()),
            ids_texture,
            depth_view: depth.create_view(&Default::default()),
            partials,
            staging,
            tiles,
            blocks,
            compute,
            raster,
            groups,
            keys: Keys::default(),
            last: None,
            timings: Timings::default(),
        })
    }
}

impl Renderer for PipelineRenderer {
    fn evaluate(&mut self, scene: &Scene, positions: &[f64], colors: &[f64]) -> Result<Evaluation> {
        let t0 = Instant::now();
        let m = self.morphable.clone();
        // offset.w = 0: the rendered colours are not kept (as in fits).
        let view = View::new(scene, m.triangles.len(), m.vertex_count(), &self.pixel);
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
        let vg = self.vertex_groups;
        if new_shape || new_colors || new_geometry {
            let mut pass = enc.begin_compute_pass(&Default::default());
            if new_shape {
                if shape_delta {
                    self.positions.encode_delta(&mut pass, &self.compute[5]);
                } else {
                    self.positions.encode(&mut pass, &self.compute[0]);
                }
                pass.set_pipeline(&self.compute[1]);
                pass.set_bind_group(0, &self.groups[0], &[]);
                pass.dispatch_workgroups(vg[0], vg[1], vg[2]);
            }
            if new_colors {
                if color_delta {
                    self.colors.encode_delta(&mut pass, &self.compute[5]);
                } else {
                    self.colors.encode(&mut pass, &self.compute[0]);
                }
            }
            if new_geometry {
                pass.set_pipeline(&self.compute[2]);
                pass.set_bind_group(0, &self.groups[1], &[]);
                pass.dispatch_workgroups(vg[0], vg[1], vg[2]);
            }
        }
        if new_geometry {
            {
                let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: None,
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: &self.ids_view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                            store: wgpu::StoreOp::Store,
                        },
                    })],
                    depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                        view: &self.depth_view,
                        depth_ops: Some(wgpu::Operations {
                            load: wgpu::LoadOp::Clear(0.0),
                            store: wgpu::StoreOp::Discard,
                        }),
                        stencil_ops: None,
                    }),
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                });
                pass.set_pipeline(&self.raster);
                pass.set_bind_group(0, &self.groups[2], &[]);
                pass.draw(0..3 * m.triangles.len() as u32, 0..1);
            }
            enc.copy_texture_to_buffer(
                self.ids_texture.as_image_copy(),
                wgpu::TexelCopyBufferInfo {
                    buffer: &self.ids,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(4 * self.target.width),
                        rows_per_image: Some(self.target.height),
                    },
                },
                self.ids_texture.size(),
            );
        }
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.compute[3]);
            pass.set_bind_group(0, &self.groups[3], &[]);
            let [x, y, z] = self.tiles;
            pass.dispatch_workgroups(x, y, z);
            pass.set_pipeline(&self.compute[4]);
            pass.set_bind_group(0, &self.groups[4], &[]);
            pass.dispatch_workgroups(self.blocks.div_ceil(64) as u32, 1, 1);
        }
        let bytes = (8 * self.blocks) as u64;
        enc.copy_buffer_to_buffer(&self.partials, 0, &self.staging, 0, bytes);
        q.submit([enc.finish()]);
        let t1 = Instant::now();
        let data = gpu::read_mapped(&self.ctx.device, &self.staging)?;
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
        format!("render pipeline on {}", self.ctx.describe())
    }
}
