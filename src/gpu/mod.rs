//! The GPU backend's device and its data-parallel building blocks (wgpu).
//!
//! The device (any adapter wgpu finds for Vulkan, Metal or DX12; a software
//! one such as lavapipe counts, `hardware()` does not take it), the prefix
//! sum and the counting sort that bin particles into cells, and the SPH step
//! (`engine`, with its shaders and uniform block).

pub mod engine;
pub mod scan;
pub mod shaders;
pub mod sort;
pub mod uniforms;

use wgpu::util::DeviceExt;

/// A wgpu device and queue, with what the adapter said about itself.
pub struct Gpu {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
}

#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error("no GPU adapter found ({0}); on Linux a software one is `apt-get install mesa-vulkan-drivers`")]
    NoAdapter(String),
    #[error("the GPU adapter refused a device: {0}")]
    Device(String),
    #[error("{what} needs {need} bytes in one buffer; this GPU allows {limit}")]
    TooBig { what: String, need: u64, limit: u64 },
    #[error("{0} not on the GPU yet")]
    Unsupported(String),
    /// The device refused or lost work after it was set up: a read-back
    /// that could not be mapped, a lost device, a command it rejected, or
    /// memory it ran out of.
    #[error("the GPU failed while {0}")]
    Failed(String),
}

impl From<GpuError> for crate::engine::StepError {
    fn from(e: GpuError) -> Self {
        crate::engine::StepError::Device(e.to_string())
    }
}

/// Error scopes around a stretch of GPU work: what the device reports
/// inside them comes back as a [`GpuError`] instead of wgpu's default
/// handler, which panics.
pub(crate) struct ErrorScopes {
    validation: wgpu::ErrorScopeGuard,
    memory: wgpu::ErrorScopeGuard,
}

impl ErrorScopes {
    /// The first error reported since the scopes were pushed, if any.
    pub(crate) fn pop(self, doing: &str) -> Result<(), GpuError> {
        // Innermost first.
        let validation = pollster::block_on(self.validation.pop());
        let memory = pollster::block_on(self.memory.pop());
        match validation.or(memory) {
            Some(e) => Err(GpuError::Failed(format!("{doing}: {e}"))),
            None => Ok(()),
        }
    }
}

impl Gpu {
    /// The best adapter wgpu finds (a hardware GPU before a software one),
    /// with the adapter's own limits.
    pub fn new() -> Result<Gpu, GpuError> {
        Self::open(false)
    }

    /// A hardware GPU only (what `--backend auto` wants).
    pub fn hardware() -> Result<Gpu, GpuError> {
        Self::open(true)
    }

