//! One person's map (§IV-A): Gaussians bound to a fitted body, its state per frame, the first
//! frame's optimisation (eq. 4) and the two-view update (eq. 8).

use glam::{DMat3, DQuat, DVec3, Quat, Vec3};
use smpl::fit::{FitConfig, fit};
use smpl::{BodyModel, BodyPose, FacetOptions, gaussians_on_facets};
use splat_core::loss::appearance;
use splat_core::optim::GaussianAdam;
use splat_core::{
    Camera, Frame, GaussianCloud, Image, ImageGrads, Mask, Pose, Rasterizer, RenderOptions, Twist,
};

use super::HumanConfig;
use super::geometry::{Body, Deformation, corrected};
use super::mlp::{Adam, DeformationMlp, Encoding, POSE_FEATURES};
use crate::Result;
use crate::window::Window;

/// A person as one frame shows it: the frame, its camera and the person's instance mask.
#[derive(Clone, Copy, Debug)]
pub struct PersonView<'a> {
    /// The frame.
    pub frame: &'a Frame,
    /// Its `world_from_camera` (stage 1).
    pub world_from_camera: Pose,
    /// The person's pixels (without a safety margin).
    pub mask: &'a Mask,
}

/// A human's state at one frame.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HumanState {
    /// Frame time (s).
    pub t: f64,
    /// Root rotation, body frame → world (axis-angle).
    pub global_orient: DVec3,
    /// SMPL's translation (world).
    pub transl: DVec3,
    /// The 23 joint rotations Θ (axis-angle, relative to their parents).
    pub body_pose: Vec<DVec3>,
    /// Shape β.
    pub betas: Vec<f64>,
    /// The root joint (pelvis) in the world.
    pub pelvis: DVec3,
    /// RMS point-to-plane distance of the depth points to the fitted body (m).
    pub point_rmse_m: Option<f64>,
    /// Whether the appearance was optimised on this frame (false: fitted only, held out).
    pub optimized: bool,
    /// λ_P·L_P + λ_D·L_D on the person's pixels at the last iteration of this frame's
    /// optimisation.
    pub loss: Option<f64>,
    /// On a frame left out of the optimisation (`optimize_every`): PSNR of the human rendered
    /// at its fitted state against the person's pixels, dB — a view its appearance never saw.
    #[serde(default)]
    pub held_out_psnr_db: Option<f64>,
}

impl HumanState {
    /// The body pose.
    pub fn pose(&self) -> BodyPose {
        BodyPose {
            betas: self.betas.clone(),
            body_pose: self.body_pose.clone(),
            global_orient: self.global_orient,
            transl: self.transl,
        }
    }

    /// `world_from_root`: the pelvis with the root's rotation.
    pub fn root(&self) -> Pose {
        Pose {
            rotation: DQuat::from_scaled_axis(self.global_orient),
            translation: self.pelvis,
        }
    }

    fn new(t: f64, pose: &BodyPose, pelvis: DVec3, rmse: Option<f64>, loss: f64) -> Self {
        Self {
            t,
            global_orient: pose.global_orient,
            transl: pose.transl,
            body_pose: pose.body_pose.clone(),
            betas: pose.betas.clone(),
            pelvis,
            point_rmse_m: rmse,
            optimized: loss.is_finite(),
            loss: loss.is_finite().then_some(loss),
            held_out_psnr_db: None,
        }
    }
}

/// The view t of the next two-view update: the window it was optimised on and the centres and
/// rotations G_t had there (fixed in eq. 8).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
struct LastView {
    frame: Frame,
    mask: Mask,
    world_from_camera: Pose,
    means: Vec<Vec3>,
    rotations: Vec<Quat>,
}

/// One person's map.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct HumanMap {
    /// The person's instance id.
    pub id: u32,
    body: Body,
    adam: GaussianAdam,
    /// The state at every frame the person was fitted in, in time order.
    pub states: Vec<HumanState>,
    mlp: Option<DeformationMlp>,
    /// ŝ: the mean Gaussian scale after the first frame (mm), which the regulariser keeps.
    standard_scale_mm: f64,
    /// Frames in a row the person was missed.
    pub missing: usize,
    last: Option<LastView>,
    /// E(μ) of the canonical centres, with the centres it encodes. The network reads it at
    /// every pass (the update's, and each posing at a state: the record, stage 2's views
    /// now and at the last frame), and the centres stay put while the body places them
    /// (`[humans.rates] means = 0`), so encoding them anew (24 sines and cosines per
    /// Gaussian) repeated the same work four times per human and frame. Not saved: a
    /// resumed run encodes afresh.
    #[serde(skip)]
    encoding: Option<RestEncoding>,
}

