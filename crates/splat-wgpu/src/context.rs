//! The wgpu device the kernels run on.

/// A GPU-backend error.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// No adapter (install a Vulkan driver, e.g. Mesa's lavapipe: `apt-get install
    /// mesa-vulkan-drivers`), or the device request failed.
    #[error("no GPU device: {0}")]
    NoDevice(String),
    /// A render-input error from splat-core's checks.
    #[error(transparent)]
    Input(#[from] splat_core::Error),
    /// An option the GPU backend does not implement yet.
    #[error("not supported by the GPU backend yet: {0}")]
    Unsupported(&'static str),
    /// A buffer could not be read back.
    #[error("readback: {0}")]
    Readback(String),
}

/// An adapter, its device and queue.
pub struct Gpu {
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    /// What the adapter reports (name, backend, device type).
    pub info: wgpu::AdapterInfo,
}

impl Gpu {
    /// The default adapter (`WGPU_BACKEND` / `WGPU_ADAPTER_NAME` honoured), with its device.
    ///
    /// # Errors
    /// [`Error::NoDevice`] when no adapter exists or the device request fails.
    pub fn new() -> Result<Self, Error> {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter =
            pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default()))
                .map_err(|e| Error::NoDevice(e.to_string()))?;
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("pgslam"),
            required_limits: adapter.limits(),
            ..wgpu::DeviceDescriptor::default()
        }))
        .map_err(|e| Error::NoDevice(e.to_string()))?;
        Ok(Self {
            device,
            queue,
            info,
        })
    }

    /// Runs the `main` entry point of a WGSL `source` over `workgroups`, with `buffers` bound
    /// at bindings 0, 1, … of group 0 in order.
    pub(crate) fn dispatch(
        &self,
        label: &str,
        source: &str,
        buffers: &[&wgpu::Buffer],
        workgroups: (u32, u32),
    ) {
        let dev = &self.device;
        let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(label),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let pipeline = dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(label),
            layout: None,
            module: &module,
            entry_point: Some("main"),
            compilation_options: wgpu::PipelineCompilationOptions::default(),
            cache: None,
        });
        let entries: Vec<wgpu::BindGroupEntry<'_>> = buffers
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        let bind = dev.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(label),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        });
        let mut enc = dev.create_command_encoder(&wgpu::CommandEncoderDescriptor::default());
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups(workgroups.0, workgroups.1, 1);
        }
        self.queue.submit([enc.finish()]);
    }

    /// Copies `size` bytes of `src` to the host.
    pub(crate) fn read(&self, src: &wgpu::Buffer, size: u64) -> Result<Vec<u8>, Error> {
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor::default());
        enc.copy_buffer_to_buffer(src, 0, &staging, 0, size);
        self.queue.submit([enc.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| Error::Readback(e.to_string()))?
            .map_err(|e| Error::Readback(e.to_string()))?;
        let bytes = staging
            .get_mapped_range(..)
            .map_err(|e| Error::Readback(e.to_string()))?
            .to_vec();
        staging.unmap();
        Ok(bytes)
    }
}
