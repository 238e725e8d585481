//! The deformation network D of eq. 6: (E(μ), ΔΘ_{t,t+1}) → (Δμ, ΔR) for every Gaussian of a
//! human, a plain MLP on faer GEMMs with its backward pass and Adam.
//!
//! - E is NeRF's positional encoding of the Gaussian's rest-pose position in the body frame,
//!   [μ, sin(2^k π μ), cos(2^k π μ)] for k < `frequencies`.
//! - ΔΘ (eq. 5) enters as the 23 joints' rotation variations in axis-angle. It is the same for
//!   every Gaussian of a frame, so its part of the first layer is computed once and broadcast.
//! - Two linear heads read the last hidden layer: Δμ (m) and ΔR as an axis-angle vector. Both
//!   start at zero, so an untrained network leaves the body exactly as skinning put it.
//! - The Gaussians are processed in blocks of 1024 rows on rayon's threads: each row is
//!   independent but for the weight gradients, which are summed block by block in a fixed
//!   order, so a result does not depend on the thread count.

use std::sync::Arc;

use faer::{Mat, MatRef};
use rayon::prelude::*;

/// Size and training of the deformation network (TOML `[humans.mlp]`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MlpConfig {
    /// Run the network (off: linear blend skinning alone moves the Gaussians).
    pub enabled: bool,
    /// Hidden layers (the paper: 8).
    pub depth: usize,
    /// Units per hidden layer (the paper: 256).
    pub width: usize,
    /// Frequencies of the positional encoding E.
    pub frequencies: usize,
    /// Adam's learning rate.
    pub learning_rate: f64,
    /// Seed of the initial weights.
    pub seed: u64,
}

impl Default for MlpConfig {
    /// A CPU size (docs/humans.md has the measured table); `paper()` is the paper's.
    fn default() -> Self {
        Self {
            enabled: true,
            depth: 2,
            width: 64,
            frequencies: 4,
            learning_rate: 1e-3,
            seed: 1,
        }
    }
}

impl MlpConfig {
    /// The paper's network: 8 hidden layers of 256 units.
    pub fn paper() -> Self {
        Self {
            depth: 8,
            width: 256,
            ..Self::default()
        }
    }
}

/// Joints whose rotation variation feeds the network (SMPL's 23 non-root joints).
pub const POSE_JOINTS: usize = 23;
/// Length of the pose-variation input (axis-angle per joint).
pub const POSE_FEATURES: usize = 3 * POSE_JOINTS;
/// Network outputs per Gaussian: Δμ (3) then ΔR as axis-angle (3).
pub const OUTPUTS: usize = 6;

/// One dense layer y = W x + b, W row-major (out × in).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
struct Dense {
    inputs: usize,
    outputs: usize,
    w: Vec<f64>,
    b: Vec<f64>,
}

impl Dense {
    /// He-initialised weights (ReLU layers), or zeros.
    fn new(inputs: usize, outputs: usize, rng: Option<&mut fastrand::Rng>) -> Self {
        let w = match rng {
            Some(rng) => {
                let s = (2.0 / inputs as f64).sqrt();
                // Box–Muller normals.
                (0..inputs * outputs)
                    .map(|_| {
                        let (u, v) = (rng.f64().max(1e-12), rng.f64());
                        s * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
                    })
                    .collect()
            }
            None => vec![0.0; inputs * outputs],
        };
        Self {
            inputs,
            outputs,
            w,
            b: vec![0.0; outputs],
        }
    }