/// [`HumanMap`]'s cached E(μ).
#[derive(Clone, Debug)]
struct RestEncoding {
    means: Vec<Vec3>,
    encoded: Encoding,
}

/// What one photometric optimisation did.
struct Optimized {
    loss: f64,
    correction: Pose,
}

impl HumanMap {
    /// A human born from `view`: the body fitted to the person's depth points from several
    /// upright orientations facing the camera's side, Gaussians on its facets coloured from
    /// the image, then eq. 4 on the person's window. `None` when the instance has fewer than
    /// `min_pixels` points, touches the image's left or right edge with `birth_in_view`, or
    /// no fit leaves the pelvis behind the visible points.
    ///
    /// # Errors
    /// A render error, or a body model that cannot be posed.
    pub fn birth(
        id: u32,
        model: &BodyModel,
        raster: &mut dyn Rasterizer,
        view: &PersonView<'_>,
        cfg: &HumanConfig,
    ) -> Result<Option<Self>> {
        if cfg.birth_in_view && touches_side(view.mask) {
            return Ok(None);
        }
        let points = person_points(view, cfg);
        if points.len() < cfg.min_pixels {
            return Ok(None);
        }
        let Some((pose, rmse)) = birth_fit(model, &points, &view.world_from_camera, cfg)? else {
            return Ok(None);
        };
        let shaped = model.pose(&BodyPose {
            betas: pose.betas.clone(),
            ..BodyPose::rest(model.n_joints())
        })?;
        let (canonical, bindings) = gaussians_on_facets(
            &shaped.rest_vertices,
            &model.faces,
            &FacetOptions {
                per_edge: cfg.per_edge,
                ..FacetOptions::default()
            },
        );
        let mut map = Self {
            id,
            body: Body {
                canonical,
                bindings,
                rest_vertices: shaped.rest_vertices,
                betas: pose.betas.clone(),
            },
            adam: GaussianAdam::new(cfg.rates),
            states: Vec::new(),
            mlp: cfg.mlp.enabled.then(|| DeformationMlp::new(&cfg.mlp)),
            standard_scale_mm: 0.0,
            missing: 0,
            last: None,
            encoding: None,
        };
        map.colour_from(model, &pose, view)?;
        map.standard_scale_mm = mean_scale_mm(&map.body.canonical);
        let opt = map.optimize(model, raster, &pose, view, cfg.init_iterations, false, cfg)?;
        map.record(model, view, &pose, Some(rmse), opt)?;
        Ok(Some(map))
    }

    /// Steps the human to `view` (frame t+1): the body fitted from the last state (its
    /// translation extrapolated at constant velocity) with temporal smoothness, then the
    /// two-view update of eq. 8 on every `optimize_every`-th frame. Returns whether the person
    /// had enough points (else it counts as missed).
    ///
    /// # Errors
    /// A render error, or a body model that cannot be posed.
    pub fn update(
        &mut self,
        model: &BodyModel,
        raster: &mut dyn Rasterizer,
        view: &PersonView<'_>,
        cfg: &HumanConfig,
    ) -> Result<bool> {
        let points = person_points(view, cfg);
        if points.len() < cfg.min_pixels {
            self.missed();
            return Ok(false);
        }
        let last = self.states.last().expect("a born human has a state");
        let previous = last.pose();
        let mut init = previous.clone();
        if let [.., a, b] = self.states.as_slice() {
            init.transl += b.transl - a.transl;
        }
        let fitted = fit(
            model,
            &[],
            &points,
            &init,
            Some(&previous),
            &FitConfig {
                iterations: cfg.fit_iterations,
                pose_prior: cfg.pose_prior,
                temporal: cfg.temporal,
                fit_betas: false,
                point_samples: cfg.fit_points,
                ..FitConfig::default()
            },
        )?;
        let optimize = self.states.len() % cfg.optimize_every.max(1) == 0;
        let (opt, held_out) = if optimize {
            let opt =
                self.optimize(model, raster, &fitted.pose, view, cfg.iterations, true, cfg)?;
            (opt, None)
        } else {
            let none = Optimized {
                loss: f64::NAN,
                correction: Pose::IDENTITY,
            };
            (none, self.region_psnr(model, raster, &fitted.pose, view)?)
        };
        self.missing = 0;
        self.record(model, view, &fitted.pose, fitted.point_rmse_m, opt)?;
        if let Some(s) = self.states.last_mut() {
            s.held_out_psnr_db = held_out;
        }
        Ok(true)
    }