    fn open(hardware_only: bool) -> Result<Gpu, GpuError> {
        // Vulkan, Metal, DX12: compute with storage buffers (GL's is limited).
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = wgpu::Backends::PRIMARY;
        let instance = wgpu::Instance::new(desc);
        let mut adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::PRIMARY));
        // Hardware first.
        adapters.retain(|a| {
            let i = a.get_info();
            i.backend != wgpu::Backend::Noop
                && !(hardware_only && i.device_type == wgpu::DeviceType::Cpu)
        });
        adapters.sort_by_key(|a| a.get_info().device_type == wgpu::DeviceType::Cpu);
        let adapter = adapters.into_iter().next().ok_or_else(|| {
            GpuError::NoAdapter(if hardware_only {
                "no hardware adapter".into()
            } else {
                "wgpu enumerated none".into()
            })
        })?;
        let info = adapter.get_info();
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("chan"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| GpuError::Device(e.to_string()))?;
        Ok(Gpu {
            device,
            queue,
            info,
            limits,
        })
    }

    /// "name (backend, type)".
    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, {:?})",
            self.info.name, self.info.backend, self.info.device_type
        )
    }

    /// Fails with the numbers when one storage buffer would exceed the device.
    pub fn check_size(&self, what: &str, bytes: u64) -> Result<(), GpuError> {
        let limit = self
            .limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size);
        if bytes > limit {
            return Err(GpuError::TooBig {
                what: what.into(),
                need: bytes,
                limit,
            });
        }
        Ok(())
    }

    /// A storage buffer holding `data` (also copyable both ways).
    pub fn upload<T: bytemuck::Pod>(&self, label: &str, data: &[T]) -> wgpu::Buffer {
        // wgpu rejects empty bindings: keep at least one element's room.
        let bytes: &[u8] = bytemuck::cast_slice(data);
        let padded;
        let contents = if bytes.is_empty() {
            padded = vec![0u8; 4];
            &padded[..]
        } else {
            bytes
        };
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
            })
    }

    /// A zeroed storage buffer of `len` u32s.
    pub fn zeroed_u32(&self, label: &str, len: usize) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: (len.max(1) * 4) as u64,
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// A uniform buffer with `data`.
    pub fn uniform<T: bytemuck::Pod>(&self, label: &str, data: &T) -> wgpu::Buffer {
        self.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytemuck::bytes_of(data),
                usage: wgpu::BufferUsages::UNIFORM,
            })
    }

    /// Copy the first `len` elements of a buffer back to the CPU (waits).
    pub fn download<T: bytemuck::Pod>(
        &self,
        buf: &wgpu::Buffer,
        len: usize,
    ) -> Result<Vec<T>, GpuError> {
        self.download_range(buf, 0, len)
    }

    /// Copy elements `first..first + len` of a buffer back to the CPU (waits).
    pub fn download_range<T: bytemuck::Pod>(
        &self,
        buf: &wgpu::Buffer,
        first: usize,
        len: usize,
    ) -> Result<Vec<T>, GpuError> {
        let size = std::mem::size_of::<T>();
        let bytes = (len * size) as u64;
        if bytes == 0 {
            return Ok(Vec::new());
        }
        let scopes = self.error_scopes();
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("download"),
            size: bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = self.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(buf, (first * size) as u64, &staging, 0, bytes);
        self.queue.submit([enc.finish()]);
        let out = self.read_mapped(&staging, "downloading a buffer");
        scopes.pop("downloading a buffer")?;
        out
    }

    /// Pushes error scopes for device errors (validation, out of memory).
    pub(crate) fn error_scopes(&self) -> ErrorScopes {
        ErrorScopes {
            memory: self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory),
            validation: self.device.push_error_scope(wgpu::ErrorFilter::Validation),
        }
    }

    /// Maps a whole `MAP_READ` buffer after the work submitted so far,
    /// copies it out and unmaps it; a refused mapping or a failed wait is
    /// an error that says what was `doing`.
    pub fn read_mapped<T: bytemuck::Pod>(
        &self,
        staging: &wgpu::Buffer,
        doing: &str,
    ) -> Result<Vec<T>, GpuError> {
        let fail = |e: String| GpuError::Failed(format!("{doing}: {e}"));
        // A refused mapping is also reported to the device's error handler.
        let scopes = self.error_scopes();
        let slice = staging.slice(..);
        let (sent, mapped) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            // The receiver is gone only if this function already returned.
            let _ = sent.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| fail(e.to_string()))?;
        mapped
            .recv()
            .map_err(|_| fail("the mapping was never answered".into()))?
            .map_err(|e| fail(e.to_string()))?;
        let out = {
            let view = slice.get_mapped_range().map_err(|e| fail(e.to_string()))?;
            bytemuck::cast_slice(&view).to_vec()
        };
        staging.unmap();
        scopes.pop(doing)?;
        Ok(out)
    }

    /// Runs `entry` of the WGSL `source` over `items` workgroups (one
    /// item each), with `uniform` at binding 0, `input` at 1 and room for
    /// `items × outputs_per_item` vec4s at 2, and returns binding 2: how
    /// `tests/gpu.rs` evaluates single shader functions.
    pub fn run_items(
        &self,
        source: &str,
        entry: &str,
        uniform: &[u8],
        input: &[[f32; 4]],
        items: u32,
        outputs_per_item: usize,
    ) -> Result<Vec<[f32; 4]>, GpuError> {
        let module = self.module(entry, source);
        let entry_of = |binding, ty| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        // Explicit, so an entry point that reads no uniform still binds one.
        let layout = self
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("probe"),
                entries: &[
                    entry_of(0, wgpu::BufferBindingType::Uniform),
                    entry_of(1, wgpu::BufferBindingType::Storage { read_only: true }),
                    entry_of(2, wgpu::BufferBindingType::Storage { read_only: false }),
                ],
            });
        let pl = self
            .device
            .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("probe"),
                bind_group_layouts: &[Some(&layout)],
                immediate_size: 0,
            });
        let pipe = self.pipeline_with(Some(&pl), &module, entry);
        let ubuf = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("probe uniforms"),
                contents: uniform,
                usage: wgpu::BufferUsages::UNIFORM,
            });
        let inp = self.upload("probe input", input);
        let len = items as usize * outputs_per_item;
        let out = self.upload("probe output", &vec![[0.0f32; 4]; len]);
        let bind = self.bind_layout(&layout, &[&ubuf, &inp, &out]);
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(&pipe);
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups(items, 1, 1);
        }
        self.queue.submit([enc.finish()]);
        self.download(&out, len)
    }

    /// A compute pipeline for one entry point of a WGSL module (layout from
    /// the shader).
    pub(crate) fn pipeline(
        &self,
        module: &wgpu::ShaderModule,
        entry: &str,
    ) -> wgpu::ComputePipeline {
        self.pipeline_with(None, module, entry)
    }

    /// The same with a given layout (shared by several entry points).
    pub(crate) fn pipeline_with(
        &self,
        layout: Option<&wgpu::PipelineLayout>,
        module: &wgpu::ShaderModule,
        entry: &str,
    ) -> wgpu::ComputePipeline {
        self.device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout,
                module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
    }

    pub(crate) fn module(&self, label: &str, source: &str) -> wgpu::ShaderModule {
        self.device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(source.into()),
            })
    }

    /// Buffers bound at 0, 1, 2, … in the layout the pipeline's shader implies.
    pub(crate) fn bind(
        &self,
        pipeline: &wgpu::ComputePipeline,
        buffers: &[&wgpu::Buffer],
    ) -> wgpu::BindGroup {
        self.bind_layout(&pipeline.get_bind_group_layout(0), buffers)
    }

    /// Buffers bound at 0, 1, 2, … in a given layout.
    pub(crate) fn bind_layout(
        &self,
        layout: &wgpu::BindGroupLayout,
        buffers: &[&wgpu::Buffer],
    ) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout,
            entries: &entries,
        })
    }
}

/// Workgroups of 256 for `items` threads, laid out as (x, y) with x ≤ 65535
/// (the per-dimension limit): returns (x, y, x as the row length).
pub(crate) fn grid(items: u32) -> (u32, u32) {
    let groups = items.div_ceil(256).max(1);
    let x = groups.min(65535);
    (x, groups.div_ceil(x))
}
