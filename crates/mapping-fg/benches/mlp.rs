//! Criterion bench of the deformation network D: one forward and backward pass over a human's
//! Gaussians (11 040 on OpenBody, one per face) at the CPU default and up to the paper's size:
//! `cargo bench -p mapping-fg --bench mlp`. `encode` times the positional encoding E(μ) of
//! the rest positions alone, which the passes include and a human map keeps between updates.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use faer::Mat;
use mapping_fg::{DeformationMlp, MlpConfig};

const GAUSSIANS: usize = 11_040;

fn mlp(c: &mut Criterion) {
    let mut rng = fastrand::Rng::with_seed(1);
    let rest: Vec<[f64; 3]> = (0..GAUSSIANS)
        .map(|_| [rng.f64() - 0.5, 1.7 * rng.f64(), 0.3 * rng.f64()])
        .collect();
    let pose: Vec<f64> = (0..mapping_fg::human::POSE_FEATURES)
        .map(|_| 0.1 * (rng.f64() - 0.5))
        .collect();
    let d = Mat::from_fn(GAUSSIANS, 6, |i, j| ((i + j) % 7) as f64 * 1e-3);
    let mut group = c.benchmark_group("deformation_mlp_11040");
    group.sample_size(10);
    for (depth, width) in [(2, 64), (4, 128), (8, 256)] {
        let net = DeformationMlp::new(&MlpConfig {
            depth,
            width,
            ..MlpConfig::default()
        });
        group.bench_function(
            BenchmarkId::from_parameter(format!("{depth}x{width}")),
            |b| {
                b.iter(|| {
                    let act = net.forward(&rest, &pose);
                    net.backward(&act, d.as_ref())
                })
            },
        );
    }
    let net = DeformationMlp::new(&MlpConfig::default());
    group.bench_function("encode", |b| b.iter(|| net.encode(&rest)));
    group.finish();
}

criterion_group!(benches, mlp);
criterion_main!(benches);
