//! Camera localisation for pgslam: constant-velocity initialisation and the photometric/depth
//! pose optimisation against the rendered background (§VI, eq. 13).
//!
//! # Concepts
//! - **Model view**: the background Gaussians rendered at the predicted pose (colour, depth
//!   normalised by alpha, alpha); pixels the map does not cover are invalid.
//! - **Stage 1** (eq. 13): the pose from the background alone, the dynamic pixels left out.
//! - **Stage 2** (eq. 14, [`CameraTracker::localize_stage_two`]): the pose again, from stage
//!   1's, against the background and the foreground maps updated at stage 1's pose.
//! - **Flow constraint** (eq. 15–17, [`FlowTerm`]): a further [`ResidualTerm`] of either
//!   stage: the flow of the Gaussians behind each pixel, projected, against the observed
//!   flow.
//!
//! ```text
//! previous poses ─ constant velocity ─▶ predicted pose ─ render map ─▶ model pyramid ─┐
//! frame ─────────────────────────────────────────────────────────────▶ frame pyramid ─┴─ Gauss–Newton/LM ─▶ pose
//! ```
//!
//! The paper optimises the pose with Adam through the renderer's pose gradient; here the
//! rendered view is aligned with analytic Jacobians (Gauss–Newton with LM damping), which
//! converges in a handful of iterations per level (see `docs/tracking.md`).

mod adam_pose;
mod align;
mod exposure;
mod flow_term;
mod objects;
pub mod pyramid;
mod rolling_shutter;

use splat_core::gaussians::NO_TAG;
use splat_core::loss::AppearanceWeights;
use splat_core::{Camera, Contributors, Frame, GaussianCloud, Pose, Rasterizer, RenderOptions};

pub use adam_pose::{AdamPoseConfig, adam_localize};
pub use align::{
    Alignment, LevelPair, NormalEquations, PhotometricDepthTerm, ResidualTerm, SolverConfig, align,
    align_with_objects,
};
pub use exposure::Exposure;
pub use flow_term::{FlowTerm, PreviousView};
pub use objects::ObjectPrior;
pub use rolling_shutter::rectify_rolling_shutter;

/// Tracking options (TOML section `[tracking]`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackingConfig {
    /// Pyramid levels (each halves the resolution).
    pub pyramid_levels: usize,
    /// Solver stopping rules.
    pub solver: SolverConfig,
    /// λ_P weights the photometric residuals and λ_D the depth residuals (`[tracking.weights]`;
    /// the L1 weight inside L_P is for the Adam path only).
    pub weights: AppearanceWeights,
    /// Huber threshold of the photometric residual, luminance.
    pub huber_intensity: f64,
    /// Huber threshold of the depth residual, metres at 1 m.
    pub huber_depth_m: f64,
    /// Model pixels with rendered alpha below this are treated as unmapped.
    pub min_model_alpha: f32,
    /// Whether the observed luminance is first brought to the map's by an affine exposure
    /// transfer ([`Exposure`]): auto-exposure cameras re-expose when a person fills the view.
    pub exposure_compensation: bool,
    /// Tracking fails when fewer robust inliers (|r| ≤ 1.345σ) than this fraction of the
    /// possible residuals remain at the finest level.
    pub min_inlier_ratio: f64,
    /// Whether the optical-flow geometric constraint (eq. 15–17) joins stage 1 (the static
    /// background, eq. 16) and stage 2 (with the foreground's own motion, eq. 17).
    pub flow_constraint: bool,
    /// Its options (`[tracking.flow]`).
    pub flow: FlowConstraintConfig,
    /// Whether stage 2 (eq. 14) realigns the camera from the stage-1 pose once the foreground
    /// maps are updated.
    pub stage_two: bool,
    /// Whether stage 2 uses the foreground (the items and humans rendered with the
    /// background, their pixels no longer left out); off, stage 2 sees the background alone,
    /// the "without foreground" ablation.
    pub foreground: bool,
    /// How far stage 2 may move each foreground object off where its map put it
    /// (`[tracking.foreground_prior]`; σ = 0 holds them fixed).
    pub foreground_prior: ObjectPrior,
    /// Stage 2's pose more than this far (m) from stage 1's is rejected, stage 1's kept.
    /// Stage 2 starts from stage 1's pose, accepted on the background, with foreground maps
    /// fitted at that very pose: a correction larger than stage 1's own error is the
    /// foreground pulling the camera (measured on Bonn `crowd`, docs/tracking.md).
    pub stage_two_max_correction_m: f64,
    /// The same for the rotation (rad).
    pub stage_two_max_correction_rad: f64,
}

