//! `--backend wgpu`: the pipeline on splat-wgpu's kernels (Mesa's lavapipe in CI) follows
//! the CPU backend's trajectory. A missing adapter fails loudly: CI installs lavapipe
//! (`apt-get install -y mesa-vulkan-drivers`).

#![allow(clippy::unwrap_used)]

use datasets::FrameSource;
use pgslam::{Backend, Pipeline, PipelineConfig};
use synthetic::DemoRoom;

fn run(backend: Backend, demo: &DemoRoom) -> Pipeline {
    let mut p = Pipeline::new(PipelineConfig {
        backend,
        perception: pgslam::PerceptionConfig {
            network: false,
            ..Default::default()
        },
        ..PipelineConfig::default()
    })
    .expect("a wgpu adapter (CI installs lavapipe: apt-get install -y mesa-vulkan-drivers)");
    for i in 0..demo.len() {
        assert!(
            p.process(demo.frame(i).unwrap()).unwrap().tracked,
            "{backend:?}: frame {i}"
        );
    }
    p
}

#[test]
fn the_wgpu_backend_follows_the_cpu_backend_on_the_demo() {
    let demo = DemoRoom::new(12);
    let cpu = run(Backend::Cpu, &demo);
    let gpu = run(Backend::Wgpu, &demo);
    assert_eq!((cpu.backend_name(), gpu.backend_name()), ("cpu", "wgpu"));
    // Same algorithm, gradients equal to rounding (splat-wgpu's parity tests): over a dozen
    // frames of mapping and tracking the rounding differences grow, but stay far below the
    // demo's 0.7 cm error. Measured here: 0.14 mm at most.
    let worst = cpu
        .trajectory()
        .poses
        .iter()
        .zip(&gpu.trajectory().poses)
        .map(|(a, b)| (a.translation - b.translation).length())
        .fold(0.0, f64::max);
    eprintln!(
        "worst position difference cpu vs wgpu: {:.3} mm",
        worst * 1e3
    );
    assert!(worst < 1e-3, "{worst} m");
    let (nc, ng) = (cpu.background().len(), gpu.background().len());
    assert!(nc.abs_diff(ng) * 100 <= nc, "{nc} vs {ng} Gaussians");
}