    fn weights(&self) -> MatRef<'_, f64> {
        MatRef::from_row_major_slice(&self.w, self.outputs, self.inputs)
    }

    /// X Wᵀ + b for the rows of `x` (N × in), plus `shift` (out) when given.
    fn forward(&self, x: MatRef<'_, f64>, shift: Option<&[f64]>) -> Mat<f64> {
        let mut y = x * self.weights().transpose();
        for j in 0..self.outputs {
            let add = self.b[j] + shift.map_or(0.0, |s| s[j]);
            for i in 0..y.nrows() {
                y[(i, j)] += add;
            }
        }
        y
    }

    /// Adds dL/dW = Gᵀ X and dL/db = Σ rows of G to `grad`.
    fn accumulate(&self, x: MatRef<'_, f64>, g: MatRef<'_, f64>, grad: &mut Dense) {
        let gw = g.transpose() * x;
        for o in 0..self.outputs {
            for i in 0..self.inputs {
                grad.w[o * self.inputs + i] += gw[(o, i)];
            }
            grad.b[o] += (0..g.nrows()).map(|r| g[(r, o)]).sum::<f64>();
        }
    }
}

/// Gaussians per block of the forward and backward passes: fixed, so that the order in which
/// the weight gradients are summed does not depend on the machine.
const ROWS_PER_BLOCK: usize = 1024;

/// E(μ) of a set of rest positions, in blocks of rows ([`DeformationMlp::encode`]). The rest
/// positions of a human's Gaussians stay put while its map is optimised, so one encoding
/// serves every iteration.
#[derive(Clone, Debug)]
pub struct Encoding {
    frequencies: usize,
    rows: usize,
    blocks: Arc<[Mat<f64>]>,
}

/// One block's activations.
struct Block {
    /// Each hidden layer's output after the ReLU (rows × width).
    hidden: Vec<Mat<f64>>,
}

/// What [`DeformationMlp::forward`] keeps for the backward pass.
pub struct Activations {
    /// Encoded inputs.
    encoded: Encoding,
    /// The pose variation.
    pose: Vec<f64>,
    /// Per block of rows.
    blocks: Vec<Block>,
    /// Δμ and ΔR per Gaussian (N × 6).
    pub outputs: Mat<f64>,
}

/// D of eq. 6.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DeformationMlp {
    frequencies: usize,
    /// First layer, encoded-position part.
    first: Dense,
    /// First layer, pose-variation part (no bias: `first` has it).
    first_pose: Dense,
    /// Hidden layers 2 … depth.
    hidden: Vec<Dense>,
    /// The Δμ and ΔR heads, stacked (6 × width).
    heads: Dense,
    adam: Adam,
}

impl DeformationMlp {
    /// A new network of `cfg`'s size: hidden layers He-initialised from `cfg.seed`, heads zero.
    pub fn new(cfg: &MlpConfig) -> Self {
        let mut rng = fastrand::Rng::with_seed(cfg.seed);
        let width = cfg.width.max(1);
        let encoded = encoded_len(cfg.frequencies);
        let first = Dense::new(encoded, width, Some(&mut rng));
        let mut first_pose = Dense::new(POSE_FEATURES, width, Some(&mut rng));
        first_pose.b.clear();
        let hidden = (1..cfg.depth.max(1))
            .map(|_| Dense::new(width, width, Some(&mut rng)))
            .collect();
        Self {
            frequencies: cfg.frequencies,
            first,
            first_pose,
            hidden,
            heads: Dense::new(width, OUTPUTS, None),
            adam: Adam::default(),
        }
    }

    /// Multiply–adds of one forward pass per Gaussian (the pose part, shared, not counted).
    pub fn flops_per_gaussian(&self) -> usize {
        let layers = std::iter::once(&self.first)
            .chain(&self.hidden)
            .chain(std::iter::once(&self.heads));
        layers.map(|l| 2 * l.inputs * l.outputs).sum()
    }

    /// Parameters in all.
    pub fn parameter_count(&self) -> usize {
        self.layers().map(|l| l.w.len() + l.b.len()).sum()
    }

    fn layers(&self) -> impl Iterator<Item = &Dense> {
        [&self.first, &self.first_pose]
            .into_iter()
            .chain(&self.hidden)
            .chain(std::iter::once(&self.heads))
    }

    fn layers_mut(&mut self) -> impl Iterator<Item = &mut Dense> {
        [&mut self.first, &mut self.first_pose]
            .into_iter()
            .chain(&mut self.hidden)
            .chain(std::iter::once(&mut self.heads))
    }