/// Options of the optical-flow constraint ([`FlowTerm`]); the caller supplies the observed
/// flow.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlowConstraintConfig {
    /// Weight of the flow residuals against λ_P and λ_D (all residuals are divided by their
    /// noise scale first).
    pub weight: f64,
    /// Noise scale σ of the observed flow, pixels.
    pub sigma_px: f64,
    /// Every `stride`-th pixel in x and y is constrained.
    pub stride: u32,
    /// Gaussians blended per pixel (the renderer's top-K contributors).
    pub top_k: usize,
}

impl Default for FlowConstraintConfig {
    fn default() -> Self {
        Self {
            weight: 0.5,
            sigma_px: 1.0,
            stride: 2,
            top_k: 4,
        }
    }
}

impl Default for TrackingConfig {
    fn default() -> Self {
        Self {
            pyramid_levels: 3,
            solver: SolverConfig::default(),
            weights: AppearanceWeights::default(),
            // Measured choices: docs/tuning.md.
            huber_intensity: 0.02,
            huber_depth_m: 0.005,
            min_model_alpha: 0.7,
            exposure_compensation: true,
            min_inlier_ratio: 0.1,
            flow_constraint: false,
            flow: FlowConstraintConfig::default(),
            stage_two: false,
            foreground: true,
            foreground_prior: ObjectPrior::default(),
            stage_two_max_correction_m: 0.05,
            stage_two_max_correction_rad: 0.035,
        }
    }
}

/// The result of localising one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackResult {
    /// `world_from_camera` of the frame (the prediction when tracking failed).
    pub pose: Pose,
    /// Whether the alignment passed the inlier check (and, in stage 2, stayed within the
    /// correction limits of [`TrackingConfig`]).
    pub ok: bool,
    /// Solver statistics.
    pub alignment: Alignment,
    /// The exposure transfer applied to the frame's luminance (the identity when
    /// compensation is off or found no fit).
    pub exposure: Exposure,
}

/// What became of a stage-2 alignment ([`CameraTracker::localize_stage_two`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StageTwoOutcome {
    /// Passed the inlier check within the correction limits: its pose replaces stage 1's.
    Kept,
    /// Failed the inlier check: stage 1's pose stands.
    FailedInlierCheck,
    /// Moved the camera further from stage 1's pose than `stage_two_max_correction_m` /
    /// `_rad` allow: stage 1's pose stands.
    BeyondCorrectionLimit,
}

/// Constant-velocity pose prediction (as ORB-SLAM2) and stage-1 localisation.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct CameraTracker {
    /// Configuration.
    pub config: TrackingConfig,
    last: Option<Pose>,
    velocity: Option<Pose>,
    /// The pose accepted before `last`, so that stage 2 can amend `last`.
    #[serde(default)]
    before_last: Option<Pose>,
}

impl CameraTracker {
    /// A tracker with no history.
    pub fn new(config: TrackingConfig) -> Self {
        Self {
            config,
            last: None,
            velocity: None,
            before_last: None,
        }
    }

