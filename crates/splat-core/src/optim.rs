//! Adam (Kingma & Ba) with one learning rate per parameter group and per-group freezing, as
//! the paper's mapping stages need (e.g. frozen centres and rotations).

use glam::{Quat, Vec3, Vec4};

use crate::{GaussianCloud, Gradients};

/// Adam's moment decay rates and ε.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct AdamConfig {
    /// First-moment decay.
    pub beta1: f32,
    /// Second-moment decay.
    pub beta2: f32,
    /// Denominator guard; 3DGS uses 10⁻¹⁵.
    pub eps: f32,
}

impl Default for AdamConfig {
    fn default() -> Self {
        Self {
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-15,
        }
    }
}

/// A value Adam updates component by component.
pub trait Components {
    /// Number of scalar components.
    const DIM: usize;
    /// Component `d`.
    fn get(&self, d: usize) -> f32;
    /// Sets component `d`.
    fn set(&mut self, d: usize, v: f32);
}

impl Components for f32 {
    const DIM: usize = 1;
    fn get(&self, _: usize) -> f32 {
        *self
    }
    fn set(&mut self, _: usize, v: f32) {
        *self = v;
    }
}

impl Components for Vec3 {
    const DIM: usize = 3;
    fn get(&self, d: usize) -> f32 {
        self[d]
    }
    fn set(&mut self, d: usize, v: f32) {
        self[d] = v;
    }
}

impl Components for Vec4 {
    const DIM: usize = 4;
    fn get(&self, d: usize) -> f32 {
        self[d]
    }
    fn set(&mut self, d: usize, v: f32) {
        self[d] = v;
    }
}

impl Components for Quat {
    const DIM: usize = 4;
    fn get(&self, d: usize) -> f32 {
        self.to_array()[d]
    }
    fn set(&mut self, d: usize, v: f32) {
        let mut a = self.to_array();
        a[d] = v;
        *self = Quat::from_array(a);
    }
}

/// Adam moments of one parameter array.
#[derive(Clone, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct AdamState {
    m: Vec<f32>,
    v: Vec<f32>,
    step: u32,
}

impl AdamState {
    /// One Adam step on `params` with gradients `grads` (same length) and learning rate `lr`.
    /// Moments grow with zeros if `params` got longer since the last step.
    ///
    /// # Panics
    /// If the slices differ in length or the value types in component count.
    pub fn step<P: Components, G: Components>(
        &mut self,
        params: &mut [P],
        grads: &[G],
        lr: f32,
        cfg: &AdamConfig,
    ) {
        assert_eq!(
            params.len(),
            grads.len(),
            "Adam: parameter and gradient lengths differ"
        );
        assert_eq!(P::DIM, G::DIM, "Adam: parameter and gradient shapes differ");
        let n = params.len() * P::DIM;
        self.m.resize(n, 0.0);
        self.v.resize(n, 0.0);
        self.step += 1;
        let bc1 = 1.0 - cfg.beta1.powi(self.step as i32);
        let bc2 = 1.0 - cfg.beta2.powi(self.step as i32);
        for (i, (p, g)) in params.iter_mut().zip(grads).enumerate() {
            for d in 0..P::DIM {
                let k = i * P::DIM + d;
                let gk = g.get(d);
                self.m[k] = cfg.beta1 * self.m[k] + (1.0 - cfg.beta1) * gk;
                self.v[k] = cfg.beta2 * self.v[k] + (1.0 - cfg.beta2) * gk * gk;
                let m_hat = self.m[k] / bc1;
                let v_hat = self.v[k] / bc2;
                p.set(d, p.get(d) - lr * m_hat / (v_hat.sqrt() + cfg.eps));
            }
        }
    }

    /// Keeps the moments of the entries whose `keep` flag is true (after pruning).
    pub fn retain(&mut self, keep: &[bool], dim: usize) {
        let filter = |v: &mut Vec<f32>| {
            if v.is_empty() {
                return;
            }
            *v = v
                .chunks_exact(dim)
                .zip(keep)
                .filter(|(_, k)| **k)
                .flat_map(|(c, _)| c.iter().copied())
                .collect();
        };
        filter(&mut self.m);
        filter(&mut self.v);
    }
}

