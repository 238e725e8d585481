//! Criterion benches of the rasterizer: forward and backward over Gaussian count × resolution.
//! `cargo bench -p splat-core`; the JSON example `raster_bench` gives the fragment rates.

mod scene;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use splat_core::{Image, ImageGrads, RenderOptions, render};

fn raster(c: &mut Criterion) {
    let mut group = c.benchmark_group("raster");
    group.sample_size(10);
    for &(w, h, n) in &[(320u32, 240u32, 50_000usize), (640, 480, 200_000)] {
        let (cloud, camera) = scene::bench_scene(w, h, n, 1);
        let opts = RenderOptions::default();
        let id = format!("{w}x{h}/{n}");
        group.bench_function(BenchmarkId::new("forward", &id), |b| {
            b.iter(|| render(&cloud, &camera, &opts).expect("renders"))
        });
        let out = render(&cloud, &camera, &opts).expect("renders");
        let v = Image::new(w, h, [1e-3f32, -2e-3, 1.5e-3]);
        let grads = ImageGrads {
            color: Some(&v),
            ..ImageGrads::default()
        };
        group.bench_function(BenchmarkId::new("backward", &id), |b| {
            b.iter(|| out.backward(&cloud, &grads).expect("backward"))
        });
    }
    group.finish();
}

fn losses(c: &mut Criterion) {
    let a = Image::new(640, 480, [0.3f32, 0.5, 0.7]);
    let mut b = a.clone();
    for (i, p) in b.as_mut_slice().iter_mut().enumerate() {
        p[0] += (i % 7) as f32 * 0.01;
    }
    c.bench_function("loss/photometric_640x480", |bench| {
        bench.iter(|| splat_core::loss::photometric(&a, &b, 0.8, None).expect("loss"))
    });
}

criterion_group!(benches, raster, losses);
criterion_main!(benches);
