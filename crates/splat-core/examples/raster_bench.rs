//! Machine-readable rasterizer benchmark: forward and backward time of the CPU rasterizer on
//! a seeded scene.
//!
//! ```text
//! cargo run --release -p splat-core --example raster_bench -- \
//!     --width 640 --height 480 --gaussians 200000 --json
//! ```
//! The JSON line is described in `benches/raster_bench_driver.rs` (shared with splat-wgpu's
//! example); this one adds `"threads"`.

#[path = "../benches/raster_bench_driver.rs"]
mod driver;

fn main() {
    let threads = rayon::current_num_threads();
    if let Err(e) = driver::run(
        &mut splat_core::CpuRasterizer,
        serde_json::json!({ "threads": threads }),
    ) {
        eprintln!("{e}");
        std::process::exit(2);
    }
}