    /// Counts a frame the person was not seen in.
    pub fn missed(&mut self) {
        self.missing += 1;
    }

    /// Whether the person was missed too long to be updated again.
    pub fn is_lost(&self, cfg: &HumanConfig) -> bool {
        self.missing >= cfg.lost_after.max(1)
    }

    /// Gaussians on the body.
    pub fn gaussian_count(&self) -> usize {
        self.body.canonical.len()
    }

    /// The network's size: (parameters, multiply–adds per Gaussian), `None` when off.
    pub fn mlp_size(&self) -> Option<(usize, usize)> {
        self.mlp
            .as_ref()
            .map(|m| (m.parameter_count(), m.flops_per_gaussian()))
    }

    /// The human's Gaussians in the world as they were at state `k`: skinned onto the body
    /// and deformed by the network with that state's pose variation.
    ///
    /// # Errors
    /// A body model that cannot be posed, or `k` out of range.
    pub fn cloud_at_state(&self, model: &BodyModel, k: usize) -> Result<GaussianCloud> {
        let state = self
            .states
            .get(k)
            .ok_or_else(|| crate::Error::Input(format!("human {} has no state {k}", self.id)))?;
        let d = match (k.checked_sub(1), &self.mlp) {
            (Some(p), Some(_)) => {
                Some(self.deformation(model, &self.states[p].pose(), &state.pose()))
            }
            _ => None,
        };
        let mut cloud = self
            .body
            .posed(model, &state.pose(), d.as_ref(), &Pose::IDENTITY)?
            .0;
        cloud.object_ids.iter_mut().for_each(|o| *o = self.id);
        Ok(cloud)
    }

    /// The state nearest `t_s` when `t_s` lies within the human's span of frames (`max_gap_s`
    /// beyond its ends).
    pub fn state_near(&self, t_s: f64, max_gap_s: f64) -> Option<usize> {
        let (first, last) = (self.states.first()?, self.states.last()?);
        if t_s < first.t - max_gap_s || t_s > last.t + max_gap_s {
            return None;
        }
        (0..self.states.len()).min_by(|&a, &b| {
            let da = (self.states[a].t - t_s).abs();
            let db = (self.states[b].t - t_s).abs();
            da.total_cmp(&db)
        })
    }

    /// The network's Δμ, ΔR for the move from `from` to `to` (eq. 6).
    fn deformation(&self, model: &BodyModel, from: &BodyPose, to: &BodyPose) -> Deformation {
        let mlp = self.mlp.as_ref().expect("called with a network");
        mlp.forward_encoded(&self.encoded(mlp), &pose_features(model, from, to))
            .outputs
    }

    /// E(μ) of the canonical centres now: the cached one when it was made from them.
    fn encoded(&self, mlp: &DeformationMlp) -> Encoding {
        match &self.encoding {
            Some(c) if c.means == self.body.canonical.means => c.encoded.clone(),
            _ => mlp.encode(&self.rest_means()),
        }
    }

    /// Encodes the canonical centres into the cache unless it holds them already.
    fn refresh_encoding(&mut self) {
        let Some(mlp) = &self.mlp else {
            return;
        };
        if self
            .encoding
            .as_ref()
            .is_none_or(|c| c.means != self.body.canonical.means)
        {
            self.encoding = Some(RestEncoding {
                means: self.body.canonical.means.clone(),
                encoded: mlp.encode(&self.rest_means()),
            });
        }
    }

    fn rest_means(&self) -> Vec<[f64; 3]> {
        self.body
            .canonical
            .means
            .iter()
            .map(|m| m.as_dvec3().to_array())
            .collect()
    }