    /// The constant-velocity prediction `T_t · (T_{t−1}⁻¹ T_t)`, or the last pose.
    pub fn predict(&self) -> Option<Pose> {
        let last = self.last?;
        Some(self.velocity.map_or(last, |v| last * v))
    }

    /// The motion model's last step, `T_{t−1}⁻¹ T_t` (`None` before two poses or after a
    /// reset).
    pub fn velocity(&self) -> Option<Pose> {
        self.velocity
    }

    /// Applies a map correction `world' = t · world` to the tracker's state (the velocity is
    /// relative and unaffected).
    pub fn correct(&mut self, t: &Pose) {
        self.last = self.last.map(|p| *t * p);
        self.before_last = self.before_last.map(|p| *t * p);
    }

    /// Forgets the motion model (after a loss: the velocity may be garbage), keeping the pose.
    pub fn reset_motion(&mut self) {
        self.velocity = None;
        self.before_last = None;
    }

    /// Records an accepted pose.
    pub fn accept(&mut self, pose: Pose) {
        if let Some(last) = self.last {
            self.velocity = Some(last.inverse() * pose);
        }
        self.before_last = self.last;
        self.last = Some(pose);
    }

    /// Replaces the last accepted pose (stage 2's refinement of stage 1's), the velocity
    /// recomputed from the pose before it.
    pub fn amend(&mut self, pose: Pose) {
        self.last = Some(pose);
        if let Some(before) = self.before_last {
            self.velocity = Some(before.inverse() * pose);
        }
    }

    /// Stage 2 (eq. 14): realigns `frame` from its stage-1 result `stage_one` against `scene`,
    /// the background with the foreground maps updated at stage 1's pose, with the `extra`
    /// terms (the flow constraint of eq. 16–17); an accepted result amends the last pose, a
    /// failed one leaves the tracker as it was (stage 1's pose stands). A result further from
    /// stage 1's pose than `stage_two_max_correction_m` / `_rad` counts as failed; the
    /// [`StageTwoOutcome`] says which check it failed.
    ///
    /// The frame keeps stage 1's exposure transfer: the exposure belongs to the frame, and
    /// stage 1 fitted it on the background alone, where the map is surest. Refitted against
    /// a view that includes the foreground maps, it follows their appearance errors instead
    /// (on the Bonn `crowd` slice with everything on: 20.9 cm ATE refitted, 10.3 cm kept;
    /// docs/tracking.md).
    ///
    /// The foreground objects are the Gaussians of `scene` tagged `0..K` in `object_ids`
    /// (untagged: background). Each gets a rigid correction as an unknown of the solve, held
    /// at its map's pose by `config.foreground_prior` ([`ObjectPrior`]).
    ///
    /// # Errors
    /// A render error.
    pub fn localize_stage_two(
        &mut self,
        raster: &mut dyn Rasterizer,
        scene: &GaussianCloud,
        frame: &Frame,
        stage_one: &TrackResult,
        extra: &[&dyn ResidualTerm],
    ) -> splat_core::Result<(TrackResult, StageTwoOutcome)> {
        let prior = self.config.foreground_prior;
        let mut result = self.align_from(
            raster,
            scene,
            frame,
            stage_one.pose,
            self.config.weights,
            extra,
            Some((&prior, stage_one.exposure)),
        )?;
        let correction = stage_one.pose.inverse() * result.pose;
        let outcome = if !result.ok {
            StageTwoOutcome::FailedInlierCheck
        } else if correction.translation.length() > self.config.stage_two_max_correction_m
            || correction.angle_rad() > self.config.stage_two_max_correction_rad
        {
            result.ok = false;
            StageTwoOutcome::BeyondCorrectionLimit
        } else {
            self.amend(result.pose);
            StageTwoOutcome::Kept
        };
        Ok((result, outcome))
    }

