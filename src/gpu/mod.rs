//! The device: one wgpu context per process, shared by every GPU stage. Each stage module holds the
//! dispatch and its CPU twin side by side; when no Vulkan device exists the twin runs and a warning
//! says so once.

pub mod probe;

/// Where a stage runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Backend {
    /// The GPU if there is one, else the CPU twin.
    Auto,
    Cpu,
    Gpu,
}

use crate::error::{Error, Result};
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};
use wgpu::util::DeviceExt;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Binding {
    Uniform,
    Read,
    ReadWrite,
}

pub struct Context {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
    pipelines: Mutex<HashMap<String, Arc<wgpu::ComputePipeline>>>,
}

static CONTEXT: OnceLock<std::result::Result<Context, Error>> = OnceLock::new();

/// The process-wide GPU context, created on first use, or why there is none.
fn init() -> &'static std::result::Result<Context, Error> {
    CONTEXT.get_or_init(|| {
        match std::env::var("FACEMORPH_BACKEND") {
            Ok(v) if v.eq_ignore_ascii_case("cpu") => {
                return Err(Error::gpu("FACEMORPH_BACKEND=cpu asks for the CPU twins"))
            }
            Ok(v) if v.is_empty() || ["gpu", "auto"].iter().any(|k| v.eq_ignore_ascii_case(k)) => {}
            Ok(v) => eprintln!(
                "warning: FACEMORPH_BACKEND={v:?} is none of cpu, gpu, auto; using the GPU if there is one"
            ),
            Err(_) => {}
        }
        Context::new().and_then(|c| probe::check_loops(&c).map(|_| c))
    })
}

/// The GPU context for stages that fall back to their CPU twin: None (with a one-time warning,
/// unless `FACEMORPH_BACKEND=cpu` asked for it) when there is no usable device.
pub fn context() -> Option<&'static Context> {
    static WARNED: std::sync::Once = std::sync::Once::new();
    match init() {
        Ok(c) => Some(c),
        Err(e) => {
            if !std::env::var("FACEMORPH_BACKEND").is_ok_and(|v| v.eq_ignore_ascii_case("cpu")) {
                WARNED.call_once(|| {
                    eprintln!("warning: no GPU device ({e}); running the CPU twins instead")
                });
            }
            None
        }
    }
}

/// The GPU context where the GPU was asked for (`--backend gpu`): an error saying why there is
/// none, and no talk of CPU twins.
pub fn required() -> Result<&'static Context> {
    init().as_ref().map_err(|e| {
        Error::gpu(format!(
            "the GPU was asked for, but there is no usable GPU device: {}",
            e.message()
        ))
    })
}

/// A private, empty folder for `XDG_RUNTIME_DIR` while the instance is created (lavapipe prints a
/// harmless error at every instance creation without one); removed, and the variable unset again,
/// as soon as the instance exists, so no run leaves a folder behind.
struct XdgRuntimeDir(Option<tempfile::TempDir>);

impl XdgRuntimeDir {
    fn set() -> Self {
        if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
            return XdgRuntimeDir(None);
        }
        // tempfile makes it 0700 with an unpredictable name.
        let Ok(dir) = tempfile::Builder::new().prefix("facemorph-xdg-").tempdir() else {
            return XdgRuntimeDir(None);
        };
        // SAFETY: the context is created once; no thread of ours reads the environment meanwhile.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", dir.path()) };
        XdgRuntimeDir(Some(dir))
    }
}

impl Drop for XdgRuntimeDir {
    fn drop(&mut self) {
        if self.0.take().is_some() {
            // SAFETY: as in `set`.
            unsafe { std::env::remove_var("XDG_RUNTIME_DIR") };
        }
    }
}