    /// E(μ) of rest positions `rest` (body frame), for [`Self::forward_encoded`].
    pub fn encode(&self, rest: &[[f64; 3]]) -> Encoding {
        Encoding {
            frequencies: self.frequencies,
            rows: rest.len(),
            blocks: rest
                .par_chunks(ROWS_PER_BLOCK)
                .map(|r| encode(r, self.frequencies))
                .collect::<Vec<_>>()
                .into(),
        }
    }

    /// Δμ, ΔR for Gaussians at rest positions `rest` (body frame) under the pose variation
    /// `pose` ([`POSE_FEATURES`] values).
    ///
    /// # Panics
    /// When `pose` does not have [`POSE_FEATURES`] values (a programming error).
    pub fn forward(&self, rest: &[[f64; 3]], pose: &[f64]) -> Activations {
        self.forward_encoded(&self.encode(rest), pose)
    }

    /// [`Self::forward`] on rest positions already encoded.
    ///
    /// # Panics
    /// When `pose` does not have [`POSE_FEATURES`] values, or `encoded` was made by a network
    /// of other frequencies (programming errors).
    pub fn forward_encoded(&self, encoded: &Encoding, pose: &[f64]) -> Activations {
        assert_eq!(pose.len(), POSE_FEATURES, "pose variation length");
        assert_eq!(
            encoded.frequencies, self.frequencies,
            "encoding frequencies"
        );
        let shift: Vec<f64> = {
            let p = MatRef::from_row_major_slice(pose, 1, POSE_FEATURES);
            let s = p * self.first_pose.weights().transpose();
            (0..s.ncols()).map(|j| s[(0, j)]).collect()
        };
        let (blocks, heads): (Vec<Block>, Vec<Mat<f64>>) = encoded
            .blocks
            .par_iter()
            .map(|e| {
                let mut h = self.first.forward(e.as_ref(), Some(&shift));
                relu(&mut h);
                let mut hidden = vec![h];
                for layer in &self.hidden {
                    let mut h = layer.forward(hidden.last().expect("one layer").as_ref(), None);
                    relu(&mut h);
                    hidden.push(h);
                }
                let out = self
                    .heads
                    .forward(hidden.last().expect("one layer").as_ref(), None);
                (Block { hidden }, out)
            })
            .unzip();
        let mut outputs = Mat::zeros(encoded.rows, OUTPUTS);
        for (b, head) in heads.iter().enumerate() {
            outputs
                .as_mut()
                .subrows_mut(b * ROWS_PER_BLOCK, head.nrows())
                .copy_from(head);
        }
        Activations {
            encoded: encoded.clone(),
            pose: pose.to_vec(),
            blocks,
            outputs,
        }
    }

    /// dL/d(every parameter), in the order [`Self::apply`] takes, from dL/d outputs (N × 6).
    pub fn backward(&self, act: &Activations, d_outputs: MatRef<'_, f64>) -> Vec<f64> {
        let parts: Vec<Vec<f64>> = act
            .blocks
            .par_iter()
            .zip(act.encoded.blocks.par_iter())
            .enumerate()
            .map(|(b, (block, encoded))| {
                let rows = encoded.nrows();
                let d = d_outputs.subrows(b * ROWS_PER_BLOCK, rows);
                self.block_gradient(block, encoded.as_ref(), &act.pose, d)
            })
            .collect();
        let mut total = vec![0.0; self.parameter_count()];
        for part in &parts {
            total.iter_mut().zip(part).for_each(|(t, p)| *t += p);
        }
        total
    }