    /// Localises `frame` against the background `cloud` from the constant-velocity prediction
    /// (or `fallback` for the first frames) and records the result.
    ///
    /// # Errors
    /// A render error (invalid camera or cloud).
    pub fn track(
        &mut self,
        raster: &mut dyn Rasterizer,
        cloud: &GaussianCloud,
        frame: &Frame,
        fallback: Pose,
    ) -> splat_core::Result<TrackResult> {
        self.track_with(raster, cloud, frame, fallback, self.config.weights, &[])
    }

    /// [`Self::track`] with further residual terms beside the photometric/depth one (the
    /// optical-flow constraint, linearised about the model camera at [`Self::predict`]).
    ///
    /// # Errors
    /// A render error.
    pub fn track_with_terms(
        &mut self,
        raster: &mut dyn Rasterizer,
        cloud: &GaussianCloud,
        frame: &Frame,
        fallback: Pose,
        extra: &[&dyn ResidualTerm],
    ) -> splat_core::Result<TrackResult> {
        self.track_with(raster, cloud, frame, fallback, self.config.weights, extra)
    }

    /// [`Self::track`] on depth alone (λ_P = 0), for a frame whose image has no content: its
    /// photometric residuals would pull the pose towards nothing.
    ///
    /// # Errors
    /// A render error.
    pub fn track_depth_only(
        &mut self,
        raster: &mut dyn Rasterizer,
        cloud: &GaussianCloud,
        frame: &Frame,
        fallback: Pose,
    ) -> splat_core::Result<TrackResult> {
        let weights = AppearanceWeights {
            lambda_p: 0.0,
            ..self.config.weights
        };
        self.track_with(raster, cloud, frame, fallback, weights, &[])
    }

    fn track_with(
        &mut self,
        raster: &mut dyn Rasterizer,
        cloud: &GaussianCloud,
        frame: &Frame,
        fallback: Pose,
        weights: AppearanceWeights,
        extra: &[&dyn ResidualTerm],
    ) -> splat_core::Result<TrackResult> {
        let predicted = self.predict().unwrap_or(fallback);
        let result = self.align_from(raster, cloud, frame, predicted, weights, extra, None)?;
        self.accept(result.pose);
        Ok(result)
    }

    /// Relocalisation: aligns `frame` from each of `candidates` (say the last pose and nearby
    /// keyframe poses, after a sensor blackout or a failure) and keeps the alignment with the
    /// highest inlier ratio. An accepted result replaces the tracker's pose and restarts its
    /// motion model (the velocity before a gap says nothing about the motion after it); a
    /// failed one leaves the tracker as it was.
    ///
    /// # Errors
    /// A render error.
    pub fn relocalize(
        &mut self,
        raster: &mut dyn Rasterizer,
        cloud: &GaussianCloud,
        frame: &Frame,
        candidates: &[Pose],
    ) -> splat_core::Result<Option<TrackResult>> {
        let mut best: Option<TrackResult> = None;
        for &start in candidates {
            let r = self.align_from(raster, cloud, frame, start, self.config.weights, &[], None)?;
            if r.ok && best.is_none_or(|b| r.alignment.inlier_ratio > b.alignment.inlier_ratio) {
                best = Some(r);
            }
        }
        if let Some(b) = &best {
            self.reset_motion();
            self.last = Some(b.pose);
        }
        Ok(best)
    }

