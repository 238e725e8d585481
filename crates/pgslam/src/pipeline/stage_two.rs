//! Stage 2 of the localisation (eq. 14): once the foreground maps are updated at the stage-1
//! pose, the camera is aligned again from that pose against the background and the
//! foreground together, with the flow constraint of the static (eq. 16) and the dynamic
//! (eq. 17) Gaussians.

use std::borrow::Cow;
use std::time::Instant;

use glam::Vec3;
use splat_core::{Camera, Frame, GaussianCloud, Mask, Pose, RenderOptions};
use tracking::{ResidualTerm, TrackResult};

use super::flow::flow_term;
use super::{HUMAN_MAX_GAP_S, Pipeline, PipelineState, without};
use crate::Result;

/// Rendered foreground alpha from which a dynamic pixel counts as explained by the
/// foreground maps, and rejoins stage 2.
const EXPLAINED_ALPHA: f32 = 0.5;

impl Pipeline {
    /// Stage 2 for `frame` from its accepted stage-1 result; `dynamic` is the frame's dynamic
    /// mask. Returns the pose to keep: stage 2's when it passed the inlier check, else stage
    /// 1's.
    pub(super) fn localize_stage_two(
        &mut self,
        frame: &Frame,
        stage_one: TrackResult,
        dynamic: Option<&Mask>,
    ) -> Result<TrackResult> {
        let start = Instant::now();
        let cfg = self.config.tracking;
        let observed = if cfg.flow_constraint {
            self.observed_flow(frame)?
        } else {
            None
        };
        let t_now = frame.timestamp_s;
        let foreground = if cfg.foreground {
            self.state.foreground_at(t_now)?
        } else {
            GaussianCloud::new()
        };
        let mask = match dynamic {
            Some(d) if !foreground.is_empty() => {
                Some(self.unexplained(d, &foreground, frame, stage_one.pose)?)
            }
            _ => dynamic.cloned(),
        };
        let input = without(frame, mask.as_ref());
        let background = self.state.background.tracking_model();
        // The flow of the last frame's pixels: its background and, with the foreground, its
        // foreground as it was then, moved to where the maps have it now.
        let flow = match (&self.state.previous, &observed) {
            (Some(prev), Some(observed)) => {
                let (then, motion) = if cfg.foreground {
                    let (s, m) =
                        self.state
                            .moving_scene(&background, prev.frame.timestamp_s, t_now)?;
                    (Cow::Owned(s), Some(m))
                } else {
                    (Cow::Borrowed(&*background), None)
                };
                let first_dynamic = background.len();
                flow_term(
                    self.raster.as_mut(),
                    &self.state,
                    &cfg.flow,
                    observed,
                    &input,
                    &then,
                    motion.as_deref().map(|m| (m, first_dynamic)),
                    stage_one.pose,
                )?
            }
            _ => None,
        };
        let mut scene = background.into_owned();
        scene.append(&foreground)?;
        let extra: Vec<&dyn ResidualTerm> = flow.iter().map(|f| f as &dyn ResidualTerm).collect();
        let result = self.state.tracker.localize_stage_two(
            self.raster.as_mut(),
            &scene,
            &input,
            stage_one.pose,
            &extra,
        )?;
        self.times.tracking_ms += start.elapsed().as_secs_f64() * 1e3;
        Ok(if result.ok { result } else { stage_one })
    }

    /// The pixels of `dynamic` that the `foreground`, rendered at `pose`, does not cover.
    fn unexplained(
        &mut self,
        dynamic: &Mask,
        foreground: &GaussianCloud,
        frame: &Frame,
        pose: Pose,
    ) -> Result<Mask> {
        let alpha = self
            .raster
            .render(
                foreground,
                &Camera::from_world_pose(frame.intrinsics, pose),
                &RenderOptions::default(),
            )?
            .alpha;
        let mut mask = dynamic.clone();
        for (m, a) in mask.as_mut_slice().iter_mut().zip(alpha.as_slice()) {
            *m &= *a < EXPLAINED_ALPHA;
        }
        Ok(mask)
    }
}

impl PipelineState {
    /// The `background` and the foreground as they were at `then`, with each Gaussian's
    /// centre at `now`: the background's where they were, an item's moved by its pose at
    /// `now`, a human's from its body state at `now` (`None` for a human with no state
    /// then: its motion is unknown). Foreground Gaussians come after the background's.
    pub(super) fn moving_scene(
        &self,
        background: &GaussianCloud,
        then: f64,
        now: f64,
    ) -> Result<(GaussianCloud, Vec<Option<Vec3>>)> {
        let mut scene = background.clone();
        let mut next: Vec<Option<Vec3>> = background.means.iter().copied().map(Some).collect();
        for item in self.items.items() {
            let (Some(a), Some(b)) = (item.cloud_at(then), item.cloud_at(now)) else {
                continue;
            };
            scene.append(&a)?;
            next.extend(b.means.iter().copied().map(Some));
        }
        let body = self.humans.body();
        for human in self.humans.humans() {
            let Some(k) = human.state_near(then, HUMAN_MAX_GAP_S) else {
                continue;
            };
            let a = human.cloud_at_state(body, k)?;
            let b = match human.state_near(now, HUMAN_MAX_GAP_S).filter(|&j| j != k) {
                Some(j) => Some(human.cloud_at_state(body, j)?),
                None => None,
            };
            match b.filter(|b| b.len() == a.len()) {
                Some(b) => next.extend(b.means.iter().copied().map(Some)),
                None => next.extend(std::iter::repeat_n(None, a.len())),
            }
            scene.append(&a)?;
        }
        Ok((scene, next))
    }
}