/// The Gaussian parameter groups.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Group {
    /// Centres.
    Means,
    /// Log-scales.
    LogScales,
    /// Rotation quaternions.
    Rotations,
    /// Opacity logits.
    OpacityLogits,
    /// Degree-0 colour.
    ShDc,
}

/// Learning rate per group; `None` freezes the group (in a config file, leave the key out to
/// keep the default rate, or set it to 0 to freeze the group).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default)
)]
pub struct GroupRates {
    /// Centres, metres per step.
    pub means: Option<f32>,
    /// Log-scales.
    pub log_scales: Option<f32>,
    /// Quaternions.
    pub rotations: Option<f32>,
    /// Opacity logits.
    pub opacity_logits: Option<f32>,
    /// Degree-0 colour.
    pub sh_dc: Option<f32>,
}

impl Default for GroupRates {
    /// 3DGS's rates, with the centre rate for scenes of a few metres.
    fn default() -> Self {
        Self {
            means: Some(1.6e-4),
            log_scales: Some(5e-3),
            rotations: Some(1e-3),
            opacity_logits: Some(5e-2),
            sh_dc: Some(2.5e-3),
        }
    }
}

impl GroupRates {
    /// The same rates with `group` frozen.
    pub fn freeze(mut self, group: Group) -> Self {
        *self.rate_mut(group) = None;
        self
    }

    fn rate_mut(&mut self, group: Group) -> &mut Option<f32> {
        match group {
            Group::Means => &mut self.means,
            Group::LogScales => &mut self.log_scales,
            Group::Rotations => &mut self.rotations,
            Group::OpacityLogits => &mut self.opacity_logits,
            Group::ShDc => &mut self.sh_dc,
        }
    }
}

/// Adam over a [`GaussianCloud`], one [`AdamState`] per group.
#[derive(Clone, Debug, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GaussianAdam {
    /// Moment decay and ε.
    pub config: AdamConfig,
    /// Learning rates (and frozen groups).
    pub rates: GroupRates,
    means: AdamState,
    log_scales: AdamState,
    rotations: AdamState,
    opacity_logits: AdamState,
    sh_dc: AdamState,
}

impl GaussianAdam {
    /// A fresh optimiser.
    pub fn new(rates: GroupRates) -> Self {
        Self {
            rates,
            ..Self::default()
        }
    }

    /// One step on every group that is not frozen.
    ///
    /// # Panics
    /// If `grads` was not computed for a cloud of this size.
    pub fn step(&mut self, cloud: &mut GaussianCloud, grads: &Gradients) {
        let cfg = self.config;
        let r = self.rates;
        if let Some(lr) = r.means {
            self.means.step(&mut cloud.means, &grads.means, lr, &cfg);
        }
        if let Some(lr) = r.log_scales {
            self.log_scales
                .step(&mut cloud.log_scales, &grads.log_scales, lr, &cfg);
        }
        if let Some(lr) = r.rotations {
            self.rotations
                .step(&mut cloud.rotations, &grads.rotations, lr, &cfg);
        }
        if let Some(lr) = r.opacity_logits {
            self.opacity_logits
                .step(&mut cloud.opacity_logits, &grads.opacity_logits, lr, &cfg);
        }
        if let Some(lr) = r.sh_dc {
            self.sh_dc.step(&mut cloud.sh_dc, &grads.sh_dc, lr, &cfg);
        }
    }

    /// Drops the moments of pruned Gaussians (call with the mask given to
    /// [`GaussianCloud::retain`]). Appended Gaussians get zero moments automatically.
    pub fn retain(&mut self, keep: &[bool]) {
        self.means.retain(keep, 3);
        self.log_scales.retain(keep, 3);
        self.rotations.retain(keep, 4);
        self.opacity_logits.retain(keep, 1);
        self.sh_dc.retain(keep, 3);
    }
}

