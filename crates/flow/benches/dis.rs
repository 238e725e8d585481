//! Criterion bench of DIS per preset at 640×480 on a procedural texture moved by a sub-pixel
//! shift, and of `medium` at 320×240 (the pipeline's default processing resolution, where the
//! flow constraint runs), forward and both ways: `cargo bench -p flow`. The comparison with
//! OpenCV on real frames is `bench/flow_vs_opencv.py`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use flow::{ConsistencyConfig, Dis, OpticalFlow, Preset, forward_backward};
use splat_core::RgbImage;

fn texture(w: u32, h: u32, shift: f32) -> RgbImage {
    let data = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f32 - shift, (i / w) as f32 + 0.5 * shift);
            let v = 0.5
                + 0.2 * (x * 0.11).sin() * (y * 0.07).cos()
                + 0.15 * (x * 0.31 + y * 0.23).sin()
                + 0.1 * (x * 0.05 - y * 0.17).cos();
            [v, v, v]
        })
        .collect();
    RgbImage::from_vec(w, h, data).expect("sized")
}

fn dis(c: &mut Criterion) {
    let (a, b) = (texture(640, 480, 0.0), texture(640, 480, 2.7));
    let mut group = c.benchmark_group("dis_640x480");
    group.sample_size(10);
    for (name, preset) in [
        ("ultrafast", Preset::UltraFast),
        ("fast", Preset::Fast),
        ("medium", Preset::Medium),
    ] {
        let method = Dis::new(preset);
        group.bench_function(BenchmarkId::from_parameter(name), |bench| {
            bench.iter(|| method.flow(&a, &b).expect("flow"))
        });
    }
    group.finish();
}

fn dis_processing_resolution(c: &mut Criterion) {
    let (a, b) = (texture(320, 240, 0.0), texture(320, 240, 1.35));
    let mut group = c.benchmark_group("dis_medium_320x240");
    group.sample_size(20);
    let method = Dis::new(Preset::Medium);
    group.bench_function("forward", |bench| {
        bench.iter(|| method.flow(&a, &b).expect("flow"))
    });
    let consistency = ConsistencyConfig::default();
    group.bench_function("forward_backward", |bench| {
        bench.iter(|| forward_backward(&method, &a, &b, &consistency).expect("flow"))
    });
    group.finish();
}

criterion_group!(benches, dis, dis_processing_resolution);
criterion_main!(benches);
