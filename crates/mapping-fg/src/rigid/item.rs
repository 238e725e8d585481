//! One rigid item's map (§IV-B): Gaussians in the item's frame, its `world_from_item` pose per
//! frame, and the step from t to t+1 — the pose from flow-followed anchors + depth + SVD,
//! refined by ICP against the depth (optionally also photometrically), new surface added,
//! appearance refined over the two views.

use glam::DVec3;
use mapping_bg::{Keyframe, LocalMap, MappingConfig, Observation, densify};
use splat_core::optim::GroupRates;
use splat_core::{
    Camera, Frame, Image, Intrinsics, Mask, Pose, Rasterizer, Render, RenderOptions, Twist,
};
use tracking::{CameraTracker, TrackingConfig};

use super::anchors::{self, Anchor};
use super::coverage;
use super::icp::{IcpConfig, align_to_depth};
use super::matches::moving_with;
use super::motion::inliers;
use super::{MotionEstimate, RansacConfig, estimate_motion, flow_matches};
use crate::Result;
use crate::window::Window;

/// Rendered alpha below which an item is taken to cover nothing, so no free space is judged
/// against its depth there.
const FREE_SPACE_MIN_ALPHA: f32 = 0.01;

/// Rigid-item options (TOML `[items]`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ItemConfig {
    /// The RANSAC of the SVD motion (`[items.map.ransac]`).
    pub ransac: RansacConfig,
    /// The point-to-plane ICP of the item's Gaussians against the depth at t+1 that refines
    /// the anchors' pose (`[items.map.icp]`).
    pub icp: IcpConfig,
    /// A motion needs at least this many inlier matches; with fewer the item is missed.
    pub min_matches: usize,
    /// Flow below this confidence gives no match (0 where forward–backward fails).
    pub min_confidence: f32,
    /// Matches are taken every `match_stride`-th pixel (x and y).
    pub match_stride: u32,
    /// An instance of fewer pixels begins no item.
    pub min_pixels: usize,
    /// … nor one whose first motion explains fewer than this fraction of its matches; an item
    /// whose motion explains fewer of its anchors is missed.
    pub min_inlier_ratio: f64,
    /// Refine ΔM photometrically against the item's Gaussians (eq. 9's pose part). Off by
    /// default: on the synthetic `moving_box` it made the box's frame-to-frame error larger
    /// (docs/items.md).
    pub refine_pose: bool,
    /// The ICP and the photometric refinement are rejected when they move ΔM further than
    /// this from the SVD estimate (m): they then slid off the item.
    pub max_refinement_m: f64,
    /// Tracking options of the photometric refinement (`[items.map.tracking]`).
    pub tracking: TrackingConfig,
    /// The item's map: densification, appearance refinement over the two views
    /// (`[items.map.mapping]`; centres frozen by default, as eq. 10).
    pub mapping: MappingConfig,
    /// A pixel belongs to the item where its rendered alpha exceeds this …
    pub mask_alpha: f32,
    /// … and the observed depth is within this of the rendered one (m), when there is depth.
    pub mask_depth_m: f32,
    /// A frame-to-frame motion below this translation (m) …
    pub still_translation_m: f64,
    /// … and this rotation (degrees) counts as still.
    pub still_rotation_deg: f64,
    /// An instance begins an item only when its first motion exceeds this translation (m) or
    /// the rotation below: on real data, stage 1's pose error makes patches of background
    /// seem to move by a few millimetres per frame, rigidly.
    pub birth_translation_m: f64,
    /// See `birth_translation_m` (degrees).
    pub birth_rotation_deg: f64,
    /// A new item is a candidate — followed, but neither masked nor listed — until this many
    /// steps of one consistent rigid motion confirm it (1: born at once). On real data,
    /// patches of background with wrong flow (motion blur, the rolling shutter in fast
    /// rotations) pass every one-frame test; their motions over a few frames go back and
    /// forth.
    pub birth_frames: usize,
    /// The consistency a candidate's motion needs: over its `birth_frames` steps, the net
    /// motion is at least this fraction of the path (of the translation or of the rotation,
    /// whichever is larger against its birth threshold).
    pub birth_straightness: f64,
    /// A step that moves the item's origin faster than this (m/s) is a miss: the fit slid,
    /// most often because the camera's pose is off and the background around the item seems
    /// to move with it. Items carried by people move well below it.
    pub max_speed_m_s: f64,
    /// An item missed this many frames in a row is lost: kept, no longer updated or masked.
    pub lost_after: usize,
    /// At most this many items are tracked at once.
    pub max_items: usize,
}