    /// Colours every Gaussian that `view` sees on the person from its pixel; the others take
    /// the mean of those (the paper starts from random colours; the image is a better start
    /// for the few iterations a CPU affords).
    fn colour_from(
        &mut self,
        model: &BodyModel,
        pose: &BodyPose,
        view: &PersonView<'_>,
    ) -> Result<()> {
        let (posed, _) = self.body.posed(model, pose, None, &Pose::IDENTITY)?;
        let k = view.frame.intrinsics;
        let camera_from_world = view.world_from_camera.inverse();
        let mut seen = vec![None; posed.len()];
        for (s, m) in seen.iter_mut().zip(&posed.means) {
            let c = camera_from_world.transform_point(m.as_dvec3());
            if c.z <= 0.05 {
                continue;
            }
            let p = k.project(c.as_vec3());
            let (x, y) = (p.x.round(), p.y.round());
            if x < 0.0 || y < 0.0 || x >= k.width as f32 || y >= k.height as f32 {
                continue;
            }
            let (x, y) = (x as u32, y as u32);
            let d = *view.frame.depth.get(x, y);
            if *view.mask.get(x, y) && d > 0.0 && (f64::from(d) - c.z).abs() < 0.03 {
                *s = Some(Vec3::from(*view.frame.rgb.get(x, y)));
            }
        }
        let found: Vec<Vec3> = seen.iter().flatten().copied().collect();
        let mean = if found.is_empty() {
            Vec3::splat(0.5)
        } else {
            found.iter().sum::<Vec3>() / found.len() as f32
        };
        for (sh, s) in self.body.canonical.sh_dc.iter_mut().zip(seen) {
            *sh = splat_core::gaussians::rgb_to_sh_dc(s.unwrap_or(mean));
        }
        Ok(())
    }

    /// The photometric optimisation of the shared attributes on the person's window: eq. 4
    /// (`two_view` false: this view only) or eq. 8 (alternating this view, G_{t+1}(D) with the
    /// network and the root correction, and the last view with G_t's centres and rotations
    /// fixed).
    #[allow(clippy::too_many_arguments)]
    fn optimize(
        &mut self,
        model: &BodyModel,
        raster: &mut dyn Rasterizer,
        pose: &BodyPose,
        view: &PersonView<'_>,
        iterations: usize,
        two_view: bool,
        cfg: &HumanConfig,
    ) -> Result<Optimized> {
        let mut correction = Pose::IDENTITY;
        let Some(window) = Window::around_mask(view.mask) else {
            return Ok(Optimized {
                loss: f64::NAN,
                correction,
            });
        };
        let frame = window.frame(view.frame);
        let mask = window.crop(view.mask);
        let features = match (two_view, self.states.last(), &self.mlp) {
            (true, Some(prev), Some(_)) => Some(pose_features(model, &prev.pose(), pose)),
            _ => None,
        };
        // Only a two-view update runs the network.
        let encoded = features
            .as_ref()
            .and(self.mlp.as_ref())
            .map(|m| self.encoded(m));
        let mut root_adam = Adam::default();
        let mut loss = f64::NAN;
        for it in 0..iterations {
            let last = self.last.as_ref().filter(|_| two_view && it % 2 == 1);
            let (cloud, render_frame, render_mask, camera, current) = match last {
                Some(l) => {
                    let mut c = self.body.canonical.clone();
                    c.means.clone_from(&l.means);
                    c.rotations.clone_from(&l.rotations);
                    (c, &l.frame, &l.mask, l.world_from_camera, None)
                }
                None => {
                    let act = match (&features, &self.mlp, &encoded) {
                        (Some(f), Some(m), Some(e)) => Some(m.forward_encoded(e, f)),
                        _ => None,
                    };
                    let (cloud, trace) = self.body.posed(
                        model,
                        pose,
                        act.as_ref().map(|a| &a.outputs),
                        &correction,
                    )?;
                    (
                        cloud,
                        &frame,
                        &mask,
                        view.world_from_camera,
                        Some((trace, act)),
                    )
                }
            };
            let out = raster.render(
                &cloud,
                &Camera::from_world_pose(render_frame.intrinsics, camera),
                &RenderOptions::default(),
            )?;
            let l = appearance(
                &out.color,
                &out.depth,
                &render_frame.rgb,
                &render_frame.depth,
                cfg.weights,
                Some(render_mask),
            )?;
            let silhouette = silhouette_grad(&out.alpha, render_mask, cfg.silhouette_weight);
            let grads_in = ImageGrads {
                alpha: silhouette.as_ref(),
                ..l.grads()
            };
            let mut grads = raster.backward(&out, &cloud, &grads_in)?;
            self.regularize_scale(&mut grads.log_scales, cfg.scale_weight);
            self.adam.step(&mut self.body.canonical, &grads);
            let Some((trace, act)) = current else {
                continue;
            };
            loss = l.value;
            if !two_view {
                continue;
            }
            let chain = trace.chain(&cloud, &grads.means, &grads.rotations);
            if let (Some(act), Some(mlp)) = (act, self.mlp.as_mut()) {
                let g = mlp.backward(&act, chain.outputs.as_ref());
                mlp.apply(&g, cfg.mlp.learning_rate);
            }
            if cfg.optimize_root {
                let step = root_adam.step(&chain.root.to_array(), |i| {
                    if i < 3 {
                        cfg.root_translation_rate
                    } else {
                        cfg.root_rotation_rate
                    }
                });
                let step = Twist::from_array(std::array::from_fn(|i| step[i]));
                correction = Pose {
                    rotation: (DQuat::from_scaled_axis(step.phi) * correction.rotation).normalize(),
                    translation: correction.translation + step.rho,
                };
            }
        }
        Ok(Optimized { loss, correction })
    }

