//! Which rasterizer renders and differentiates the maps: splat-core on the CPU, or
//! splat-wgpu on a GPU (Vulkan, Metal, DX12 or GL through wgpu).

use splat_core::{CpuRasterizer, Rasterizer};

/// The rendering backend of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// splat-core's multi-threaded CPU rasterizer (bitwise reproducible).
    #[default]
    Cpu,
    /// splat-wgpu's compute kernels on the default wgpu adapter (`WGPU_BACKEND`,
    /// `WGPU_ADAPTER_NAME` select it).
    Wgpu,
}

impl Backend {
    /// Opens the backend.
    ///
    /// # Errors
    /// [`splat_core::Error::Backend`] when no GPU adapter exists, or when pgslam was built
    /// without its `wgpu` feature.
    pub fn open(self) -> splat_core::Result<Box<dyn Rasterizer>> {
        match self {
            Self::Cpu => Ok(Box::new(CpuRasterizer)),
            Self::Wgpu => open_wgpu(),
        }
    }
}

impl std::str::FromStr for Backend {
    type Err = String;

    /// `cpu` or `wgpu`, as in config files.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "cpu" => Ok(Self::Cpu),
            "wgpu" => Ok(Self::Wgpu),
            other => Err(format!("unknown backend '{other}' (cpu or wgpu)")),
        }
    }
}

#[cfg(feature = "wgpu")]
fn open_wgpu() -> splat_core::Result<Box<dyn Rasterizer>> {
    let gpu = splat_wgpu::Gpu::new()?;
    Ok(Box::new(splat_wgpu::GpuRasterizer::new(gpu)))
}

#[cfg(not(feature = "wgpu"))]
fn open_wgpu() -> splat_core::Result<Box<dyn Rasterizer>> {
    Err(splat_core::Error::Backend {
        backend: "wgpu",
        reason: "this pgslam was built without its `wgpu` feature".into(),
    })
}