impl Default for ItemConfig {
    fn default() -> Self {
        let mapping = MappingConfig {
            iterations: 10,
            // The two views t and t+1 of eq. 10.
            window: 2,
            rates: GroupRates {
                // Centres at t are frozen (eq. 10): the motion alone moves the item. A rate of
                // 0 rather than `None`, which a TOML file cannot state (the resolved config
                // must read back as it was).
                means: Some(0.0),
                ..MappingConfig::default().rates
            },
            densify: densify::DensifyConfig {
                stride: 2,
                ..Default::default()
            },
            ..MappingConfig::default()
        };
        Self {
            ransac: RansacConfig::default(),
            icp: IcpConfig::default(),
            min_matches: 30,
            min_confidence: 0.5,
            match_stride: 2,
            min_pixels: 300,
            min_inlier_ratio: 0.7,
            refine_pose: false,
            max_refinement_m: 0.05,
            tracking: TrackingConfig::default(),
            mapping,
            mask_alpha: 0.5,
            mask_depth_m: 0.1,
            still_translation_m: 0.003,
            still_rotation_deg: 0.3,
            birth_translation_m: 0.01,
            birth_rotation_deg: 1.0,
            birth_frames: 3,
            birth_straightness: 0.75,
            max_speed_m_s: 3.0,
            lost_after: 5,
            max_items: 8,
        }
    }
}

/// Two consecutive frames with their cameras (`world_from_camera`).
#[derive(Clone, Copy, Debug)]
pub struct Views<'a> {
    /// Frame t and its camera.
    pub before: (&'a Frame, Pose),
    /// Frame t+1 and its camera.
    pub after: (&'a Frame, Pose),
}

/// A rigid item: Gaussians in its own frame, moved by `world_from_item`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct ItemMap {
    /// Stable id (1, 2, … in order of birth).
    pub id: u32,
    /// Gaussians in the item frame; keyframes are the latest views with `item_from_camera`.
    map: LocalMap,
    /// `(timestamp, world_from_item)` of every frame the item was estimated in.
    pub trajectory: Vec<(f64, Pose)>,
    /// Frames in a row whose motion was still.
    pub still_frames: usize,
    /// Frames in a row the item was missed.
    pub missing: usize,
    /// Item-frame points followed by the flow, whose SVD gives each frame's pose.
    anchors: Vec<Anchor>,
}

impl ItemMap {
    /// An item born from `mask`'s pixels of frame `view.0` (camera `view.1`): the item frame
    /// sits at their centroid with the world's axes; its Gaussians are back-projected and
    /// optimised with L_P + L_D on the item's patch. `None` when the mask has no depth.
    ///
    /// # Errors
    /// A render error.
    pub fn new(
        raster: &mut dyn Rasterizer,
        id: u32,
        (frame, camera): (&Frame, Pose),
        mask: &Mask,
        cfg: &ItemConfig,
    ) -> Result<Option<Self>> {
        let k = frame.intrinsics;
        let mut sum = DVec3::ZERO;
        let mut n = 0usize;
        for (i, (&d, &m)) in frame
            .depth
            .as_slice()
            .iter()
            .zip(mask.as_slice())
            .enumerate()
        {
            if m && d > 0.0 {
                let p = glam::Vec2::new((i as u32 % k.width) as f32, (i as u32 / k.width) as f32);
                sum += camera.transform_point(k.unproject(p, d).as_dvec3());
                n += 1;
            }
        }
        let Some(window) = Window::around_mask(mask).filter(|_| n > 0) else {
            return Ok(None);
        };
        let world_from_item = Pose {
            translation: sum / n as f64,
            ..Pose::IDENTITY
        };
        let item_from_camera = world_from_item.inverse() * camera;
        let observation = Observation::masked(window.frame(frame), window.crop(mask));
        let mut map = LocalMap::new(id, observation, item_from_camera, &cfg.mapping);
        map.optimize(raster, &cfg.mapping)?;
        Ok(Some(Self {
            id,
            map,
            trajectory: vec![(frame.timestamp_s, world_from_item)],
            still_frames: 0,
            missing: 0,
            anchors: anchors::seed(frame, mask, &item_from_camera, cfg.match_stride),
        }))
    }

    /// Gives the item `id`, its Gaussians' tags included (a candidate gets its id when it is
    /// confirmed, so that ids count items only).
    pub(super) fn set_id(&mut self, id: u32) {
        self.id = id;
        self.map.id = id;
        self.map.cloud.local_map_ids.fill(id);
    }

