//! Static-background mapping for pgslam: local maps, new-observation densification and
//! multi-view optimisation (§V-A).
//!
//! # Concepts
//! - **Local map** ([`LocalMap`]): keyframes and the Gaussians they observed, in the world
//!   frame. A new local map starts when the camera has moved far from the current map's first
//!   keyframe ([`LocalMap::needs_new_map`]).
//! - **New observation mask** ([`LocalMap::new_observation_mask`], §V-A2): pixels the map does
//!   not explain yet (rendered alpha low, or the observed surface clearly in front of the
//!   rendered one); Gaussians are added there.
//! - **Multi-view optimisation** (eq. 11): the local map is optimised over its keyframes with
//!   λ_P·L_P + λ_D·L_D through splat-core's renderer, with pruning and a scale regulariser.
//!
//! ```text
//! keyframe + pose ─ new_observation_mask ─ add Gaussians ─ optimise over keyframes (eq. 11) ─ prune
//! ```
//!
//! - **Neighbouring local maps** (§V-B, eq. 12): [`align_neighbours`] refines the correction
//!   ΔT_{n,n+1} by point-to-plane ICP on centres alternating with appearance.
//! - **Loop closure** ([`detect_loop`]): a finished map overlapping an older, non-neighbouring
//!   map is aligned to it the same way, and the correction is spread over the maps in between
//!   by a pose graph on their anchors ([`distribute`]).

mod align;
mod loop_closure;

pub use align::{MapAlignConfig, align_neighbours, delta_gradient, transform_cloud};
pub use loop_closure::{LoopClosure, LoopClosureConfig, detect_loop, distribute, fit, overlap};

use glam::{Quat, Vec2, Vec3};
use splat_core::loss::{AppearanceWeights, appearance};
use splat_core::optim::{GaussianAdam, GroupRates};
use splat_core::{
    Camera, Frame, GaussianCloud, GaussianInit, Mask, Pose, Rasterizer, RenderOptions, Result,
};

/// Mapping options (TOML section `[mapping]`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MappingConfig {
    /// Back-project every `stride`-th pixel (x and y) when initialising or densifying.
    pub stride: u32,
    /// New-observation mask: rendered alpha below this.
    pub new_observation_alpha: f32,
    /// New-observation mask: observed depth in front of the rendered depth by more than this
    /// fraction of the depth.
    pub new_observation_depth_ratio: f32,
    /// Optimisation iterations after each keyframe.
    pub iterations: usize,
    /// Keyframes of the local map optimised together (the latest ones).
    pub window: usize,
    /// Weight of L_P (paper λ_P).
    pub lambda_p: f32,
    /// Weight of L_D (paper λ_D).
    pub lambda_d: f32,
    /// λ of L_P = λ·L1 + (1 − λ)(1 − SSIM).
    pub lambda_l1: f32,
    /// Learning rates: centres, log-scales, rotations, opacity logits, colour.
    pub lr_means: f32,
    /// See `lr_means`.
    pub lr_log_scales: f32,
    /// See `lr_means`.
    pub lr_rotations: f32,
    /// See `lr_means`.
    pub lr_opacity: f32,
    /// See `lr_means`.
    pub lr_color: f32,
    /// Gaussians with opacity below this are pruned.
    pub prune_opacity: f32,
    /// Scale regulariser: log-scales above ln(this, metres) are pulled back, and Gaussians
    /// larger than 4× this are pruned.
    pub max_scale_m: f32,
    /// Weight of the scale regulariser.
    pub scale_weight: f32,
    /// Start new local maps at all. Off by default: on fr1_rpy head (240 frames, half
    /// resolution) splitting at 0.5 m / 50° measured 3.32 cm ATE without and 3.21–3.31 cm
    /// with the eq. 12 alignment, against 3.04 cm for one map. Splits (and with them loop
    /// closure) pay off on long sequences, where one map grows without bound.
    pub split_local_maps: bool,
    /// A new local map starts beyond this distance from the map's first keyframe (m).
    pub new_map_translation_m: f64,
    /// … or beyond this rotation (degrees); Gaussian-SLAM uses 0.5 m / 50°.
    pub new_map_rotation_deg: f64,
    /// Alignment of a finished local map to its predecessor (eq. 12), also used to align
    /// a loop.
    pub align: MapAlignConfig,
    /// Loop closure between non-consecutive local maps.
    pub loop_closure: LoopClosureConfig,
}