    /// PSNR of the human at `pose` (deformed by the network from the last state) against the
    /// person's pixels of `view`; `None` without a window.
    fn region_psnr(
        &self,
        model: &BodyModel,
        raster: &mut dyn Rasterizer,
        pose: &BodyPose,
        view: &PersonView<'_>,
    ) -> Result<Option<f64>> {
        let Some(window) = Window::around_mask(view.mask) else {
            return Ok(None);
        };
        let last = self.states.last().map(HumanState::pose);
        let d = match (&last, &self.mlp) {
            (Some(from), Some(_)) => Some(self.deformation(model, from, pose)),
            _ => None,
        };
        let (cloud, _) = self.body.posed(model, pose, d.as_ref(), &Pose::IDENTITY)?;
        let frame = window.frame(view.frame);
        let out = raster.render(
            &cloud,
            &Camera::from_world_pose(frame.intrinsics, view.world_from_camera),
            &RenderOptions::default(),
        )?;
        let psnr = eval::psnr(&out.color, &frame.rgb, Some(&window.crop(view.mask)))
            .map_err(|e| crate::Error::Input(format!("human region PSNR: {e}")))?;
        Ok(Some(psnr))
    }

    /// Adds the gradient of the human scale regulariser ½·w·(s̄ − ŝ)² (s in mm, s̄ the mean
    /// Gaussian scale) to `d_log_scales`.
    fn regularize_scale(&self, d_log_scales: &mut [Vec3], weight: f64) {
        if weight <= 0.0 || d_log_scales.is_empty() {
            return;
        }
        let mean = mean_scale_mm(&self.body.canonical);
        let n = 3.0 * d_log_scales.len() as f64;
        let k = (weight * (mean - self.standard_scale_mm) / n) as f32;
        for (g, s) in d_log_scales.iter_mut().zip(&self.body.canonical.log_scales) {
            *g += k * 1e3 * s.exp();
        }
    }

    /// Appends the state at `view` (with the root correction folded in) and keeps the view
    /// as the next update's view t.
    fn record(
        &mut self,
        model: &BodyModel,
        view: &PersonView<'_>,
        pose: &BodyPose,
        rmse: Option<f64>,
        opt: Optimized,
    ) -> Result<()> {
        self.refresh_encoding();
        let mut pose = corrected(pose, &opt.correction);
        pose.betas.clone_from(&self.body.betas);
        let pelvis = super::geometry::pelvis(model, &pose)?;
        self.states.push(HumanState::new(
            view.frame.timestamp_s,
            &pose,
            pelvis,
            rmse,
            opt.loss,
        ));
        let cloud = self.cloud_at_state(model, self.states.len() - 1)?;
        self.last = Window::around_mask(view.mask).map(|w| LastView {
            frame: w.frame(view.frame),
            mask: w.crop(view.mask),
            world_from_camera: view.world_from_camera,
            means: cloud.means,
            rotations: cloud.rotations,
        });
        Ok(())
    }
}

