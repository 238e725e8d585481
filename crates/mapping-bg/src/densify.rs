//! The densification policy, apart from any one map (as gsplat keeps its strategy apart from
//! its renderer): where a view adds Gaussians (the new-observation mask of §V-A2, back-projected
//! on a pixel grid) and which Gaussians are pruned. Local maps use it here; the foreground maps
//! (humans, items) reuse it on their own clouds.

use glam::{Quat, Vec2, Vec3};
use splat_core::optim::GaussianAdam;
use splat_core::{
    Camera, Frame, GaussianCloud, GaussianInit, Mask, Pose, Rasterizer, RenderOptions, Result,
};

/// Densification and pruning options (TOML section `[mapping.densify]`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct DensifyConfig {
    /// Back-project every `stride`-th pixel (x and y) when initialising or densifying.
    pub stride: u32,
    /// New-observation mask: rendered alpha below this.
    pub new_observation_alpha: f32,
    /// New-observation mask: observed depth in front of the rendered depth by more than this
    /// fraction of the depth.
    pub new_observation_depth_ratio: f32,
    /// Gaussians with opacity below this are pruned.
    pub prune_opacity: f32,
    /// Gaussians whose largest scale exceeds this (m) are pruned.
    pub prune_scale_m: f32,
}

impl Default for DensifyConfig {
    fn default() -> Self {
        Self {
            stride: 4,
            new_observation_alpha: 0.5,
            new_observation_depth_ratio: 0.1,
            prune_opacity: 0.02,
            // 4× the scale regulariser's 0.1 m: the regulariser pulls back, pruning removes.
            prune_scale_m: 0.4,
        }
    }
}

/// Pixels `cloud` does not explain yet in `frame` seen from `pose` (§V-A2): observed depth
/// where the rendered alpha is low, or where the observed surface lies clearly in front of the
/// rendered one.
///
/// # Errors
/// A render error.
pub fn new_observation_mask(
    raster: &mut dyn Rasterizer,
    cloud: &GaussianCloud,
    frame: &Frame,
    pose: &Pose,
    cfg: &DensifyConfig,
) -> Result<Mask> {
    let out = raster.render(
        cloud,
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

/// Adds to `cloud` one Gaussian per `stride`-th masked pixel with valid depth, sized to its
/// pixel footprint, coloured by the observation and tagged with `map_id`; returns how many.
pub fn add_gaussians(
    cloud: &mut GaussianCloud,
    frame: &Frame,
    pose: &Pose,
    mask: &Mask,
    map_id: u32,
    cfg: &DensifyConfig,
) -> usize {
    let k = frame.intrinsics;
    let before = cloud.len();
    for y in (0..k.height).step_by(cfg.stride as usize) {
        for x in (0..k.width).step_by(cfg.stride as usize) {
            let d = *frame.depth.get(x, y);
            if !(d > 0.0) || !*mask.get(x, y) {
                continue;
            }
            let p = pose.transform_point(k.unproject(Vec2::new(x as f32, y as f32), d).as_dvec3());
            let sigma = d / k.fx * cfg.stride as f32 * 0.5;
            let c = frame.rgb.get(x, y);
            cloud.push(GaussianInit {
                mean: p.as_vec3(),
                scale: Vec3::splat(sigma),
                rotation: Quat::IDENTITY,
                opacity: 0.9,
                color: Vec3::from_array(*c),
            });
            let i = cloud.len() - 1;
            cloud.local_map_ids[i] = map_id;
        }
    }
    cloud.len() - before
}

/// Removes nearly transparent and oversized Gaussians from `cloud` and their optimiser state.
pub fn prune(cloud: &mut GaussianCloud, adam: &mut GaussianAdam, cfg: &DensifyConfig) {
    let min_logit = splat_core::gaussians::logit(cfg.prune_opacity);
    let max_log = cfg.prune_scale_m.ln();
    let keep: Vec<bool> = cloud
        .opacity_logits
        .iter()
        .zip(&cloud.log_scales)
        .map(|(&o, s)| o > min_logit && s.max_element() < max_log)
        .collect();
    if keep.iter().all(|k| *k) {
        return;
    }
    cloud.retain(&keep);
    adam.retain(&keep);
}