    /// Whether the item's motion since birth is one consistent rigid motion (see
    /// [`ItemConfig::birth_straightness`]): the net translation of the item's origin, or the
    /// net rotation, whichever path is longer against its birth threshold, is at least
    /// `birth_straightness` of that path and exceeds the birth threshold.
    pub(super) fn moves_consistently(&self, cfg: &ItemConfig) -> bool {
        let poses: Vec<Pose> = self.trajectory.iter().map(|(_, p)| *p).collect();
        let (Some(first), Some(last)) = (poses.first(), poses.last()) else {
            return false;
        };
        let step_lengths = poses.windows(2).map(|w| {
            let d = w[1] * w[0].inverse();
            (
                (w[1].translation - w[0].translation).length(),
                d.angle_rad().to_degrees(),
            )
        });
        let (path_m, path_deg) = step_lengths.fold((0.0, 0.0), |(t, r), (dt, dr)| (t + dt, r + dr));
        let net_m = (last.translation - first.translation).length();
        let net_deg = (*last * first.inverse()).angle_rad().to_degrees();
        let (net, path, threshold) =
            if path_m / cfg.birth_translation_m >= path_deg / cfg.birth_rotation_deg {
                (net_m, path_m, cfg.birth_translation_m)
            } else {
                (net_deg, path_deg, cfg.birth_rotation_deg)
            };
        net > threshold && net >= cfg.birth_straightness * path
    }

    /// The latest `world_from_item`.
    pub fn world_from_item(&self) -> Pose {
        self.trajectory.last().expect("born with a pose").1
    }

    /// The Gaussians in the item frame.
    pub fn cloud(&self) -> &splat_core::GaussianCloud {
        &self.map.cloud
    }

    /// `world_from_item` at time `t_s`: the pose of the latest frame at or before it (the
    /// item is not extrapolated); `None` before the item was born.
    pub fn pose_at(&self, t_s: f64) -> Option<Pose> {
        let n = self.trajectory.partition_point(|(t, _)| *t <= t_s);
        n.checked_sub(1).map(|i| self.trajectory[i].1)
    }

    /// The item's Gaussians in the world at time `t_s` ([`Self::pose_at`]): its current
    /// Gaussians moved by the pose it had then.
    pub fn cloud_at(&self, t_s: f64) -> Option<splat_core::GaussianCloud> {
        let pose = self.pose_at(t_s)?;
        let mut cloud = self.map.cloud.clone();
        mapping_bg::transform_cloud(&mut cloud, &pose);
        Some(cloud)
    }

    /// Whether the item was missed for `cfg.lost_after` frames: it is kept but not updated.
    pub fn is_lost(&self, cfg: &ItemConfig) -> bool {
        self.missing >= cfg.lost_after
    }

    /// Pixels the item covers seen by `camera` at its latest pose: rendered alpha above
    /// `mask_alpha`, and, where `depth` is given and valid, observed depth within
    /// `mask_depth_m` of the rendered depth (so what stands in front of the item is not it).
    ///
    /// # Errors
    /// A render error.
    pub fn mask(
        &self,
        raster: &mut dyn Rasterizer,
        k: Intrinsics,
        camera: &Pose,
        depth: Option<&splat_core::DepthImage>,
        cfg: &ItemConfig,
    ) -> Result<Mask> {
        Ok(
            match self.windowed_mask(raster, k, &self.item_from(camera), depth, cfg)? {
                Some((window, seen, _)) => window.paste(&seen, k.width, k.height),
                None => Image::new(k.width, k.height, false),
            },
        )
    }

    /// The item's window of a `k`-sized frame seen from `item_from_camera`, its mask there
    /// (see [`Self::mask`]) and the render it came from; `None` when the item is out of view.
    fn windowed_mask(
        &self,
        raster: &mut dyn Rasterizer,
        k: Intrinsics,
        item_from_camera: &Pose,
        depth: Option<&splat_core::DepthImage>,
        cfg: &ItemConfig,
    ) -> Result<Option<(Window, Mask, Render)>> {
        let Some(window) = Window::around_cloud(&self.map.cloud, item_from_camera, &k) else {
            return Ok(None);
        };
        let depth = depth.map(|d| window.crop(d));
        let out = self.render(raster, window.intrinsics(&k), item_from_camera)?;
        let seen = render_mask(&out, depth.as_ref(), cfg)?;
        Ok(Some((window, seen, out)))
    }

    /// The item's map rendered in a `k`-sized view from `item_from_camera`.
    fn render(
        &self,
        raster: &mut dyn Rasterizer,
        k: Intrinsics,
        item_from_camera: &Pose,
    ) -> Result<Render> {
        Ok(raster.render(
            &self.map.cloud,
            &Camera::from_world_pose(k, *item_from_camera),
            &RenderOptions::default(),
        )?)
    }

    fn item_from(&self, camera: &Pose) -> Pose {
        self.world_from_item().inverse() * *camera
    }