/// Per-Gaussian accumulators for densification decisions (3DGS): the screen-space gradient
/// norm summed over the views where a Gaussian was visible, and the number of those views.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DensifyStats {
    /// Σ |dL/d projected centre| over visible views, pixels.
    pub grad_sum: Vec<f32>,
    /// Views in which the Gaussian was visible.
    pub views: Vec<u32>,
}

impl DensifyStats {
    /// Adds one view's gradients; grows with zeros if the cloud grew.
    pub fn accumulate(&mut self, grads: &Gradients) {
        let n = grads.mean2d_norm.len();
        if self.grad_sum.len() < n {
            self.grad_sum.resize(n, 0.0);
            self.views.resize(n, 0);
        }
        for (i, (&g, &v)) in grads.mean2d_norm.iter().zip(&grads.visible).enumerate() {
            if v {
                self.grad_sum[i] += g;
                self.views[i] += 1;
            }
        }
    }

    /// Mean screen-space gradient norm per Gaussian (0 where never visible).
    pub fn mean_grad(&self) -> Vec<f32> {
        self.grad_sum
            .iter()
            .zip(&self.views)
            .map(|(&g, &v)| if v > 0 { g / v as f32 } else { 0.0 })
            .collect()
    }

    /// Keeps the entries of surviving Gaussians (after pruning).
    pub fn retain(&mut self, keep: &[bool]) {
        let mut k = keep.iter();
        self.grad_sum.retain(|_| *k.next().unwrap_or(&false));
        let mut k = keep.iter();
        self.views.retain(|_| *k.next().unwrap_or(&false));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adam_minimises_a_quadratic() {
        let mut x = vec![Vec3::new(3.0, -2.0, 1.0)];
        let mut st = AdamState::default();
        let cfg = AdamConfig::default();
        for _ in 0..2000 {
            let g = vec![2.0 * x[0]];
            st.step(&mut x, &g, 0.01, &cfg);
        }
        assert!(x[0].length() < 1e-2, "{:?}", x[0]);
    }

    #[test]
    fn first_step_moves_each_component_by_the_learning_rate() {
        // With bias correction, step 1 is lr · g/|g|.
        let mut x = vec![1.0f32, 1.0];
        let mut st = AdamState::default();
        st.step(&mut x, &[4.0f32, -0.5], 0.1, &AdamConfig::default());
        assert!(
            (x[0] - 0.9).abs() < 1e-6 && (x[1] - 1.1).abs() < 1e-6,
            "{x:?}"
        );
    }

    #[test]
    fn densify_stats_average_over_visible_views() {
        let mut st = DensifyStats::default();
        let view = |n: Vec<f32>, v: Vec<bool>| Gradients {
            mean2d_norm: n,
            visible: v,
            ..Gradients::default()
        };
        st.accumulate(&view(vec![1.0, 4.0], vec![true, true]));
        st.accumulate(&view(vec![3.0, 9.0], vec![true, false]));
        assert_eq!(st.mean_grad(), vec![2.0, 4.0]);
        st.retain(&[false, true]);
        assert_eq!(st.views, vec![1]);
    }

    #[test]
    fn frozen_groups_do_not_move() {
        let mut cloud = GaussianCloud::new();
        cloud.push(crate::GaussianInit {
            mean: Vec3::ONE,
            scale: Vec3::splat(0.1),
            rotation: Quat::IDENTITY,
            opacity: 0.5,
            color: Vec3::splat(0.5),
        });
        let before = cloud.clone();
        let grads = Gradients {
            means: vec![Vec3::ONE],
            log_scales: vec![Vec3::ONE],
            rotations: vec![Vec4::ONE],
            opacity_logits: vec![1.0],
            sh_dc: vec![Vec3::ONE],
            ..Gradients::default()
        };
        let rates = GroupRates::default()
            .freeze(Group::Means)
            .freeze(Group::Rotations);
        let mut adam = GaussianAdam::new(rates);
        adam.step(&mut cloud, &grads);
        assert_eq!(cloud.means, before.means);
        assert_eq!(cloud.rotations, before.rotations);
        assert_ne!(cloud.log_scales, before.log_scales);
        assert_ne!(cloud.opacity_logits, before.opacity_logits);
    }
}
