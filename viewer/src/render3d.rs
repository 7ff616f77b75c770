//! The 3D view rendered by wgpu on egui's own device (`shaders/mesh.wgsl`): multisampled (on
//! GPUs), depth-tested, lit in the shader, resolved into a texture that egui shows as an image. Meshes
//! are uploaded only when the scene changes; an orbit, zoom or pan only rewrites two matrices.
//! Landmark markers are drawn inside occlusion queries, so the labels the UI draws on top follow
//! exactly the markers the depth test let through.

use crate::camera::{Camera, Frame};
use crate::scene::{Scene, GREY};
use bytemuck::{Pod, Zeroable};
use eframe::egui_wgpu::{self, wgpu, RenderState};
use egui::mutex::RwLock;
use std::sync::Arc;

/// Multisampling on GPUs; a CPU rasterizer (lavapipe) pays for every sample (800² px, 106k
/// triangles there: 68 ms at 4×, 24 ms at 1×), so it renders one.
pub fn samples(rs: &RenderState) -> u32 {
    match rs.adapter.get_info().device_type {
        wgpu::DeviceType::Cpu => 1,
        _ => 4,
    }
}
const COLOUR: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Background (sRGB), as the library's preview pictures.
pub const BACKGROUND: [u8; 3] = facemorph::render::preview::BACKGROUND;
/// Largest side of the rendered view.
pub const MAX_SIZE: u32 = 4096;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Vertex {
    p: [f32; 3],
    n: [f32; 3],
    c: [u8; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Globals {
    view: [[f32; 4]; 4],
    proj: [[f32; 4]; 4],
    marker: [f32; 4],
}

struct GpuItem {
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    count: u32,
    bind: wgpu::BindGroup,
}

struct Target {
    size: [u32; 2],
    msaa: Option<wgpu::TextureView>,
    depth: wgpu::TextureView,
    resolve: wgpu::Texture,
    resolve_view: wgpu::TextureView,
}

struct Markers {
    buffer: wgpu::Buffer,
    count: u32,
    queries: wgpu::QuerySet,
    resolved: wgpu::Buffer,
    readback: wgpu::Buffer,
}

pub struct MeshView {
    samples: u32,
    device: wgpu::Device,
    queue: wgpu::Queue,
    renderer: Arc<RwLock<egui_wgpu::Renderer>>,
    mesh_pipeline: wgpu::RenderPipeline,
    marker_pipeline: wgpu::RenderPipeline,
    item_layout: wgpu::BindGroupLayout,
    globals: wgpu::Buffer,
    globals_bind: wgpu::BindGroup,
    items: Vec<GpuItem>,
    markers: Option<Markers>,
    target: Option<Target>,
    texture_id: Option<egui::TextureId>,
    /// Per marker: did any of its samples pass the depth test in the last render.
    pub visible: Vec<bool>,
}

fn uniform_layout(device: &wgpu::Device, label: &str) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }],
    })
}

fn uniform(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    size: u64,
) -> (wgpu::Buffer, wgpu::BindGroup) {
    let buffer = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("view uniform"),
        size,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("view uniform"),
        layout,
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: buffer.as_entire_binding(),
        }],
    });
    (buffer, bind)
}

fn buffer_with(device: &wgpu::Device, data: &[u8], usage: wgpu::BufferUsages) -> wgpu::Buffer {
    let mut bytes = data.to_vec();
    bytes.resize(
        data.len()
            .next_multiple_of(wgpu::COPY_BUFFER_ALIGNMENT as usize),
        0,
    );
    let buffer = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("view data"),
        size: bytes.len() as u64,
        usage,
        mapped_at_creation: true,
    });
    buffer
        .slice(..)
        .get_mapped_range_mut()
        .expect("a buffer mapped at creation can be written")
        .copy_from_slice(&bytes);
    buffer.unmap();
    buffer
}