    /// `world_from_item` at `t_s`: the latest pose, carried on at the velocity of the last
    /// frame-to-frame motion when `t_s` lies after the latest frame the item was estimated in.
    /// That happens after a miss, and a step seeds its anchors at this pose: seeded at the
    /// pose of the frame before the miss, they would keep the item one frame's motion behind
    /// for good.
    fn predicted_at(&self, t_s: f64) -> Pose {
        let n = self.trajectory.len();
        let (t1, latest) = self.trajectory[n - 1];
        let Some(&(t0, previous)) = n.checked_sub(2).and_then(|i| self.trajectory.get(i)) else {
            return latest;
        };
        if !(t_s > t1 && t1 > t0) {
            return latest;
        }
        let xi = (latest * previous.inverse()).log();
        let s = (t_s - t1) / (t1 - t0);
        Pose::exp(Twist {
            rho: xi.rho * s,
            phi: xi.phi * s,
        }) * latest
    }

    /// The motion ΔM from t to t+1 of the item's pixels `mask` in frame t, from `flow`
    /// (t → t+1) and both depths; `None` with fewer than `min_matches` inliers.
    ///
    /// # Errors
    /// Inputs of different sizes.
    pub fn motion(
        views: &Views<'_>,
        flow: &flow::FlowField,
        mask: &Mask,
        cfg: &ItemConfig,
    ) -> Result<Option<MotionEstimate>> {
        let ((f0, c0), (f1, c1)) = (views.before, views.after);
        let (before, after) = flow_matches(
            flow,
            mask,
            (&f0.depth, &f1.depth),
            &f0.intrinsics,
            (&c0, &c1),
            cfg.min_confidence,
            cfg.match_stride,
        )?;
        if before.len() < cfg.min_matches {
            return Ok(None);
        }
        let Ok(m) = estimate_motion(&before, &after, &cfg.ransac) else {
            return Ok(None);
        };
        Ok((m.inliers >= cfg.min_matches).then_some(m))
    }

    /// Whether a frame-to-frame motion is still by the thresholds of `cfg`.
    pub fn is_still(delta: &Pose, cfg: &ItemConfig) -> bool {
        delta.translation.length() < cfg.still_translation_m
            && delta.angle_rad().to_degrees() < cfg.still_rotation_deg
    }