/// ŝ or s̄: the mean of every Gaussian's three scales, mm.
fn mean_scale_mm(cloud: &GaussianCloud) -> f64 {
    let n = 3 * cloud.len();
    if n == 0 {
        return 0.0;
    }
    let sum: f64 = cloud
        .log_scales
        .iter()
        .map(|s| f64::from(s.exp().element_sum()))
        .sum();
    1e3 * sum / n as f64
}

/// ΔΘ_{from,to} (eq. 5) as the network's input: the 23 joints' rotation variations in
/// axis-angle.
fn pose_features(model: &BodyModel, from: &BodyPose, to: &BodyPose) -> Vec<f64> {
    let delta = smpl::rotation::pose_delta(&model.parents, &from.body_pose, &to.body_pose);
    let mut f: Vec<f64> = delta
        .into_iter()
        .flat_map(|m| smpl::rotation::matrix_to_axis_angle(m).to_array())
        .collect();
    f.resize(POSE_FEATURES, 0.0);
    f
}

/// Whether any pixel of `mask` lies on the image's left or right edge: a person entering or
/// leaving the view. The top and bottom edges do not count, as a camera a few metres away
/// at head height cuts off the feet of everyone it sees whole otherwise.
fn touches_side(mask: &Mask) -> bool {
    let (w, h) = mask.size();
    (0..h).any(|y| *mask.get(0, y) || *mask.get(w - 1, y))
}

/// The person's depth points in the world: the mask's pixels with depth, those far from the
/// instance's median depth dropped.
fn person_points(view: &PersonView<'_>, cfg: &HumanConfig) -> Vec<DVec3> {
    let k = view.frame.intrinsics;
    let (w, h) = view.mask.size();
    let mut pixels = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let d = *view.frame.depth.get(x, y);
            if *view.mask.get(x, y) && d > 0.0 && d.is_finite() {
                pixels.push((x, y, d));
            }
        }
    }
    if pixels.is_empty() {
        return Vec::new();
    }
    let mut depths: Vec<f32> = pixels.iter().map(|p| p.2).collect();
    let mid = depths.len() / 2;
    let median = *depths.select_nth_unstable_by(mid, f32::total_cmp).1;
    pixels
        .into_iter()
        .filter(|p| (p.2 - median).abs() <= cfg.depth_band_m)
        .map(|(x, y, d)| {
            let c = k.unproject(glam::Vec2::new(x as f32, y as f32), d);
            view.world_from_camera.transform_point(c.as_dvec3())
        })
        .collect()
}

/// The birth fit: the body upright (the camera's up, as people stand upright in the image),
/// arms down, its pelvis a little behind the points' centroid, turned to each of
/// `birth_orientations` headings about the vertical; of the fits that leave the pelvis behind
/// the points, the best point fit wins (`None` when no fit does).
fn birth_fit(
    model: &BodyModel,
    points: &[DVec3],
    world_from_camera: &Pose,
    cfg: &HumanConfig,
) -> Result<Option<(BodyPose, f64)>> {
    let up = world_from_camera.rotation * DVec3::NEG_Y;
    let centroid = points.iter().sum::<DVec3>() / points.len() as f64;
    let ray = (centroid - world_from_camera.translation).normalize_or_zero();
    let toward = {
        let t = -ray - up * (-ray).dot(up);
        t.try_normalize().unwrap_or(up.any_orthonormal_vector())
    };
    let rest = BodyPose::rest(model.n_joints());
    let rest_pelvis = model.pose(&rest)?.joints[0];
    let pelvis = centroid + BODY_HALF_DEPTH_M * ray;
    let mut best: Option<(BodyPose, f64)> = None;
    let n = cfg.birth_orientations.max(1);
    for i in 0..n {
        let yaw = std::f64::consts::TAU * i as f64 / n as f64;
        let facing = DQuat::from_axis_angle(up, yaw) * toward;
        let r = DMat3::from_cols(up.cross(facing), up, facing);
        let mut init = rest.clone();
        init.global_orient = smpl::rotation::matrix_to_axis_angle(r);
        init.transl = pelvis - rest_pelvis;
        arms_down(&mut init);
        let f = fit(
            model,
            &[],
            points,
            &init,
            None,
            &FitConfig {
                iterations: cfg.birth_fit_iterations,
                pose_prior: cfg.pose_prior,
                fit_betas: cfg.fit_shape,
                point_samples: cfg.fit_points,
                ..FitConfig::default()
            },
        )?;
        // The camera sees the body's near side, so the pelvis lies behind the points. Depth
        // alone hardly tells the headings apart: in a pipeline run on the synthetic walker a
        // fit facing the camera, its pelvis 7 cm in front of the points' centroid, beat the
        // right one's RMSE by 11 %, and the human was born 19 cm too near.
        let behind = (super::geometry::pelvis(model, &f.pose)? - centroid).dot(ray) > 0.0;
        let rmse = f.point_rmse_m.unwrap_or(f64::INFINITY);
        if behind && best.as_ref().is_none_or(|b| rmse < b.1) {
            best = Some((f.pose, rmse));
        }
    }
    Ok(best)
}