fn linear(c: u8) -> f64 {
    let c = c as f64 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

impl MeshView {
    pub fn new(rs: &RenderState) -> MeshView {
        MeshView::with_samples(rs, samples(rs))
    }

    /// `samples` per pixel: 1 or 4 (what WebGPU guarantees for these formats).
    pub fn with_samples(rs: &RenderState, samples: u32) -> MeshView {
        let device = rs.device.clone();
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("mesh.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("../shaders/mesh.wgsl").into()),
        });
        let global_layout = uniform_layout(&device, "globals");
        let item_layout = uniform_layout(&device, "item");
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("view"),
            bind_group_layouts: &[Some(&global_layout), Some(&item_layout)],
            immediate_size: 0,
        });
        let marker_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("markers"),
            bind_group_layouts: &[Some(&global_layout)],
            immediate_size: 0,
        });
        let pipeline = |layout: &wgpu::PipelineLayout,
                        vs: &str,
                        fs: &str,
                        buffers: &[Option<wgpu::VertexBufferLayout>],
                        depth_write: bool| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(vs),
                layout: Some(layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers,
                },
                primitive: wgpu::PrimitiveState::default(),
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH,
                    depth_write_enabled: Some(depth_write),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: wgpu::MultisampleState {
                    count: samples,
                    ..Default::default()
                },
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets: &[Some(COLOUR.into())],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let mesh_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Unorm8x4];
        let mesh_pipeline = pipeline(
            &layout,
            "vs_mesh",
            "fs_mesh",
            &[Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<Vertex>() as u64,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &mesh_attrs,
            })],
            true,
        );
        let marker_attrs = wgpu::vertex_attr_array![0 => Float32x3];
        let marker_pipeline = pipeline(
            &marker_layout,
            "vs_marker",
            "fs_marker",
            &[Some(wgpu::VertexBufferLayout {
                array_stride: 12,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &marker_attrs,
            })],
            false,
        );
        let (globals, globals_bind) = uniform(
            &device,
            &global_layout,
            std::mem::size_of::<Globals>() as u64,
        );
        MeshView {
            samples,
            device,
            queue: rs.queue.clone(),
            renderer: rs.renderer.clone(),
            mesh_pipeline,
            marker_pipeline,
            item_layout,
            globals,
            globals_bind,
            items: Vec::new(),
            markers: None,
            target: None,
            texture_id: None,
            visible: Vec::new(),
        }
    }

    /// Uploads `scene` with positions relative to `frame`'s centre.
    pub fn set_scene(&mut self, scene: &Scene, frame: &Frame) {
        let c = frame.centre;
        let rel = |p: &[f64; 3]| [0, 1, 2].map(|k| (p[k] - c[k]) as f32);
        self.items.clear();
        for item in &scene.items {
            if item.triangles.is_empty() || item.positions.is_empty() {
                continue;
            }
            let normals = item.normals();
            let grey = [GREY; 3];
            let vertices: Vec<Vertex> = item
                .positions
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    let col = item.colours.as_ref().map_or(grey, |cs| cs[i]);
                    Vertex {
                        p: rel(p),
                        n: normals[i],
                        c: [
                            (col[0].clamp(0.0, 1.0) * 255.0).round() as u8,
                            (col[1].clamp(0.0, 1.0) * 255.0).round() as u8,
                            (col[2].clamp(0.0, 1.0) * 255.0).round() as u8,
                            255,
                        ],
                    }
                })
                .collect();
            let (ubuf, bind) = uniform(&self.device, &self.item_layout, 16);
            let shift = item.shift.map(|s| s as f32);
            self.queue.write_buffer(
                &ubuf,
                0,
                bytemuck::cast_slice(&[shift[0], shift[1], shift[2], 0.0]),
            );
            self.items.push(GpuItem {
                vertices: buffer_with(
                    &self.device,
                    bytemuck::cast_slice(&vertices),
                    wgpu::BufferUsages::VERTEX,
                ),
                indices: buffer_with(
                    &self.device,
                    bytemuck::cast_slice(&item.triangles),
                    wgpu::BufferUsages::INDEX,
                ),
                count: 3 * item.triangles.len() as u32,
                bind,
            });
        }
        self.markers = (!scene.markers.is_empty()).then(|| {
            let pts: Vec<[f32; 3]> = scene.markers.iter().map(rel).collect();
            let count = pts.len() as u32;
            Markers {
                buffer: buffer_with(
                    &self.device,
                    bytemuck::cast_slice(&pts),
                    wgpu::BufferUsages::VERTEX,
                ),
                count,
                queries: self.device.create_query_set(&wgpu::QuerySetDescriptor {
                    label: Some("landmark visibility"),
                    ty: wgpu::QueryType::Occlusion,
                    count,
                }),
                resolved: self.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("landmark visibility"),
                    size: 8 * count as u64,
                    usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                    mapped_at_creation: false,
                }),
                readback: self.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("landmark visibility read-back"),
                    size: 8 * count as u64,
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                }),
            }
        });
        self.visible = vec![false; scene.markers.len()];
    }

    fn ensure_target(&mut self, size: [u32; 2]) {
        if self.target.as_ref().is_some_and(|t| t.size == size) {
            return;
        }
        let texture = |format, samples, usage| {
            self.device.create_texture(&wgpu::TextureDescriptor {
                label: Some("3D view"),
                size: wgpu::Extent3d {
                    width: size[0],
                    height: size[1],
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let attach = wgpu::TextureUsages::RENDER_ATTACHMENT;
        let resolve = texture(
            COLOUR,
            1,
            attach | wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_SRC,
        );
        let view = |t: &wgpu::Texture| t.create_view(&Default::default());
        let target = Target {
            size,
            msaa: (self.samples > 1).then(|| view(&texture(COLOUR, self.samples, attach))),
            depth: view(&texture(DEPTH, self.samples, attach)),
            resolve_view: view(&resolve),
            resolve,
        };
        let mut renderer = self.renderer.write();
        let filter = wgpu::FilterMode::Linear;
        match self.texture_id {
            Some(id) => renderer.update_egui_texture_from_wgpu_texture(
                &self.device,
                &target.resolve_view,
                filter,
                id,
            ),
            None => {
                self.texture_id = Some(renderer.register_native_texture(
                    &self.device,
                    &target.resolve_view,
                    filter,
                ))
            }
        }
        self.target = Some(target);
    }

    /// Renders `size` pixels (width, height) and returns the texture egui should show.
    /// `marker_px` is the landmark markers' radius in pixels.
    pub fn render(
        &mut self,
        size: [u32; 2],
        camera: &Camera,
        frame: &Frame,
        marker_px: f32,
    ) -> Result<egui::TextureId, String> {
        let size = size.map(|s| s.clamp(1, MAX_SIZE));
        self.ensure_target(size);
        let (view, proj) = camera.matrices(frame, size[0] as f64 / size[1] as f64);
        let globals = Globals {
            view: view.to_cols_array_2d(),
            proj: proj.to_cols_array_2d(),
            marker: [
                marker_px,
                size[0] as f32,
                size[1] as f32,
                0.01 * frame.radius as f32,
            ],
        };
        self.queue
            .write_buffer(&self.globals, 0, bytemuck::bytes_of(&globals));
        let target = self.target.as_ref().expect("made above");
        let bg = BACKGROUND.map(linear);
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("3D view"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: target.msaa.as_ref().unwrap_or(&target.resolve_view),
                    depth_slice: None,
                    resolve_target: target.msaa.as_ref().map(|_| &target.resolve_view),
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: bg[0],
                            g: bg[1],
                            b: bg[2],
                            a: 1.0,
                        }),
                        // The resolve target keeps the picture; multisamples are not needed after.
                        store: if target.msaa.is_some() {
                            wgpu::StoreOp::Discard
                        } else {
                            wgpu::StoreOp::Store
                        },
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &target.depth,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: self.markers.as_ref().map(|m| &m.queries),
                multiview_mask: None,
            });
            pass.set_pipeline(&self.mesh_pipeline);
            pass.set_bind_group(0, &self.globals_bind, &[]);
            for item in &self.items {
                pass.set_bind_group(1, &item.bind, &[]);
                pass.set_vertex_buffer(0, item.vertices.slice(..));
                pass.set_index_buffer(item.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..item.count, 0, 0..1);
            }
            if let Some(m) = &self.markers {
                pass.set_pipeline(&self.marker_pipeline);
                pass.set_bind_group(0, &self.globals_bind, &[]);
                pass.set_vertex_buffer(0, m.buffer.slice(..));
                for i in 0..m.count {
                    pass.begin_occlusion_query(i);
                    pass.draw(0..6, i..i + 1);
                    pass.end_occlusion_query();
                }
            }
        }
        if let Some(m) = &self.markers {
            enc.resolve_query_set(&m.queries, 0..m.count, &m.resolved, 0);
            enc.copy_buffer_to_buffer(&m.resolved, 0, &m.readback, 0, 8 * m.count as u64);
        }
        self.queue.submit([enc.finish()]);
        if let Some(m) = &self.markers {
            let bytes = self.read(&m.readback)?;
            let samples: &[u64] = bytemuck::cast_slice(&bytes);
            self.visible = samples.iter().map(|&s| s > 0).collect();
        }
        Ok(self.texture_id.expect("registered with the target"))
    }

    fn read(&self, buffer: &wgpu::Buffer) -> Result<Vec<u8>, String> {
        facemorph::gpu::read_mapped(&self.device, buffer).map_err(|e| e.to_string())
    }

    /// The last rendered view as an image (for "save view as PNG" and tests).
    pub fn read_pixels(&self) -> Result<image::RgbaImage, String> {
        let t = self.target.as_ref().ok_or("nothing rendered yet")?;
        let [w, h] = t.size;
        let row = (4 * w).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
        let buffer = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("3D view read-back"),
            size: (row * h) as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = self.device.create_command_encoder(&Default::default());
        enc.copy_texture_to_buffer(
            t.resolve.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(row),
                    rows_per_image: Some(h),
                },
            },
            wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
        );
        self.queue.submit([enc.finish()]);
        let bytes = self.read(&buffer)?;
        let pixels: Vec<u8> = bytes
            .chunks_exact(row as usize)
            .flat_map(|r| &r[..4 * w as usize])
            .copied()
            .collect();
        image::RgbaImage::from_raw(w, h, pixels).ok_or_else(|| "bad read-back size".into())
    }

    /// Waits until the GPU has finished everything submitted (for timings).
    pub fn wait(&self) {
        let _ = self.device.poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: None,
        });
    }
}