    /// One step t → t+1 given the item's pixels `mask` in frame t:
    /// 1. new surface in frame t (within `mask`, its new-observation mask and the pixels no
    ///    centre of the item lies on) gets anchors (all of `mask` gets new anchors when too
    ///    few are left);
    /// 2. the anchors move to t+1 with the flow and `world_from_item` at t+1 is their SVD fit
    ///    in RANSAC (outlier anchors dropped), or the item is missed (also when the fit moves
    ///    it faster than `max_speed_m_s`);
    /// 3. that pose is refined by point-to-plane ICP of the item's Gaussians against the depth
    ///    at t+1, in the directions the depth constrains (`icp`); with `refine_pose`, then by
    ///    Gauss–Newton on appearance and depth against the item's Gaussians (the tracker, run
    ///    on the item as if the camera moved around it);
    /// 4. the new surface whose flow follows the item's motion (within the RANSAC's inlier
    ///    distance) gets Gaussians;
    /// 5. the appearance is refined over the two views with the centres frozen (eq. 10).
    ///
    /// Every view is the item's window of the frame. Returns the motion ΔM (t → t+1) when
    /// the item was found.
    ///
    /// # Errors
    /// A render error, or inputs of different sizes.
    pub fn step(
        &mut self,
        raster: &mut dyn Rasterizer,
        views: &Views<'_>,
        flow: &flow::FlowField,
        mask: &Mask,
        cfg: &ItemConfig,
    ) -> Result<Option<MotionEstimate>> {
        let ((f0, c0), (f1, c1)) = (views.before, views.after);
        let at_t = self.predicted_at(f0.timestamp_s);
        let before = at_t.inverse() * c0;
        let k = f1.intrinsics;
        // The view at t with the segmentation's mask replaces the rendered one kept from the
        // last step. Views are the item's windows.
        self.map
            .keyframes
            .retain(|kf| kf.frame.timestamp_s < f0.timestamp_s);
        let window = Window::around_mask(mask);
        let mut fresh = None;
        if let Some(window) = &window {
            let view = window.frame(f0);
            let new_surface = densify::new_observation_mask(
                raster,
                &self.map.cloud,
                &view,
                &before,
                &cfg.mapping.densify,
            )?;
            // The render's test misses the faces a small item turns to the camera; the pixels
            // no centre lies on (as the ICP pairs them) are new surface too.
            let bare = coverage::bare_surface(
                &self.map.cloud.means,
                &view,
                &before.inverse(),
                cfg.icp.max_depth_gap_m,
            );
            let new_surface = window.paste(
                &intersect(
                    &combine(&new_surface, &bare, |a, b| a || b),
                    &window.crop(mask),
                ),
                k.width,
                k.height,
            );
            // New surface gets anchors; too few left (occlusion, flow failures) and the
            // anchors start over from this view.
            let seeds = if self.anchors.len() < 4 * cfg.min_matches {
                self.anchors.clear();
                mask
            } else {
                &new_surface
            };
            let seeded = anchors::seed(f0, seeds, &before, cfg.match_stride);
            self.anchors.extend(seeded);
            fresh = Some((new_surface, view));
        }
        let Some(motion) = self.follow_anchors(views, flow, cfg) else {
            return Ok(self.missed());
        };
        let predicted = motion.delta;
        // A refinement that moves the item far from the anchors' pose slid off it.
        let near =
            |p: &Pose| (p.translation - predicted.translation).length() <= cfg.max_refinement_m;
        let mut world_from_item = predicted;
        if cfg.icp.iterations > 0 {
            let start = c1.inverse() * predicted;
            let aligned =
                c1 * align_to_depth(&self.map.cloud.means, &f1.depth, &k, start, &cfg.icp);
            if near(&aligned) {
                world_from_item = aligned;
            }
        }
        if cfg.refine_pose {
            let start = world_from_item.inverse() * c1;
            if let Some((window, observed, _)) =
                self.windowed_mask(raster, k, &start, Some(&f1.depth), cfg)?
            {
                let target = Observation::masked(window.frame(f1), observed).frame;
                let mut tracker = CameraTracker::new(cfg.tracking);
                let r = tracker.track(raster, &self.map.cloud, &target, start)?;
                let refined = c1 * r.pose.inverse();
                if r.ok && near(&refined) {
                    world_from_item = refined;
                }
            }
        }
        let delta = world_from_item * at_t.inverse();
        let dt = (f1.timestamp_s - f0.timestamp_s).abs().max(1e-3);
        let moved = (world_from_item.translation - at_t.translation).length();
        if moved > cfg.max_speed_m_s * dt {
            return Ok(self.missed());
        }
        if let (Some(window), Some((fresh, f0))) = (window, fresh) {
            // Only new surface that moves with the item gets Gaussians: the segmentation's
            // mask also takes in what touches the item in depth (a hand, the floor, a patch
            // with wrong flow), and an item that grew over it would move it along.
            let moving = moving_with(
                views,
                flow,
                &fresh,
                (&delta, cfg.ransac.inlier_m),
                cfg.min_confidence,
            )?;
            self.map
                .add_gaussians(&f0, &before, &window.crop(&moving), &cfg.mapping);
            let out = self.render(raster, f0.intrinsics, &before)?;
            self.push_view(&out, &f0, before, window.crop(mask), cfg)?;
        }
        let after = world_from_item.inverse() * c1;
        // The render that gave the mask at t+1 judges its free space too: the cloud has not
        // changed in between.
        if let Some((window, seen, out)) =
            self.windowed_mask(raster, k, &after, Some(&f1.depth), cfg)?
        {
            self.push_view(&out, &window.frame(f1), after, seen, cfg)?;
        }
        self.map.optimize(raster, &cfg.mapping)?;
        let motion = MotionEstimate { delta, ..motion };
        self.still_frames = if Self::is_still(&delta, cfg) {
            self.still_frames + 1
        } else {
            0
        };
        self.missing = 0;
        self.trajectory.push((f1.timestamp_s, world_from_item));
        Ok(Some(motion))
    }

    /// Counts a miss; the anchors start over at the next step.
    fn missed(&mut self) -> Option<MotionEstimate> {
        self.anchors.clear();
        self.missing += 1;
        None
    }

    /// The appearance loss (L_P + L_D, eq. 10) summed over the views the item keeps (t and
    /// t+1 after a step), each on the item's pixels.
    ///
    /// # Errors
    /// A render error.
    pub fn two_view_loss(&self, raster: &mut dyn Rasterizer, cfg: &ItemConfig) -> Result<f64> {
        let mut sum = 0.0;
        for kf in &self.map.keyframes {
            let out = self.render(raster, kf.frame.intrinsics, &kf.pose)?;
            let loss = splat_core::loss::appearance(
                &out.color,
                &out.depth,
                &kf.frame.rgb,
                &kf.frame.depth,
                cfg.mapping.weights,
                kf.static_mask.as_ref(),
            )?;
            sum += loss.value;
        }
        Ok(sum)
    }

