//! Criterion bench of one linearisation of each tracking residual term at the pipeline's
//! default processing resolution (320×240), the unit of work every LM step of both stages
//! repeats: `cargo bench -p tracking`. The scene is a textured, dented wall of 12 000
//! Gaussians 2–2.6 m away, seen by a camera moved 1 cm and 0.5° from the model camera.

use criterion::{Criterion, criterion_group, criterion_main};
use glam::{DVec3, Quat, Vec3};
use splat_core::{
    Camera, CpuRasterizer, GaussianCloud, GaussianInit, Intrinsics, Pose, Rasterizer,
    RenderOptions, Twist,
};
use tracking::{FlowTerm, LevelPair, PhotometricDepthTerm, PreviousView, ResidualTerm, pyramid};

fn wall() -> GaussianCloud {
    let mut cloud = GaussianCloud::new();
    for i in 0..120 {
        for j in 0..100 {
            let (x, y) = (-1.8 + 0.03 * i as f32, -1.4 + 0.028 * j as f32);
            cloud.push(GaussianInit {
                mean: Vec3::new(x, y, 2.3 + 0.3 * (x * 2.0).sin() * (y * 1.5).cos()),
                scale: Vec3::splat(0.02),
                rotation: Quat::IDENTITY,
                opacity: 0.9,
                color: Vec3::new(0.3 + 0.6 * ((i * 7 + j * 3) % 11) as f32 / 10.0, 0.5, 0.4),
            });
        }
    }
    cloud
}

fn intrinsics() -> Intrinsics {
    Intrinsics::try_new(270.0, 270.0, 159.5, 119.5, 320, 240).expect("valid")
}

fn motion() -> Pose {
    Pose::exp(Twist {
        rho: DVec3::new(0.01, 0.0, 0.0),
        phi: DVec3::new(0.0, 0.5f64.to_radians(), 0.0),
    })
}

fn terms(c: &mut Criterion) {
    let cloud = wall();
    let k = intrinsics();
    let opts = RenderOptions {
        top_k: 4,
        ..RenderOptions::default()
    };
    let render = |pose: Pose| {
        CpuRasterizer
            .render(&cloud, &Camera::from_world_pose(k, pose), &opts)
            .expect("render")
    };
    let (model, observed) = (render(Pose::IDENTITY), render(motion()));
    let level = |r: &splat_core::Render| {
        let intensity = pyramid::luminance(&r.color);
        pyramid::build(intensity, r.normalized_depth(0.5), k, 1)
    };
    let (model_levels, observed_levels) = (level(&model), level(&observed));
    let pair = LevelPair {
        observed: &observed_levels[0],
        model: &model_levels[0],
        objects: None,
    };
    let mut group = c.benchmark_group("linearize_320x240");
    group.sample_size(30);
    let photometric = PhotometricDepthTerm {
        weights: Default::default(),
        huber_intensity: 0.02,
        huber_depth_m: 0.005,
        stride: 1,
    };
    group.bench_function("photometric_depth", |b| {
        b.iter(|| photometric.linearize(&pair, &Pose::IDENTITY))
    });
    // The cost alone, as the solver judges a trial step after a rejected one.
    group.bench_function("photometric_depth_cost", |b| {
        b.iter(|| photometric.cost_split(&pair, &Pose::IDENTITY, &[]))
    });
    // The flow constraint with the pipeline's defaults: every 2nd pixel, top 4 contributors.
    let contributors = model.contributors.as_ref().expect("top-k requested");
    let view = PreviousView {
        cloud: &cloud,
        contributors,
        pose: Pose::IDENTITY,
        intrinsics: k,
        next_means: None,
    };
    let flow = FlowTerm::new(&view, Pose::IDENTITY, |_, _| Some([1.0, 0.0]), 2, 0.5, 1.0);
    group.bench_function("flow", |b| b.iter(|| flow.linearize(&pair, &motion())));
    group.bench_function("flow_cost", |b| {
        b.iter(|| flow.cost_split(&pair, &motion(), &[]))
    });
    group.finish();
}

criterion_group!(benches, terms);
criterion_main!(benches);