impl Default for MappingConfig {
    fn default() -> Self {
        Self {
            stride: 4,
            new_observation_alpha: 0.5,
            new_observation_depth_ratio: 0.1,
            iterations: 10,
            window: 4,
            lambda_p: 0.6,
            lambda_d: 0.4,
            lambda_l1: 0.8,
            lr_means: 2e-4,
            lr_log_scales: 5e-3,
            lr_rotations: 1e-3,
            lr_opacity: 5e-2,
            lr_color: 5e-3,
            prune_opacity: 0.02,
            max_scale_m: 0.1,
            scale_weight: 0.01,
            split_local_maps: false,
            new_map_translation_m: 0.5,
            new_map_rotation_deg: 50.0,
            align: MapAlignConfig::default(),
            loop_closure: LoopClosureConfig::default(),
        }
    }
}

impl MappingConfig {
    fn weights(&self) -> AppearanceWeights {
        AppearanceWeights {
            lambda_p: self.lambda_p,
            lambda_d: self.lambda_d,
            lambda_l1: self.lambda_l1,
        }
    }

    fn rates(&self) -> GroupRates {
        GroupRates {
            means: Some(self.lr_means),
            log_scales: Some(self.lr_log_scales),
            rotations: Some(self.lr_rotations),
            opacity_logits: Some(self.lr_opacity),
            sh_dc: Some(self.lr_color),
        }
    }
}

/// A keyframe: the frame and its pose (`world_from_camera`).
#[derive(Clone, Debug)]
pub struct Keyframe {
    /// `world_from_camera`.
    pub pose: Pose,
    /// The observation.
    pub frame: Frame,
}

/// One local map (§V-A).
#[derive(Clone, Debug)]
pub struct LocalMap {
    /// Map index, written to the Gaussians' `local_map_ids`.
    pub id: u32,
    /// Keyframes, oldest first.
    pub keyframes: Vec<Keyframe>,
    /// Gaussians in the world frame.
    pub cloud: GaussianCloud,
    adam: GaussianAdam,
    step: usize,
}

impl LocalMap {
    /// A local map initialised from the back-projected, subsampled first keyframe (§V-A1).
    pub fn new(id: u32, frame: Frame, pose: Pose, cfg: &MappingConfig) -> Self {
        let mut map = Self {
            id,
            keyframes: Vec::new(),
            cloud: GaussianCloud::new(),
            adam: GaussianAdam::new(cfg.rates()),
            step: 0,
        };
        let all = Mask::new(frame.intrinsics.width, frame.intrinsics.height, true);
        map.add_gaussians(&frame, &pose, &all, cfg);
        map.keyframes.push(Keyframe { pose, frame });
        map
    }

    /// Whether `pose` is far enough from the map's first keyframe to start a new local map
    /// (always false unless [`MappingConfig::split_local_maps`]).
    pub fn needs_new_map(&self, pose: &Pose, cfg: &MappingConfig) -> bool {
        if !cfg.split_local_maps {
            return false;
        }
        let first = self.keyframes[0].pose;
        let rel = first.inverse() * *pose;
        rel.translation.length() > cfg.new_map_translation_m
            || rel.angle_rad().to_degrees() > cfg.new_map_rotation_deg
    }

    /// Pixels the map does not explain yet (§V-A2).
    ///
    /// # Errors
    /// A render error.
    pub fn new_observation_mask(
        &self,
        raster: &mut dyn Rasterizer,
        frame: &Frame,
        pose: &Pose,
        cfg: &MappingConfig,
    ) -> Result<Mask> {
        let out = raster.render(
            &self.cloud,
            &Camera::from_world_pose(frame.intrinsics, *pose),
            &RenderOptions::default(),
        )?;
        let rendered = out.normalized_depth(0.5);
        let (w, h) = (frame.intrinsics.width, frame.intrinsics.height);
        let data = (0..(w * h) as usize)
            .map(|i| {
                let d = frame.depth.as_slice()[i];
                let alpha = out.alpha.as_slice()[i];
                let r = rendered.as_slice()[i];
                d > 0.0
                    && (alpha < cfg.new_observation_alpha
                        || (r > 0.0 && d < r * (1.0 - cfg.new_observation_depth_ratio)))
            })
            .collect();
        Ok(splat_core::Image::from_vec(w, h, data).expect("frame-sized"))
    }