    /// Moves the anchors to frame t+1 by the flow and fits `world_from_item` at t+1 to them
    /// (SVD in RANSAC); outlier anchors are dropped. The estimate's `delta` is then the pose
    /// itself. `None` with fewer than `min_matches` inliers.
    fn follow_anchors(
        &mut self,
        views: &Views<'_>,
        flow: &flow::FlowField,
        cfg: &ItemConfig,
    ) -> Option<MotionEstimate> {
        let (f1, c1) = views.after;
        anchors::follow(&mut self.anchors, flow, cfg.min_confidence);
        let (index, points, world) =
            anchors::matches(&self.anchors, &f1.depth, &f1.intrinsics, &c1);
        if points.len() < cfg.min_matches {
            return None;
        }
        let fit = estimate_motion(&points, &world, &cfg.ransac).ok()?;
        // Most anchors of a rigid item move as one; what does not (a person's limb, a patch
        // of background with wrong flow) is missed, and soon lost.
        if fit.inliers < cfg.min_matches
            || (fit.inliers as f64) < cfg.min_inlier_ratio * fit.matches as f64
        {
            return None;
        }
        let keep = inliers(&fit.delta, &points, &world, cfg.ransac.inlier_m);
        self.anchors = keep.iter().map(|&j| self.anchors[index[j]]).collect();
        Some(fit)
    }

    /// Keeps the view as the newest of the (at most `window`) views the appearance is refined
    /// over, with its free space: the pixels off the item's `mask` whose observed surface lies
    /// more than `mask_depth_m` behind what the item renders there. The camera sees past the
    /// item at those pixels, so its Gaussians must not cover them; trained on its own pixels
    /// alone, the item spreads large Gaussians over what lies around it. `out` is the item's
    /// render in that view.
    ///
    /// # Errors
    /// A mask of another size than the frame.
    fn push_view(
        &mut self,
        out: &Render,
        frame: &Frame,
        item_from_camera: Pose,
        mask: Mask,
        cfg: &ItemConfig,
    ) -> Result<()> {
        let rendered = out.normalized_depth(FREE_SPACE_MIN_ALPHA);
        let free = rendered
            .as_slice()
            .iter()
            .zip(frame.depth.as_slice())
            .zip(mask.as_slice())
            .map(|((&r, &d), &m)| !m && r > 0.0 && d > r + cfg.mask_depth_m)
            .collect();
        let (w, h) = mask.size();
        let free_space = Some(Image::from_vec(w, h, free)?);
        let observation = Observation::masked(frame.clone(), mask);
        self.map.keyframes.push(Keyframe {
            pose: item_from_camera,
            frame: observation.frame,
            static_mask: observation.static_mask,
            free_space,
        });
        let excess = self.map.keyframes.len().saturating_sub(2);
        self.map.keyframes.drain(..excess);
        Ok(())
    }
}

/// The pixels an item's render `out` covers (see [`ItemMap::mask`]).
fn render_mask(
    out: &Render,
    depth: Option<&splat_core::DepthImage>,
    cfg: &ItemConfig,
) -> Result<Mask> {
    let rendered = out.normalized_depth(cfg.mask_alpha);
    let (w, h) = out.alpha.size();
    let data = (0..(w * h) as usize)
        .map(|i| {
            let r = rendered.as_slice()[i];
            let near = depth.is_none_or(|d| {
                let d = d.as_slice()[i];
                !(d > 0.0) || (d - r).abs() <= cfg.mask_depth_m
            });
            out.alpha.as_slice()[i] > cfg.mask_alpha && near
        })
        .collect();
    Ok(Image::from_vec(w, h, data)?)
}

/// The pixels set in both masks.
pub(super) fn intersect(a: &Mask, b: &Mask) -> Mask {
    combine(a, b, |a, b| a && b)
}