    /// One block's share of [`Self::backward`].
    fn block_gradient(
        &self,
        block: &Block,
        encoded: MatRef<'_, f64>,
        pose: &[f64],
        d_outputs: MatRef<'_, f64>,
    ) -> Vec<f64> {
        let mut grad = self.zeroed();
        let last = block.hidden.len() - 1;
        self.heads
            .accumulate(block.hidden[last].as_ref(), d_outputs, &mut grad.heads);
        let mut g = d_outputs * self.heads.weights();
        for k in (0..=last).rev() {
            relu_backward(&mut g, &block.hidden[k]);
            if k == 0 {
                self.first.accumulate(encoded, g.as_ref(), &mut grad.first);
                for o in 0..self.first_pose.outputs {
                    let col: f64 = (0..g.nrows()).map(|r| g[(r, o)]).sum();
                    for (i, p) in pose.iter().enumerate() {
                        grad.first_pose.w[o * POSE_FEATURES + i] += col * p;
                    }
                }
            } else {
                let layer = &self.hidden[k - 1];
                layer.accumulate(
                    block.hidden[k - 1].as_ref(),
                    g.as_ref(),
                    &mut grad.hidden[k - 1],
                );
                g = g.as_ref() * layer.weights();
            }
        }
        grad.parameters()
    }

    /// A copy with every parameter zero (the gradient accumulator).
    fn zeroed(&self) -> Self {
        let zero = |l: &Dense| Dense {
            w: vec![0.0; l.w.len()],
            b: vec![0.0; l.b.len()],
            ..*l
        };
        Self {
            frequencies: self.frequencies,
            first: zero(&self.first),
            first_pose: zero(&self.first_pose),
            hidden: self.hidden.iter().map(zero).collect(),
            heads: zero(&self.heads),
            // Not the moments: a gradient has none.
            adam: Adam::default(),
        }
    }

    /// Every parameter, flattened: for each layer its weights then its biases.
    pub fn parameters(&self) -> Vec<f64> {
        self.layers()
            .flat_map(|l| l.w.iter().chain(&l.b).copied())
            .collect()
    }

    /// Sets every parameter from [`Self::parameters`]' order.
    ///
    /// # Panics
    /// When `values` is not [`Self::parameter_count`] long (a programming error).
    pub fn set_parameters(&mut self, values: &[f64]) {
        assert_eq!(values.len(), self.parameter_count(), "parameter count");
        let mut at = 0;
        for l in self.layers_mut() {
            for p in l.w.iter_mut().chain(l.b.iter_mut()) {
                *p = values[at];
                at += 1;
            }
        }
    }

    /// One Adam step on the gradient `grad` ([`Self::backward`]'s order).
    pub fn apply(&mut self, grad: &[f64], learning_rate: f64) {
        let mut params = self.parameters();
        let step = self.adam.step(grad, |_| learning_rate);
        params.iter_mut().zip(step).for_each(|(p, s)| *p += s);
        self.set_parameters(&params);
    }
}

/// Adam's moments over a parameter vector.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) struct Adam {
    step: u64,
    m: Vec<f64>,
    v: Vec<f64>,
}

impl Adam {
    /// The increments of one step on `grad`, with parameter i's rate `rate(i)`.
    pub(crate) fn step(&mut self, grad: &[f64], rate: impl Fn(usize) -> f64) -> Vec<f64> {
        if self.m.len() != grad.len() {
            *self = Self {
                step: 0,
                m: vec![0.0; grad.len()],
                v: vec![0.0; grad.len()],
            };
        }
        self.step += 1;
        let (b1, b2, eps) = (0.9f64, 0.999f64, 1e-8);
        let c1 = 1.0 - b1.powi(self.step as i32);
        let c2 = 1.0 - b2.powi(self.step as i32);
        grad.iter()
            .zip(&mut self.m)
            .zip(&mut self.v)
            .enumerate()
            .map(|(i, ((g, m), v))| {
                *m = b1 * *m + (1.0 - b1) * g;
                *v = b2 * *v + (1.0 - b2) * g * g;
                -rate(i) * (*m / c1) / ((*v / c2).sqrt() + eps)
            })
            .collect()
    }
}

/// Length of E(μ).
fn encoded_len(frequencies: usize) -> usize {
    3 + 6 * frequencies
}