    /// Adds one Gaussian per `stride`-th masked pixel with valid depth, sized to its pixel
    /// footprint and coloured by the observation.
    pub fn add_gaussians(
        &mut self,
        frame: &Frame,
        pose: &Pose,
        mask: &Mask,
        cfg: &MappingConfig,
    ) -> usize {
        let k = frame.intrinsics;
        let before = self.cloud.len();
        for y in (0..k.height).step_by(cfg.stride as usize) {
            for x in (0..k.width).step_by(cfg.stride as usize) {
                let d = *frame.depth.get(x, y);
                if !(d > 0.0) || !*mask.get(x, y) {
                    continue;
                }
                let p =
                    pose.transform_point(k.unproject(Vec2::new(x as f32, y as f32), d).as_dvec3());
                let sigma = d / k.fx * cfg.stride as f32 * 0.5;
                let c = frame.rgb.get(x, y);
                self.cloud.push(GaussianInit {
                    mean: p.as_vec3(),
                    scale: Vec3::splat(sigma),
                    rotation: Quat::IDENTITY,
                    opacity: 0.9,
                    color: Vec3::from_array(*c),
                });
                let i = self.cloud.len() - 1;
                self.cloud.local_map_ids[i] = self.id;
            }
        }
        self.cloud.len() - before
    }

    /// Adds a keyframe: densifies its new-observation mask, then optimises.
    ///
    /// # Errors
    /// A render error.
    pub fn add_keyframe(
        &mut self,
        raster: &mut dyn Rasterizer,
        frame: Frame,
        pose: Pose,
        cfg: &MappingConfig,
    ) -> Result<usize> {
        let mask = self.new_observation_mask(raster, &frame, &pose, cfg)?;
        let added = self.add_gaussians(&frame, &pose, &mask, cfg);
        self.keyframes.push(Keyframe { pose, frame });
        Ok(added)
    }

    /// Multi-view optimisation over the latest `window` keyframes (eq. 11), then pruning.
    /// Returns the mean loss of the last pass over the window.
    ///
    /// # Errors
    /// A render error.
    pub fn optimize(&mut self, raster: &mut dyn Rasterizer, cfg: &MappingConfig) -> Result<f64> {
        let start = self.keyframes.len().saturating_sub(cfg.window.max(1));
        let n_views = self.keyframes.len() - start;
        let mut last_losses = vec![0.0; n_views];
        for it in 0..cfg.iterations {
            // The newest keyframe every other iteration, the others in turn.
            let v = if it % 2 == 0 {
                n_views - 1
            } else {
                (it / 2) % n_views
            };
            let kf = &self.keyframes[start + v];
            let cam = Camera::from_world_pose(kf.frame.intrinsics, kf.pose);
            let out = raster.render(&self.cloud, &cam, &RenderOptions::default())?;
            let loss = appearance(
                &out.color,
                &out.depth,
                &kf.frame.rgb,
                &kf.frame.depth,
                cfg.weights(),
            )?;
            last_losses[v] = loss.value;
            let mut grads = raster.backward(&out, &self.cloud, &loss.grads())?;
            // Scale regulariser: ½·w·Σ max(0, log s − log s_max)².
            let log_max = cfg.max_scale_m.ln();
            for (g, s) in grads.log_scales.iter_mut().zip(&self.cloud.log_scales) {
                *g += cfg.scale_weight * (*s - Vec3::splat(log_max)).max(Vec3::ZERO);
            }
            self.adam.step(&mut self.cloud, &grads);
            self.step += 1;
        }
        self.prune(cfg);
        Ok(last_losses.iter().sum::<f64>() / n_views as f64)
    }

    /// Moves the whole map (Gaussians and keyframe poses) by a correction `world' = t · world`.
    pub fn transform(&mut self, t: &Pose) {
        transform_cloud(&mut self.cloud, t);
        for kf in &mut self.keyframes {
            kf.pose = *t * kf.pose;
        }
    }

    /// Removes nearly transparent and oversized Gaussians.
    pub fn prune(&mut self, cfg: &MappingConfig) {
        let min_logit = splat_core::gaussians::logit(cfg.prune_opacity);
        let max_log = (4.0 * cfg.max_scale_m).ln();
        let keep: Vec<bool> = self
            .cloud
            .opacity_logits
            .iter()
            .zip(&self.cloud.log_scales)
            .map(|(&o, s)| o > min_logit && s.max_element() < max_log)
            .collect();
        if keep.iter().all(|k| *k) {
            return;
        }
        self.cloud.retain(&keep);
        self.adam.retain(&keep);
    }
}
