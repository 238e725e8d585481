//! Criterion bench of the rolling-shutter rectification of one frame at the pipeline's
//! default processing resolution (320×240) and at full resolution (640×480), the work
//! `rolling_shutter_readout_s > 0` adds to every frame: `cargo bench -p tracking --bench
//! rolling_shutter`. The content does not change the work, so the frame is a colour ramp
//! over a wall 2 m away.

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use splat_core::{Frame, Image, Intrinsics};
use tracking::rectify_rolling_shutter;

fn frame(w: u32, h: u32) -> Frame {
    let k = Intrinsics::try_new(
        0.84 * w as f32,
        0.84 * w as f32,
        (w as f32 - 1.0) / 2.0,
        (h as f32 - 1.0) / 2.0,
        w,
        h,
    )
    .expect("valid");
    let rgb = Image::from_vec(
        w,
        h,
        (0..w * h)
            .map(|i| [(i % w) as f32 / w as f32, (i / w) as f32 / h as f32, 0.5])
            .collect(),
    )
    .expect("size");
    Frame::try_new(0.0, rgb, Image::new(w, h, 2.0), k).expect("valid")
}

fn rectify(c: &mut Criterion) {
    // fr1_rpy's median rate, 60 °/s, about a tilted axis; a 25 ms readout.
    let omega = DVec3::new(0.6, 0.8, 0.2).normalize() * 60f64.to_radians();
    let mut group = c.benchmark_group("rectify_rolling_shutter");
    group.sample_size(30);
    for (w, h) in [(320, 240), (640, 480)] {
        let f = frame(w, h);
        group.bench_function(format!("{w}x{h}"), |b| {
            b.iter(|| rectify_rolling_shutter(&f, omega, 0.025))
        });
    }
    group.finish();
}

criterion_group!(benches, rectify);
criterion_main!(benches);