/// `op` of the two masks, pixel by pixel.
fn combine(a: &Mask, b: &Mask, op: fn(bool, bool) -> bool) -> Mask {
    let (w, h) = a.size();
    let data = a
        .as_slice()
        .iter()
        .zip(b.as_slice())
        .map(|(&a, &b)| op(a, b))
        .collect();
    Image::from_vec(w, h, data).expect("same size")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rigid::test_scene::{Pair, pair, views};
    use splat_core::CpuRasterizer;

    #[test]
    fn a_step_follows_the_box_with_exact_flow() {
        let p = pair(1.0, 1.0 / 30.0);
        let cfg = ItemConfig::default();
        let mut raster = CpuRasterizer;
        let mut item = born(&p, &cfg);
        let m = item
            .step(&mut raster, &views(&p), &p.flow, &p.masks[0], &cfg)
            .unwrap()
            .expect("the box is found");
        assert!(m.inliers > 100, "{m:?}");
        // At the item (its first view's centroid), not at the world origin, where a rotation
        // error has a lever arm.
        let c = item.trajectory[0].1.translation;
        let at_item = (m.delta.transform_point(c) - p.truth.transform_point(c)).length();
        assert!(at_item < 1e-3, "{at_item} m");
        let err = m.delta.inverse() * p.truth;
        assert!(err.angle_rad().to_degrees() < 0.1, "{:?}", err);
        assert!(!ItemMap::is_still(&p.truth, &cfg), "the box moves");
        // The mask at t+1 at the new pose covers the box's true pixels.
        let (hit, seen, truth) = coverage(&item, &p, 1);
        assert!(hit as f64 > 0.85 * truth as f64, "{hit} of {truth}");
        assert!((seen as f64) < 1.15 * truth as f64);
    }

    #[test]
    fn a_step_faster_than_the_speed_limit_is_a_miss() {
        let p = pair(1.0, 1.0 / 30.0);
        // The box's true speed over this pair, at its first view's centroid.
        let cfg = ItemConfig::default();
        let c = born(&p, &cfg).trajectory[0].1.translation;
        let speed = (p.truth.transform_point(c) - c).length() * 30.0;
        assert!(speed > 0.1, "{speed} m/s");
        for (limit, found) in [(1.2 * speed, true), (0.8 * speed, false)] {
            let cfg = ItemConfig {
                max_speed_m_s: limit,
                ..ItemConfig::default()
            };
            let mut item = born(&p, &cfg);
            let step = item
                .step(&mut CpuRasterizer, &views(&p), &p.flow, &p.masks[0], &cfg)
                .unwrap();
            assert_eq!(step.is_some(), found, "limit {limit} m/s, box {speed} m/s");
            assert_eq!(item.missing, usize::from(!found));
        }
    }

    #[test]
    fn a_missed_frame_does_not_leave_the_item_behind() {
        // Frames t0 … t3: found, missed (no confident flow), found again.
        let dt = 1.0 / 30.0;
        let pairs: Vec<Pair> = (0..3).map(|i| pair(1.0 + i as f64 * dt, dt)).collect();
        let cfg = ItemConfig::default();
        let mut raster = CpuRasterizer;
        let mut item = born(&pairs[0], &cfg);
        let mut blind = pairs[1].flow.clone();
        blind.confidences_mut().fill(0.0);
        let flows = [&pairs[0].flow, &blind, &pairs[2].flow];
        let found: Vec<bool> = pairs
            .iter()
            .zip(flows)
            .map(|(p, f)| {
                item.step(&mut raster, &views(p), f, &p.masks[0], &cfg)
                    .unwrap()
                    .is_some()
            })
            .collect();
        assert_eq!(found, [true, false, true]);
        // The true pose at t3 of the item frame born at t0.
        let moved = pairs.iter().fold(Pose::IDENTITY, |m, p| p.truth * m);
        let truth = moved * item.trajectory[0].1;
        let c = item.trajectory[0].1.translation;
        let step = (pairs[2].truth.transform_point(c) - c).length();
        let err = item.world_from_item().inverse() * truth;
        let at_item = (item.world_from_item().translation - truth.translation).length();
        // One frame's motion is what a seed at the stale pose loses; a fraction remains.
        assert!(
            at_item < 0.25 * step,
            "{at_item} m against a step of {step} m"
        );
        let step_deg = pairs[2].truth.angle_rad().to_degrees();
        assert!(
            err.angle_rad().to_degrees() < 0.25 * step_deg,
            "{}° against a step of {step_deg}°",
            err.angle_rad().to_degrees()
        );
    }

    #[test]
    fn the_world_cloud_at_a_time_uses_the_pose_of_then() {
        let p = pair(1.0, 1.0 / 30.0);
        let cfg = ItemConfig::default();
        let mut item = born(&p, &cfg);
        item.step(&mut CpuRasterizer, &views(&p), &p.flow, &p.masks[0], &cfg)
            .unwrap()
            .unwrap();
        let (t0, t1) = (p.frames[0].timestamp_s, p.frames[1].timestamp_s);
        assert!(item.pose_at(t0 - 0.01).is_none());
        assert_eq!(item.pose_at(t0), Some(item.trajectory[0].1));
        assert_eq!(item.pose_at(0.5 * (t0 + t1)), Some(item.trajectory[0].1));
        assert_eq!(item.pose_at(t1 + 5.0), Some(item.world_from_item()));
        let at = item.cloud_at(t0).unwrap();
        let expected = item.trajectory[0]
            .1
            .transform_point(item.cloud().means[0].as_dvec3());
        assert!((at.means[0].as_dvec3() - expected).length() < 1e-5);
    }

    #[test]
    fn the_two_view_refinement_lowers_the_loss() {
        let p = pair(2.0, 1.0 / 30.0);
        let mut raster = CpuRasterizer;
        let frozen = ItemConfig {
            mapping: MappingConfig {
                iterations: 0,
                ..ItemConfig::default().mapping
            },
            ..ItemConfig::default()
        };
        let refined = ItemConfig::default();
        let mut losses = Vec::new();
        for cfg in [frozen, refined] {
            let mut item = born(&p, &cfg);
            item.step(&mut raster, &views(&p), &p.flow, &p.masks[0], &cfg)
                .unwrap()
                .unwrap();
            losses.push(item.two_view_loss(&mut raster, &cfg).unwrap());
        }
        assert!(losses[1] < 0.9 * losses[0], "{losses:?}");
    }

    #[test]
    fn a_still_item_stays_an_item() {
        // The same frame twice: the box does not move between them.
        let p = pair(1.0, 0.0);
        let cfg = ItemConfig::default();
        let mut raster = CpuRasterizer;
        let mut item = born(&p, &cfg);
        for _ in 0..3 {
            let m = item
                .step(&mut raster, &views(&p), &p.flow, &p.masks[0], &cfg)
                .unwrap()
                .expect("found while still");
            assert!(ItemMap::is_still(&m.delta, &cfg), "{m:?}");
        }
        assert_eq!(item.still_frames, 3);
        assert!(!item.is_lost(&cfg));
        // Still, it keeps its pixels: they stay out of the background.
        let (hit, _, truth) = coverage(&item, &p, 0);
        assert!(hit as f64 > 0.85 * truth as f64, "{hit} of {truth}");
    }

    #[test]
    fn an_item_does_not_spread_over_what_the_camera_sees_past_it() {
        // Followed over ten steps, the box's Gaussians rendered over the whole frame: what they
        // cover off the box (beyond its true mask grown by 2 px) is what stage 2 would take
        // for the item where the background is seen.
        let spill = |cfg: &ItemConfig| {
            let mut raster = CpuRasterizer;
            let p = pair(1.0, 1.0 / 30.0);
            let mut item = born(&p, cfg);
            for i in 0..10 {
                let p = pair(1.0 + f64::from(i) / 30.0, 1.0 / 30.0);
                item.step(&mut raster, &views(&p), &p.flow, &p.masks[0], cfg)
                    .unwrap()
                    .expect("the box is found");
            }
            let p = pair(1.0 + 10.0 / 30.0, 1.0 / 30.0);
            let f = &p.frames[0];
            let camera = Camera::from_world_pose(f.intrinsics, item.item_from(&p.cameras[0]));
            let alpha = raster
                .render(item.cloud(), &camera, &RenderOptions::default())
                .unwrap()
                .alpha;
            let near_box = perception::geometric::dilate(&p.masks[0], 2);
            let off = alpha
                .as_slice()
                .iter()
                .zip(near_box.as_slice())
                .filter(|(a, m)| **a >= 0.1 && !**m)
                .count();
            (off, count(&p.masks[0]))
        };
        let without = ItemConfig {
            mapping: MappingConfig {
                free_space_weight: 0.0,
                ..ItemConfig::default().mapping
            },
            ..ItemConfig::default()
        };
        let (off, box_px) = spill(&ItemConfig::default());
        let (off_without, _) = spill(&without);
        // Measured: 0 pixels with the free-space term, 467 (6 % of the box's 7821) without.
        assert!(off * 100 < box_px, "{off} pixels off the box of {box_px}");
        assert!(
            off_without * 100 > 3 * box_px,
            "{off_without} without the term"
        );
    }

    /// The box's item, born from its true mask in the pair's first frame.
    fn born(p: &Pair, cfg: &ItemConfig) -> ItemMap {
        ItemMap::new(
            &mut CpuRasterizer,
            1,
            (&p.frames[0], p.cameras[0]),
            &p.masks[0],
            cfg,
        )
        .unwrap()
        .unwrap()
    }

    /// Of the item's mask in frame `i` at its latest pose: pixels on the box's true mask,
    /// all its pixels, and the true mask's pixels.
    fn coverage(item: &ItemMap, p: &Pair, i: usize) -> (usize, usize, usize) {
        let f = &p.frames[i];
        let seen = item
            .mask(
                &mut CpuRasterizer,
                f.intrinsics,
                &p.cameras[i],
                Some(&f.depth),
                &ItemConfig::default(),
            )
            .unwrap();
        (
            count(&intersect(&seen, &p.masks[i])),
            count(&seen),
            count(&p.masks[i]),
        )
    }

    fn count(m: &Mask) -> usize {
        m.as_slice().iter().filter(|&&b| b).count()
    }
}