/// E(μ) of every row.
fn encode(rest: &[[f64; 3]], frequencies: usize) -> Mat<f64> {
    Mat::from_fn(rest.len(), encoded_len(frequencies), |i, j| {
        let p = rest[i];
        if j < 3 {
            return p[j];
        }
        let k = (j - 3) / 6;
        let c = (j - 3) % 6;
        let x = (1u64 << k) as f64 * std::f64::consts::PI * p[c % 3];
        if c < 3 { x.sin() } else { x.cos() }
    })
}

fn relu(h: &mut Mat<f64>) {
    for j in 0..h.ncols() {
        for i in 0..h.nrows() {
            h[(i, j)] = h[(i, j)].max(0.0);
        }
    }
}

/// Zeroes the gradient where the ReLU's output was 0.
fn relu_backward(g: &mut Mat<f64>, out: &Mat<f64>) {
    for j in 0..g.ncols() {
        for i in 0..g.nrows() {
            if out[(i, j)] <= 0.0 {
                g[(i, j)] = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inputs(n: usize, seed: u64) -> (Vec<[f64; 3]>, Vec<f64>) {
        let mut rng = fastrand::Rng::with_seed(seed);
        let rest = (0..n)
            .map(|_| [rng.f64() - 0.5, rng.f64() * 1.6, rng.f64() * 0.3 - 0.15])
            .collect();
        let pose = (0..POSE_FEATURES)
            .map(|_| 0.3 * (rng.f64() - 0.5))
            .collect();
        (rest, pose)
    }

    /// A network with non-zero heads, so every weight has a gradient.
    fn trained_like(cfg: &MlpConfig) -> DeformationMlp {
        let mut net = DeformationMlp::new(cfg);
        let mut rng = fastrand::Rng::with_seed(9);
        let mut p = net.parameters();
        p.iter_mut().for_each(|v| *v += 0.05 * (rng.f64() - 0.5));
        net.set_parameters(&p);
        net
    }

    /// L = Σ c ⊙ outputs for fixed random c.
    fn loss(net: &DeformationMlp, rest: &[[f64; 3]], pose: &[f64], c: &Mat<f64>) -> f64 {
        let out = net.forward(rest, pose).outputs;
        (0..out.nrows())
            .flat_map(|i| (0..OUTPUTS).map(move |j| (i, j)))
            .map(|(i, j)| out[(i, j)] * c[(i, j)])
            .sum()
    }

    /// A small [`trained_like`] network of `depth` hidden layers.
    fn small(depth: usize) -> DeformationMlp {
        trained_like(&MlpConfig {
            depth,
            width: 16,
            frequencies: 2,
            ..MlpConfig::default()
        })
    }

    #[test]
    fn gradients_match_finite_differences() {
        let net = small(3);
        let (rest, pose) = inputs(7, 3);
        let mut rng = fastrand::Rng::with_seed(5);
        let c = Mat::from_fn(rest.len(), OUTPUTS, |_, _| rng.f64() - 0.5);
        let grad = net.backward(&net.forward(&rest, &pose), c.as_ref());
        let params = net.parameters();
        assert_eq!(grad.len(), params.len());
        let h = 1e-6;
        let mut worst = 0.0f64;
        let mut nonzero = 0;
        for k in 0..params.len() {
            let mut probe = net.clone();
            let mut p = params.clone();
            p[k] += h;
            probe.set_parameters(&p);
            let up = loss(&probe, &rest, &pose, &c);
            p[k] -= 2.0 * h;
            probe.set_parameters(&p);
            let down = loss(&probe, &rest, &pose, &c);
            let fd = (up - down) / (2.0 * h);
            worst = worst.max((fd - grad[k]).abs() / (1e-6 + fd.abs().max(grad[k].abs())));
            nonzero += usize::from(grad[k].abs() > 1e-9);
        }
        assert!(worst < 1e-4, "worst relative gradient error {worst:.2e}");
        assert!(
            nonzero > params.len() / 2,
            "only {nonzero} non-zero gradients"
        );
    }

    #[test]
    fn rows_spread_over_several_blocks_give_the_same_outputs_and_gradient() {
        let net = small(2);
        // Three blocks, the last one partial.
        let (rest, pose) = inputs(2 * ROWS_PER_BLOCK + 300, 4);
        let all = net.forward(&rest, &pose).outputs;
        for i in [
            0,
            ROWS_PER_BLOCK - 1,
            ROWS_PER_BLOCK,
            2 * ROWS_PER_BLOCK + 299,
        ] {
            let alone = net.forward(&rest[i..=i], &pose).outputs;
            for j in 0..OUTPUTS {
                assert!(
                    (all[(i, j)] - alone[(0, j)]).abs() <= 1e-12 * (1.0 + alone[(0, j)].abs()),
                    "row {i}, output {j}: {} in the batch, {} alone",
                    all[(i, j)],
                    alone[(0, j)]
                );
            }
        }
        // The summed gradient against a central difference along one random direction.
        let mut rng = fastrand::Rng::with_seed(8);
        let c = Mat::from_fn(rest.len(), OUTPUTS, |_, _| rng.f64() - 0.5);
        let grad = net.backward(&net.forward(&rest, &pose), c.as_ref());
        let params = net.parameters();
        let v: Vec<f64> = params.iter().map(|_| rng.f64() - 0.5).collect();
        let h = 1e-6;
        let at = |sign: f64| {
            let mut probe = net.clone();
            let p: Vec<f64> = params
                .iter()
                .zip(&v)
                .map(|(p, v)| p + sign * h * v)
                .collect();
            probe.set_parameters(&p);
            loss(&probe, &rest, &pose, &c)
        };
        let fd = (at(1.0) - at(-1.0)) / (2.0 * h);
        let analytic: f64 = grad.iter().zip(&v).map(|(g, v)| g * v).sum();
        assert!(
            (fd - analytic).abs() <= 1e-5 * fd.abs().max(analytic.abs()),
            "directional derivative {analytic:.6e}, finite difference {fd:.6e}"
        );
    }

    #[test]
    fn an_untrained_network_deforms_nothing() {
        let net = DeformationMlp::new(&MlpConfig::default());
        let (rest, pose) = inputs(5, 1);
        let out = net.forward(&rest, &pose).outputs;
        assert!((0..5).all(|i| (0..OUTPUTS).all(|j| out[(i, j)] == 0.0)));
    }

    #[test]
    fn adam_fits_a_pose_dependent_offset() {
        // Δμ = 0.02 · pose[0] along x for every Gaussian: the network must read ΔΘ.
        let cfg = MlpConfig {
            learning_rate: 3e-3,
            ..MlpConfig::default()
        };
        let mut net = DeformationMlp::new(&cfg);
        let (rest, _) = inputs(64, 2);
        let poses: Vec<Vec<f64>> = (0..4).map(|s| inputs(1, 10 + s).1).collect();
        let error = |net: &DeformationMlp| -> f64 {
            poses
                .iter()
                .map(|p| {
                    let out = net.forward(&rest, p).outputs;
                    (0..rest.len())
                        .map(|i| (out[(i, 0)] - 0.02 * p[0]).powi(2))
                        .sum::<f64>()
                })
                .sum()
        };
        let before = error(&net);
        for it in 0..400 {
            let p = &poses[it % poses.len()];
            let act = net.forward(&rest, p);
            let d = Mat::from_fn(rest.len(), OUTPUTS, |i, j| {
                if j == 0 {
                    2.0 * (act.outputs[(i, 0)] - 0.02 * p[0])
                } else {
                    2.0 * act.outputs[(i, j)]
                }
            });
            let g = net.backward(&act, d.as_ref());
            net.apply(&g, cfg.learning_rate);
        }
        let after = error(&net);
        assert!(after < 0.05 * before, "error {before:.3e} → {after:.3e}");
    }
}
