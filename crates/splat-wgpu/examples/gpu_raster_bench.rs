//! The GPU rasterizer on splat-core's benchmark scene, printing splat-core's `raster_bench`
//! JSON schema (plus `"adapter"`) so numbers from a real GPU sit beside the CPU's:
//!
//! ```text
//! cargo run --release -p splat-wgpu --example gpu_raster_bench -- --width 640 --height 480 --gaussians 200000 --json
//! ```
//! Times include the readbacks (images after the forward, gradients after the backward). On
//! lavapipe only correctness counts, never these times.

#[path = "../../splat-core/benches/raster_bench_driver.rs"]
mod driver;

use splat_wgpu::{Gpu, GpuRasterizer};

fn main() {
    let result = Gpu::new().map_err(|e| e.to_string()).and_then(|gpu| {
        let adapter = serde_json::json!({
            "threads": null,
            "adapter": gpu.info.name,
        });
        driver::run(&mut GpuRasterizer::new(gpu), adapter)
    });
    if let Err(e) = result {
        eprintln!("{e}");
        std::process::exit(2);
    }
}