impl Drop for MeshView {
    fn drop(&mut self) {
        if let Some(id) = self.texture_id {
            self.renderer.write().free_texture(&id);
        }
    }
}

/// A wgpu device and egui renderer without a window (benchmarks and tests).
pub fn headless_render_state() -> Result<RenderState, String> {
    let setup = egui_wgpu::WgpuSetup::without_display_handle();
    let instance = pollster::block_on(setup.new_instance());
    pollster::block_on(RenderState::create(
        &egui_wgpu::WgpuConfiguration {
            wgpu_setup: setup,
            ..Default::default()
        },
        &instance,
        None,
        egui_wgpu::RendererOptions::default(),
    ))
    .map_err(|e| format!("no wgpu device for the 3D view: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Item;
    use std::io::Write;

    /// The shader's transform against its host twin `Camera::project`, and the occlusion
    /// queries against what is in front of what.
    #[test]
    fn gpu_view_matches_the_host_projection_and_depth() {
        if std::env::var("FACEMORPH_BACKEND").is_ok_and(|v| v.eq_ignore_ascii_case("cpu")) {
            // Past the harness's output capture, as the integration tests' skips.
            let _ = writeln!(
                std::io::stderr(),
                "skipping gpu_view_matches_the_host_projection_and_depth: FACEMORPH_BACKEND=cpu"
            );
            return;
        }
        let rs = headless_render_state().expect("a wgpu device (lavapipe will do)");
        // A 20 × 20 square at z = 0 facing +z, white.
        let quad = Item::new(
            vec![
                [-10.0, -10.0, 0.0],
                [10.0, -10.0, 0.0],
                [10.0, 10.0, 0.0],
                [-10.0, 10.0, 0.0],
            ],
            vec![[0, 1, 2], [0, 2, 3]],
            Some(vec![[1.0; 3]; 4]),
        );
        let mut scene = Scene::single(quad);
        // On the surface, behind it, in front of it.
        scene.markers = vec![[2.0, 3.0, 0.0], [-4.0, 1.0, -5.0], [6.0, -6.0, 4.0]];
        let frame = scene.frame();
        for samples in [1, 4] {
            let mut view = MeshView::with_samples(&rs, samples);
            view.set_scene(&scene, &frame);
            check(&mut view, &scene, &frame);
        }
    }

    fn check(view: &mut MeshView, scene: &Scene, frame: &Frame) {
        let size = [240, 180];
        let aspect = 240.0 / 180.0;
        for (yaw, pitch) in [(0.0, 0.0), (25.0, -15.0), (-40.0, 30.0)] {
            let mut cam = Camera::default();
            cam.orbit(yaw, pitch);
            view.render(size, &cam, frame, 3.0).unwrap();
            assert_eq!(view.visible, [true, false, true], "yaw {yaw} pitch {pitch}");
            let img = view.read_pixels().unwrap();
            let px = |p: [f64; 3]| {
                let rel = [0, 1, 2].map(|k| p[k] - frame.centre[k]);
                let f = cam.project(frame, aspect, rel, [0.0; 3]).unwrap();
                img.get_pixel((f[0] * 240.0) as u32, (f[1] * 180.0) as u32)
                    .0
            };
            let is_bg = |c: [u8; 4]| c[..3] == BACKGROUND;
            // Inside the square (away from the markers) lit surface; just outside, background.
            for p in [[-6.0, -6.0, 0.0], [8.0, 8.0, 0.0], [-8.0, 7.0, 0.0]] {
                assert!(!is_bg(px(p)), "{p:?} should be on the square");
            }
            for p in [[-12.0, 0.0, 0.0], [0.0, 12.0, 0.0], [12.5, -12.5, 0.0]] {
                assert!(is_bg(px(p)), "{p:?} should be background: {:?}", px(p));
            }
            // The visible markers are drawn where the host says; red dominates.
            for p in [scene.markers[0], scene.markers[2]] {
                let c = px(p);
                assert!(c[0] > 150 && c[1] < 60, "marker at {p:?}: {c:?}");
            }
        }
        // Lighting: the square seen face-on is brighter than seen at a grazing 75°.
        let mut brightness = Vec::new();
        for yaw in [0.0, 75.0] {
            let mut cam = Camera::default();
            cam.orbit(yaw, 0.0);
            view.render(size, &cam, frame, 3.0).unwrap();
            let img = view.read_pixels().unwrap();
            let rel = [
                -3.0 - frame.centre[0],
                -2.0 - frame.centre[1],
                -frame.centre[2],
            ];
            let f = cam.project(frame, aspect, rel, [0.0; 3]).unwrap();
            brightness.push(
                img.get_pixel((f[0] * 240.0) as u32, (f[1] * 180.0) as u32)
                    .0[0],
            );
        }
        assert!(
            brightness[0] > brightness[1] + 20,
            "face-on vs grazing: {brightness:?}"
        );
    }
}
