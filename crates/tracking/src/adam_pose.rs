//! The paper's way to localise (§VI-A): Adam on the camera pose through the renderer's pose
//! gradient of λ_P·L_P + λ_D·L_D (eq. 13). Kept to measure it against the Gauss–Newton
//! alignment (see `docs/tracking.md`); the pipeline uses whichever config selects.

use splat_core::loss::{AppearanceWeights, appearance};
use splat_core::optim::{AdamConfig, AdamState};
use splat_core::{Camera, Frame, GaussianCloud, Pose, Rasterizer, RenderOptions, Twist};

/// Adam pose-optimisation options.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdamPoseConfig {
    /// Iterations per frame.
    pub iterations: usize,
    /// Step size of the translation (m) and rotation (rad) components.
    pub lr_translation: f32,
    /// See `lr_translation`.
    pub lr_rotation: f32,
    /// λ_P, λ_D and the L1 weight inside L_P (`weights`).
    pub weights: AppearanceWeights,
}

impl Default for AdamPoseConfig {
    fn default() -> Self {
        Self {
            iterations: 100,
            lr_translation: 1e-3,
            lr_rotation: 1e-3,
            weights: AppearanceWeights::default(),
        }
    }
}

/// Optimises `world_from_camera` of `frame` from `init` with Adam; returns the pose and the
/// final loss.
///
/// # Errors
/// A render error.
pub fn adam_localize(
    raster: &mut dyn Rasterizer,
    cloud: &GaussianCloud,
    frame: &Frame,
    init: Pose,
    cfg: &AdamPoseConfig,
) -> splat_core::Result<(Pose, f64)> {
    let mut camera_from_world = init.inverse();
    // Separate moments per part: Adam normalises each component, so only separate states
    // give translation and rotation their own step sizes.
    let (mut st_t, mut st_r) = (AdamState::default(), AdamState::default());
    let adam = AdamConfig {
        eps: 1e-8,
        ..AdamConfig::default()
    };
    let mut loss = f64::NAN;
    for _ in 0..cfg.iterations {
        let cam = Camera {
            intrinsics: frame.intrinsics,
            camera_from_world,
        };
        let out = raster.render(cloud, &cam, &RenderOptions::default())?;
        let l = appearance(
            &out.color,
            &out.depth,
            &frame.rgb,
            &frame.depth,
            cfg.weights,
            None,
        )?;
        loss = l.value;
        let g = raster.backward(&out, cloud, &l.grads())?;
        // Adam on a twist that is reset to zero after every step: the gradient is exact for
        // the left perturbation at the current pose, and the moments carry over.
        let grad = g.pose.to_array().map(|v| v as f32);
        let (mut rho, mut phi) = ([0.0f32; 3], [0.0f32; 3]);
        st_t.step(&mut rho, &grad[..3], cfg.lr_translation, &adam);
        st_r.step(&mut phi, &grad[3..], cfg.lr_rotation, &adam);
        let xi = [rho[0], rho[1], rho[2], phi[0], phi[1], phi[2]].map(f64::from);
        camera_from_world = camera_from_world.perturbed(Twist::from_array(xi));
    }
    Ok((camera_from_world.inverse(), loss))
}