/// How far behind the visible surface the pelvis starts (m): half a torso's depth.
const BODY_HALF_DEPTH_M: f64 = 0.1;

/// Shoulders (SMPL joints 16, 17) lowered from the T-pose: people mostly hold their arms down.
fn arms_down(pose: &mut BodyPose) {
    const SHOULDER_DOWN_RAD: f64 = 1.2;
    if pose.body_pose.len() > 16 {
        pose.body_pose[15] = DVec3::new(0.0, 0.0, -SHOULDER_DOWN_RAD);
        pose.body_pose[16] = DVec3::new(0.0, 0.0, SHOULDER_DOWN_RAD);
    }
}

/// dL/dα of the silhouette term w · mean((α − m)²) over the rendered window
/// ([`HumanConfig::silhouette_weight`]); `None` when off.
fn silhouette_grad(alpha: &Image<f32>, mask: &Mask, w: f64) -> Option<Image<f32>> {
    // `appearance` has checked the mask against the render's size.
    if !(w > 0.0) {
        return None;
    }
    let scale = (2.0 * w / alpha.as_slice().len().max(1) as f64) as f32;
    let data = alpha
        .as_slice()
        .iter()
        .zip(mask.as_slice())
        .map(|(&a, &m)| scale * (a - if m { 1.0 } else { 0.0 }))
        .collect();
    Some(Image::from_vec(alpha.width(), alpha.height(), data).expect("the render's size"))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The silhouette term's value, as `silhouette_grad` differentiates it.
    fn silhouette_loss(alpha: &Image<f32>, mask: &Mask, w: f64) -> f64 {
        let sum: f64 = alpha
            .as_slice()
            .iter()
            .zip(mask.as_slice())
            .map(|(&a, &m)| (f64::from(a) - if m { 1.0 } else { 0.0 }).powi(2))
            .sum();
        w * sum / alpha.as_slice().len() as f64
    }

    #[test]
    fn the_silhouette_gradient_matches_finite_differences() {
        let (w, h) = (5, 4);
        let alpha = Image::from_vec(w, h, (0..20).map(|i| (i as f32 * 0.37) % 1.0).collect())
            .expect("size");
        let mask = Image::from_vec(w, h, (0..20).map(|i| i % 3 == 0).collect()).expect("size");
        let grad = silhouette_grad(&alpha, &mask, 5.0).expect("on");
        let eps = 1e-3;
        for i in 0..20 {
            let mut up = alpha.clone();
            up.as_mut_slice()[i] += eps;
            let mut down = alpha.clone();
            down.as_mut_slice()[i] -= eps;
            let fd = (silhouette_loss(&up, &mask, 5.0) - silhouette_loss(&down, &mask, 5.0))
                / (2.0 * f64::from(eps));
            let g = f64::from(grad.as_slice()[i]);
            assert!((fd - g).abs() < 1e-4, "pixel {i}: {g} against {fd}");
        }
        assert!(silhouette_grad(&alpha, &mask, 0.0).is_none());
    }
}