    /// The alignment from `start`: the pose and whether it passed the inlier check (else
    /// `start`). With `objects`, `cloud`'s tagged Gaussians are foreground objects solved
    /// for under that prior, and the frame takes the exposure transfer given with it (stage
    /// 1's); without, the transfer is fitted here.
    #[allow(clippy::too_many_arguments)]
    fn align_from(
        &self,
        raster: &mut dyn Rasterizer,
        cloud: &GaussianCloud,
        frame: &Frame,
        start: Pose,
        weights: AppearanceWeights,
        extra: &[&dyn ResidualTerm],
        objects: Option<(&ObjectPrior, Exposure)>,
    ) -> splat_core::Result<TrackResult> {
        let cfg = &self.config;
        let levels = cfg.pyramid_levels.max(1);
        let camera = Camera::from_world_pose(frame.intrinsics, start);
        let (objects, given_exposure) = objects.unzip();
        let prior = objects.copied().unwrap_or_default();
        let with_objects = objects.is_some_and(|p| !p.is_fixed());
        let out = raster.render(
            cloud,
            &camera,
            &RenderOptions {
                top_k: usize::from(with_objects),
                ..RenderOptions::default()
            },
        )?;
        let model = model_levels(&out, &camera, cfg.min_model_alpha, levels);
        let luminance = pyramid::luminance(&frame.rgb);
        let exposure = if let Some(given) = given_exposure {
            given
        } else if cfg.exposure_compensation {
            // A transfer that moves no luminance by half the photometric noise scale is not
            // applied: it would only add its own fitting noise where the exposure held.
            Exposure::fit(
                &luminance,
                &frame.depth,
                &model[0].intensity,
                &model[0].depth,
            )
            .filter(|e| f64::from(e.largest_change()) > 0.5 * cfg.huber_intensity)
            .unwrap_or_default()
        } else {
            Exposure::IDENTITY
        };
        let observed = pyramid::build(
            exposure.apply(&luminance),
            frame.depth.clone(),
            frame.intrinsics,
            levels,
        );
        let labels = out
            .contributors
            .as_ref()
            .filter(|_| with_objects)
            .map(|c| pyramid::labels(&object_labels(c, cloud, out.alpha.size()), model.len()));
        let term = PhotometricDepthTerm {
            weights,
            huber_intensity: cfg.huber_intensity,
            huber_depth_m: cfg.huber_depth_m,
            stride: 1,
        };
        let mut terms: Vec<&dyn ResidualTerm> = vec![&term];
        terms.extend_from_slice(extra);
        let (alignment, _) = align_with_objects(
            &observed,
            &model,
            labels.as_deref(),
            &terms,
            &cfg.solver,
            &prior,
        );
        let ok =
            alignment.inlier_ratio >= cfg.min_inlier_ratio && alignment.model_from_obs.is_finite();
        let pose = if ok {
            start * alignment.model_from_obs
        } else {
            start
        };
        Ok(TrackResult {
            pose,
            ok,
            alignment,
            exposure,
        })
    }
}

/// Renders the model view and builds its pyramid; depth is normalised by alpha and invalid
/// where alpha < `min_alpha`.
///
/// # Errors
/// A render error.
pub fn model_pyramid(
    raster: &mut dyn Rasterizer,
    cloud: &GaussianCloud,
    camera: &Camera,
    min_alpha: f32,
    levels: usize,
) -> splat_core::Result<Vec<pyramid::Level>> {
    let out = raster.render(cloud, camera, &RenderOptions::default())?;
    Ok(model_levels(&out, camera, min_alpha, levels))
}

fn model_levels(
    out: &splat_core::Render,
    camera: &Camera,
    min_alpha: f32,
    levels: usize,
) -> Vec<pyramid::Level> {
    // Intensity where the map is empty is meaningless; depth there is 0, which excludes it.
    let depth = out.normalized_depth(min_alpha);
    let intensity = pyramid::luminance(&out.color);
    pyramid::build(intensity, depth, camera.intrinsics, levels)
}

/// The object tag of each pixel's heaviest Gaussian (`NO_TAG` where none) in a
/// `size` render.
fn object_labels(
    contributors: &Contributors,
    cloud: &GaussianCloud,
    (w, h): (u32, u32),
) -> splat_core::Image<u32> {
    let mut labels = splat_core::Image::new(w, h, NO_TAG);
    for y in 0..h {
        for x in 0..w {
            if let Some((id, _)) = contributors.pixel(x, y).next() {
                *labels.get_mut(x, y) = cloud.object_ids[id as usize];
            }
        }
    }
    labels
}