impl Context {
    fn new() -> Result<Self> {
        let xdg = XdgRuntimeDir::set();
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        if std::env::var_os("WGPU_BACKEND").is_none() {
            desc.backends = wgpu::Backends::VULKAN | wgpu::Backends::METAL | wgpu::Backends::DX12;
        }
        let instance = wgpu::Instance::new(desc);
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            apply_limit_buckets: false,
        }))
        .map_err(|e| Error::gpu(format!("no adapter: {e}")))?;
        let info = adapter.get_info();
        let al = adapter.limits();
        let limits = wgpu::Limits {
            max_storage_buffer_binding_size: al.max_storage_buffer_binding_size,
            max_buffer_size: al.max_buffer_size,
            max_compute_workgroups_per_dimension: al.max_compute_workgroups_per_dimension,
            max_storage_buffers_per_shader_stage: al.max_storage_buffers_per_shader_stage.min(16),
            ..wgpu::Limits::downlevel_defaults()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("facemorph"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| Error::gpu(format!("device request failed: {e}")))?;
        drop(xdg);
        Ok(Context {
            device,
            queue,
            info,
            limits,
            pipelines: Mutex::new(HashMap::new()),
        })
    }

    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, driver {} {})",
            self.info.name, self.info.backend, self.info.driver, self.info.driver_info
        )
    }

    /// Largest storage binding we bind: lavapipe allows 128 MiB.
    pub fn max_binding(&self) -> u64 {
        self.limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size)
    }

    /// Compile (once per source) a compute pipeline with entry point `main` and the given bindings
    /// at group 0, 0.. in order. Explicit layouts keep bindings a kernel does not use (the
    /// sample-covariance fields, say) from being dropped by layout inference.
    pub fn pipeline(
        &self,
        source: &str,
        bindings: &[Binding],
    ) -> Result<Arc<wgpu::ComputePipeline>> {
        let mut cache = self.pipelines.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(p) = cache.get(source) {
            return Ok(p.clone());
        }
        // Validate with naga first so a bad shader is an error, not a device-lost panic.
        let module = naga::front::wgsl::parse_str(source)
            .map_err(|e| Error::gpu(format!("WGSL parse error: {}", e.emit_to_string(source))))?;
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&module)
        .map_err(|e| {
            Error::gpu(format!(
                "WGSL validation error: {}",
                e.emit_to_string(source)
            ))
        })?;
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let entries: Vec<_> = bindings
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupLayoutEntry {
                binding: i as u32,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: match b {
                    Binding::Uniform => wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    Binding::Read | Binding::ReadWrite => wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Storage {
                            read_only: *b == Binding::Read,
                        },
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                },
                count: None,
            })
            .collect();
        let bgl = self
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: None,
                entries: &entries,
            });
        let layout = self
            .device
            .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: None,
                bind_group_layouts: &[Some(&bgl)],
                immediate_size: 0,
            });
        let sm = self
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: None,
                source: wgpu::ShaderSource::Wgsl(source.into()),
            });
        let p = Arc::new(
            self.device
                .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: None,
                    layout: Some(&layout),
                    module: &sm,
                    entry_point: Some("main"),
                    compilation_options: Default::default(),
                    cache: None,
                }),
        );
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(Error::gpu(format!("GPU pipeline creation failed: {e}")));
        }
        cache.insert(source.to_string(), p.clone());
        Ok(p)
    }

    pub fn storage<T: bytemuck::Pod>(&self, data: &[T]) -> Result<wgpu::Buffer> {
        let bytes: &[u8] = bytemuck::cast_slice(data);
        if bytes.len() as u64 > self.max_binding() {
            return Err(Error::gpu(format!(
                "a {} MiB GPU buffer exceeds the device's {} MiB binding limit",
                bytes.len() >> 20,
                self.max_binding() >> 20
            )));
        }
        Ok(self.buffer_init(
            bytes,
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        ))
    }

    /// A buffer holding `bytes` (at least 16: empty bindings are invalid).
    pub fn buffer_init(&self, bytes: &[u8], usage: wgpu::BufferUsages) -> wgpu::Buffer {
        let padded;
        let contents = if bytes.is_empty() {
            padded = [0u8; 16];
            &padded[..]
        } else {
            bytes
        };
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: None,
                contents,
                usage,
            })
    }

    /// An uninitialised buffer of `bytes` (at least 16, a multiple of 4).
    pub fn buffer(&self, bytes: u64, usage: wgpu::BufferUsages) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: None,
            size: bytes.max(16).next_multiple_of(4),
            usage,
            mapped_at_creation: false,
        })
    }

    pub fn uniform<T: bytemuck::Pod>(&self, v: &T) -> wgpu::Buffer {
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: None,
                contents: bytemuck::bytes_of(v),
                usage: wgpu::BufferUsages::UNIFORM,
            })
    }

    pub fn output(&self, bytes: u64) -> wgpu::Buffer {
        self.buffer(
            bytes,
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        )
    }

    /// Run one dispatch of `pipeline` with `buffers` bound at 0, 1, … and copy `out` back.
    pub fn run(
        &self,
        pipeline: &wgpu::ComputePipeline,
        buffers: &[&wgpu::Buffer],
        workgroups: [u32; 3],
        out: &wgpu::Buffer,
        out_bytes: u64,
    ) -> Result<Vec<u8>> {
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let layout = pipeline.get_bind_group_layout(0);
        let entries: Vec<_> = buffers
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        let bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &layout,
            entries: &entries,
        });
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: None,
            size: out_bytes.max(16),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups(workgroups[0], workgroups[1], workgroups[2]);
        }
        enc.copy_buffer_to_buffer(out, 0, &staging, 0, out_bytes.max(16));
        self.queue.submit([enc.finish()]);
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(Error::gpu(format!("GPU dispatch failed: {e}")));
        }
        let mut data = read_mapped(&self.device, &staging)?;
        data.truncate(out_bytes as usize);
        Ok(data)
    }
}

/// Maps `buffer` (MAP_READ, its copies already submitted), waits for the device and copies the
/// bytes out. Shared with the viewer, which reads back from egui's device.
pub fn read_mapped(device: &wgpu::Device, buffer: &wgpu::Buffer) -> Result<Vec<u8>> {
    let slice = buffer.slice(..);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    device
        .poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: None,
        })
        .map_err(|e| Error::gpu(format!("GPU poll failed: {e}")))?;
    rx.recv()
        .map_err(|_| Error::gpu("GPU read-back was dropped"))?
        .map_err(|e| Error::gpu(format!("GPU read-back failed: {e}")))?;
    let data = slice
        .get_mapped_range()
        .map_err(|e| Error::gpu(format!("GPU read-back failed: {e}")))?
        .to_vec();
    buffer.unmap();
    Ok(data)
}

/// Split `total` items into chunks of at most `max` for dispatches.
pub fn chunks(total: usize, max: usize) -> impl Iterator<Item = (usize, usize)> {
    let max = max.max(1);
    (0..total.div_ceil(max)).map(move |i| (i * max, max.min(total - i * max)))
}
