//! One local map (§V-A): keyframes and the Gaussians they observed, optimised over a window of
//! keyframes (eq. 11).

use glam::Vec3;
use splat_core::loss::appearance;
use splat_core::optim::GaussianAdam;
use splat_core::{Camera, Frame, GaussianCloud, Mask, Pose, Rasterizer, RenderOptions, Result};

use crate::{MappingConfig, Observation, densify, transform_cloud};

/// A keyframe: the frame, its static pixels and its pose (`world_from_camera`).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Keyframe {
    /// `world_from_camera`.
    pub pose: Pose,
    /// The observation (depth zeroed on dynamic pixels).
    pub frame: Frame,
    /// Static pixels; `None`: all.
    pub static_mask: Option<Mask>,
    /// Pixels where the camera sees past what the map may hold there, so the map must be
    /// transparent ([`MappingConfig::free_space_weight`]). A map trained only on its own
    /// pixels is otherwise free to spread Gaussians over what lies around it. `None` for the
    /// background, whose every observed surface is its own.
    #[serde(default)]
    pub free_space: Option<Mask>,
}

impl Keyframe {
    fn new(pose: Pose, observation: Observation) -> Self {
        Self {
            pose,
            frame: observation.frame,
            static_mask: observation.static_mask,
            free_space: None,
        }
    }
}

/// One local map (§V-A).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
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
    pub fn new(
        id: u32,
        observation: impl Into<Observation>,
        pose: Pose,
        cfg: &MappingConfig,
    ) -> Self {
        let observation = observation.into();
        let mut map = Self {
            id,
            keyframes: Vec::new(),
            cloud: GaussianCloud::new(),
            adam: GaussianAdam::new(cfg.rates),
            step: 0,
        };
        let k = observation.frame.intrinsics;
        let all = Mask::new(k.width, k.height, true);
        map.add_gaussians(&observation.frame, &pose, &all, cfg);
        map.keyframes.push(Keyframe::new(pose, observation));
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

    /// Pixels the map does not explain yet (§V-A2, [`densify::new_observation_mask`]).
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
        densify::new_observation_mask(raster, &self.cloud, frame, pose, &cfg.densify)
    }

    /// Adds one Gaussian per `stride`-th masked pixel with valid depth
    /// ([`densify::add_gaussians`]).
    pub fn add_gaussians(
        &mut self,
        frame: &Frame,
        pose: &Pose,
        mask: &Mask,
        cfg: &MappingConfig,
    ) -> usize {
        densify::add_gaussians(&mut self.cloud, frame, pose, mask, self.id, &cfg.densify)
    }

    /// Adds a keyframe: densifies its new-observation mask, then optimises.
    ///
    /// # Errors
    /// A render error.
    pub fn add_keyframe(
        &mut self,
        raster: &mut dyn Rasterizer,
        observation: impl Into<Observation>,
        pose: Pose,
        cfg: &MappingConfig,
    ) -> Result<usize> {
        let observation = observation.into();
        let frame = &observation.frame;
        let mask = self.new_observation_mask(raster, frame, &pose, cfg)?;
        let added = self.add_gaussians(frame, &pose, &mask, cfg);
        self.keyframes.push(Keyframe::new(pose, observation));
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
                cfg.weights,
                kf.static_mask.as_ref(),
            )?;
            let free = kf
                .free_space
                .as_ref()
                .map(|free| free_space_term(&out.alpha, free, cfg.free_space_weight))
                .transpose()?
                .flatten();
            last_losses[v] = loss.value + free.as_ref().map_or(0.0, |(value, _)| *value);
            let image_grads = splat_core::ImageGrads {
                alpha: free.as_ref().map(|(_, g)| g),
                ..loss.grads()
            };
            let mut grads = raster.backward(&out, &self.cloud, &image_grads)?;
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

    /// Removes the Gaussians `ghost` marks, with their optimiser state; returns how many.
    pub fn remove(&mut self, ghost: &[bool]) -> usize {
        let keep: Vec<bool> = ghost.iter().map(|g| !g).collect();
        let removed = keep.iter().filter(|k| !**k).count();
        if removed > 0 {
            self.cloud.retain(&keep);
            self.adam.retain(&keep);
        }
        removed
    }

    /// Removes nearly transparent and oversized Gaussians ([`densify::prune`]).
    pub fn prune(&mut self, cfg: &MappingConfig) {
        densify::prune(&mut self.cloud, &mut self.adam, &cfg.densify);
    }
}

/// `weight` × the mean rendered `alpha` over the `free` pixels, and its gradient in the
/// alpha image; `None` without free pixels or weight.
///
/// # Errors
/// [`splat_core::Error::SizeMismatch`] when the mask is not the render's size.
fn free_space_term(
    alpha: &splat_core::Image<f32>,
    free: &Mask,
    weight: f32,
) -> Result<Option<(f64, splat_core::Image<f32>)>> {
    if free.size() != alpha.size() {
        return Err(splat_core::Error::SizeMismatch {
            what: "keyframe free-space mask".into(),
            expected: format!("{:?}", alpha.size()),
            got: format!("{:?}", free.size()),
        });
    }
    let n = free.as_slice().iter().filter(|f| **f).count();
    if n == 0 || weight <= 0.0 {
        return Ok(None);
    }
    let g = weight / n as f32;
    let (w, h) = alpha.size();
    let grad = free
        .as_slice()
        .iter()
        .map(|&f| if f { g } else { 0.0 })
        .collect();
    let value = alpha
        .as_slice()
        .iter()
        .zip(free.as_slice())
        .filter(|(_, f)| **f)
        .map(|(a, _)| f64::from(*a))
        .sum::<f64>()
        * f64::from(g);
    Ok(Some((value, splat_core::Image::from_vec(w, h, grad)?)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use splat_core::Image;

    #[test]
    fn the_free_space_term_is_the_weighted_mean_alpha_of_its_pixels() {
        let alpha = Image::from_vec(2, 2, vec![0.2, 0.8, 0.5, 1.0]).unwrap();
        let free = Image::from_vec(2, 2, vec![true, true, false, false]).unwrap();
        let (value, grad) = free_space_term(&alpha, &free, 2.0).unwrap().unwrap();
        assert!((value - 2.0 * 0.5).abs() < 1e-6, "{value}");
        assert_eq!(grad.as_slice(), &[1.0, 1.0, 0.0, 0.0]);
        let none = Image::new(2, 2, false);
        assert!(free_space_term(&alpha, &none, 2.0).unwrap().is_none());
        assert!(free_space_term(&alpha, &free, 0.0).unwrap().is_none());
        let wrong = Image::new(3, 2, true);
        assert!(matches!(
            free_space_term(&alpha, &wrong, 2.0),
            Err(splat_core::Error::SizeMismatch { .. })
        ));
    }
}
