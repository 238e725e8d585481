//! The wgpu device the kernels run on, with every kernel compiled once.

use crate::shaders;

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
    /// A request the device cannot hold (a buffer beyond its binding limit).
    #[error("beyond the device's limits: {0}")]
    Limit(String),
    /// A buffer could not be read back.
    #[error("readback: {0}")]
    Readback(String),
}

impl From<Error> for splat_core::Error {
    fn from(e: Error) -> Self {
        match e {
            Error::Input(e) => e,
            e => splat_core::Error::Backend {
                backend: "wgpu",
                reason: e.to_string(),
            },
        }
    }
}

/// How to open the device.
#[derive(Clone, Copy, Debug, Default)]
pub struct GpuOptions {
    /// Split one-dimensional launches into rows above this many workgroups (capped at the
    /// device's limit, 65 535 on most adapters); lower it to exercise the split.
    pub max_workgroups_per_dimension: Option<u32>,
}

/// The compute pipelines, one per kernel entry point.
pub(crate) struct Kernels {
    pub project: wgpu::ComputePipeline,
    pub tile_count: wgpu::ComputePipeline,
    pub tile_emit: wgpu::ComputePipeline,
    pub scan_blocks: wgpu::ComputePipeline,
    pub scan_add: wgpu::ComputePipeline,
    pub radix_histogram: wgpu::ComputePipeline,
    pub radix_scatter: wgpu::ComputePipeline,
    pub tile_ranges: wgpu::ComputePipeline,
    pub tile_ids: wgpu::ComputePipeline,
    pub rasterize: wgpu::ComputePipeline,
    pub rasterize_backward: wgpu::ComputePipeline,
    pub reduce_grads: wgpu::ComputePipeline,
    pub project_backward: wgpu::ComputePipeline,
}

impl Kernels {
    fn new(device: &wgpu::Device) -> Self {
        let module = |label: &str, source: &str| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(source.into()),
            })
        };
        let pipeline = |m: &wgpu::ShaderModule, entry: &str| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: None,
                module: m,
                entry_point: Some(entry),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                cache: None,
            })
        };
        let tile_keys = module("tile_keys", shaders::TILE_KEYS);
        let scan = module("scan", shaders::SCAN);
        let radix = module("radix_sort", shaders::RADIX_SORT);
        Self {
            project: pipeline(&module("project", shaders::PROJECT), "main"),
            tile_count: pipeline(&tile_keys, "count"),
            tile_emit: pipeline(&tile_keys, "emit"),
            scan_blocks: pipeline(&scan, "scan_blocks"),
            scan_add: pipeline(&scan, "add_offsets"),
            radix_histogram: pipeline(&radix, "histogram"),
            radix_scatter: pipeline(&radix, "scatter"),
            tile_ranges: pipeline(&module("tile_ranges", shaders::TILE_RANGES), "main"),
            tile_ids: pipeline(&module("tile_ids", shaders::TILE_IDS), "main"),
            rasterize: pipeline(&module("rasterize", shaders::RASTERIZE), "main"),
            rasterize_backward: pipeline(
                &module("rasterize_backward", shaders::RASTERIZE_BACKWARD),
                "main",
            ),
            reduce_grads: pipeline(&module("reduce_grads", shaders::REDUCE_GRADS), "main"),
            project_backward: pipeline(
                &module("project_backward", shaders::PROJECT_BACKWARD),
                "main",
            ),
        }
    }
}

/// An adapter, its device and queue, and the compiled kernels.
pub struct Gpu {
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    pub(crate) kernels: Kernels,
    /// What the adapter reports (name, backend, device type).
    pub info: wgpu::AdapterInfo,
    max_dim: u32,
    pub(crate) max_binding: u64,
}

impl Gpu {
    /// The default adapter (`WGPU_BACKEND` / `WGPU_ADAPTER_NAME` honoured) with default
    /// options.
    ///
    /// # Errors
    /// [`Error::NoDevice`] when no adapter exists or the device request fails.
    pub fn new() -> Result<Self, Error> {
        Self::with_options(GpuOptions::default())
    }

    /// The default adapter, opened with `options`.
    ///
    /// # Errors
    /// [`Error::NoDevice`] when no adapter exists or the device request fails.
    pub fn with_options(options: GpuOptions) -> Result<Self, Error> {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter =
            pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default()))
                .map_err(|e| Error::NoDevice(e.to_string()))?;
        let info = adapter.get_info();
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("pgslam"),
            required_limits: limits.clone(),
            ..wgpu::DeviceDescriptor::default()
        }))
        .map_err(|e| Error::NoDevice(e.to_string()))?;
        let max_dim = limits.max_compute_workgroups_per_dimension.min(
            options
                .max_workgroups_per_dimension
                .unwrap_or(u32::MAX)
                .max(1),
        );
        Ok(Self {
            kernels: Kernels::new(&device),
            device,
            queue,
            info,
            max_dim,
            max_binding: limits.max_storage_buffer_binding_size,
        })
    }

    /// Records one dispatch of `kernel` over `workgroups` (x, y), with `bindings` as
    /// (binding index, buffer) of group 0.
    pub(crate) fn pass(
        &self,
        enc: &mut wgpu::CommandEncoder,
        kernel: &wgpu::ComputePipeline,
        bindings: &[(u32, &wgpu::Buffer)],
        workgroups: (u32, u32),
    ) {
        if workgroups.0 == 0 || workgroups.1 == 0 {
            return;
        }
        let entries: Vec<wgpu::BindGroupEntry<'_>> = bindings
            .iter()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: *i,
                resource: b.as_entire_binding(),
            })
            .collect();
        let bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &kernel.get_bind_group_layout(0),
            entries: &entries,
        });
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
        pass.set_pipeline(kernel);
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups(workgroups.0, workgroups.1, 1);
    }

    /// A one-dimensional launch of `workgroups`, as rows of at most the dimension limit (the
    /// kernels recover the linear index with `linear_workgroup`).
    pub(crate) fn grid(&self, workgroups: u32) -> (u32, u32) {
        if workgroups <= self.max_dim {
            (workgroups, 1)
        } else {
            (self.max_dim, workgroups.div_ceil(self.max_dim))
        }
    }

    /// Submits `enc` after copying each (buffer, offset, bytes) into `staging`, waits, and returns the
    /// bytes of each: one map for all of them.
    pub(crate) fn read(
        &self,
        mut enc: wgpu::CommandEncoder,
        staging: &wgpu::Buffer,
        reads: &[(&wgpu::Buffer, u64, u64)],
    ) -> Result<Vec<Vec<u8>>, Error> {
        let mut offset = 0;
        for (src, from, size) in reads {
            if *size > 0 {
                enc.copy_buffer_to_buffer(src, *from, staging, offset, *size);
            }
            offset += size;
        }
        self.queue.submit([enc.finish()]);
        if offset == 0 {
            return Ok(reads.iter().map(|_| Vec::new()).collect());
        }
        let (tx, rx) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, ..offset, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| Error::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| Error::Readback(e.to_string()))?
            .map_err(|e| Error::Readback(e.to_string()))?;
        let out = {
            let bytes = staging
                .get_mapped_range(..offset)
                .map_err(|e| Error::Readback(e.to_string()))?;
            let mut at = 0usize;
            reads
                .iter()
                .map(|(_, _, size)| {
                    let part = bytes[at..at + *size as usize].to_vec();
                    at += *size as usize;
                    part
                })
                .collect()
        };
        staging.unmap();
        Ok(out)
    }
}
