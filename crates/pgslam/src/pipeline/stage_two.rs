//! Stage 2 of the localisation (eq. 14): once the foreground maps are updated at the stage-1
//! pose, the camera is aligned again from that pose against the background and the
//! foreground together, with the flow constraint of the static (eq. 16) and the dynamic
//! (eq. 17) Gaussians.

use std::time::Instant;

use glam::Vec3;
use splat_core::{Camera, Frame, GaussianCloud, Mask, Pose, RenderOptions};
use tracking::{ResidualTerm, StageTwoOutcome, TrackResult};

use super::flow::flow_term;
use super::{HUMAN_MAX_GAP_S, Pipeline, PipelineState, without};
use crate::Result;

/// Rendered foreground alpha from which a dynamic pixel counts as covered by the foreground
/// maps.
const EXPLAINED_ALPHA: f32 = 0.5;

/// Largest gap between the foreground's rendered depth (normalised by its alpha) and the
/// observed depth, as a fraction of the observed, at which a covered dynamic pixel counts as
/// explained and rejoins stage 2. Why: a person's map, fitted one frame at a time from a
/// detector's mask and a keypoint body fit, covers pixels its geometry does not match (on
/// the Bonn slice, for one, an arm of the body fit laid over the wall), and there its
/// residuals pull the camera towards the map's error. On the Bonn slice about half the covered pixels fail this test at 5 %
/// (docs/tracking.md, "Only the dynamic pixels the foreground explains").
const EXPLAINED_DEPTH_RATIO: f32 = 0.05;

/// What stage 2 did with one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StageTwoReport {
    /// Whether its pose was kept, or which check sent the frame back to stage 1's.
    pub outcome: StageTwoOutcome,
    /// How far stage 2's alignment moved the camera from stage 1's pose (kept or not), m.
    pub correction_m: f64,
    /// … and by what angle, radians.
    pub correction_rad: f64,
}

impl Pipeline {
    /// Stage 2 for `frame` from its accepted stage-1 result; `dynamic` is the frame's dynamic
    /// mask. Returns the pose to keep (stage 2's when it passed its checks, else stage 1's)
    /// and what became of stage 2's.
    pub(super) fn localize_stage_two(
        &mut self,
        frame: &Frame,
        stage_one: TrackResult,
        dynamic: Option<&Mask>,
    ) -> Result<(TrackResult, StageTwoReport)> {
        let start = Instant::now();
        let cfg = self.config.tracking;
        let observed = if cfg.flow_constraint {
            self.observed_flow(frame)?
        } else {
            None
        };
        // The objects as they were at the last frame serve the flow constraint only.
        let then = observed
            .as_ref()
            .and(self.state.previous.as_ref())
            .map(|p| p.frame.timestamp_s);
        let objects = if cfg.foreground {
            self.state.updated_objects(then, frame.timestamp_s)?
        } else {
            Vec::new()
        };
        let mut foreground = GaussianCloud::new();
        for o in &objects {
            foreground.append(&o.now)?;
        }
        let mask = match dynamic {
            Some(d) if !foreground.is_empty() => {
                Some(self.unexplained(d, &foreground, frame, stage_one.pose)?)
            }
            _ => dynamic.cloned(),
        };
        let input = without(frame, mask.as_ref());
        let background = self.state.background.tracking_model();
        let flow = match &observed {
            Some(observed) => {
                // The last frame's pixels: the background and the objects as they were then,
                // each Gaussian moved to where the maps have it now (eq. 16–17).
                let mut scene_then = background.clone().into_owned();
                let mut next: Vec<Option<Vec3>> =
                    background.means.iter().copied().map(Some).collect();
                for o in &objects {
                    let Some(was) = &o.then else { continue };
                    scene_then.append(was)?;
                    if was.len() == o.now.len() {
                        next.extend(o.now.means.iter().copied().map(Some));
                    } else {
                        next.extend(std::iter::repeat_n(None, was.len()));
                    }
                }
                flow_term(
                    self.raster.as_mut(),
                    &self.state,
                    &cfg.flow,
                    observed,
                    &input,
                    &scene_then,
                    Some((&next, background.len())),
                    stage_one.pose,
                )?
            }
            None => None,
        };
        let mut scene = background.into_owned();
        scene.append(&foreground)?;
        let extra: Vec<&dyn ResidualTerm> = flow.iter().map(|f| f as &dyn ResidualTerm).collect();
        let (result, outcome) = self.state.tracker.localize_stage_two(
            self.raster.as_mut(),
            &scene,
            &input,
            &stage_one,
            &extra,
        )?;
        self.times.tracking_ms += start.elapsed().as_secs_f64() * 1e3;
        let correction = stage_one.pose.inverse() * result.pose;
        let report = StageTwoReport {
            outcome,
            correction_m: correction.translation.length(),
            correction_rad: correction.angle_rad(),
        };
        Ok((if result.ok { result } else { stage_one }, report))
    }

    /// The pixels of `dynamic` that the `foreground`, rendered at `pose`, does not explain
    /// ([`explained`]).
    fn unexplained(
        &mut self,
        dynamic: &Mask,
        foreground: &GaussianCloud,
        frame: &Frame,
        pose: Pose,
    ) -> Result<Mask> {
        let render = self.raster.render(
            foreground,
            &Camera::from_world_pose(frame.intrinsics, pose),
            &RenderOptions::default(),
        )?;
        let depth = render.normalized_depth(0.0);
        let mut mask = dynamic.clone();
        let pixels = render.alpha.as_slice().iter().zip(depth.as_slice());
        for ((m, (alpha, depth)), observed) in mask
            .as_mut_slice()
            .iter_mut()
            .zip(pixels)
            .zip(frame.depth.as_slice())
        {
            *m &= !explained(*alpha, *depth, *observed);
        }
        Ok(mask)
    }
}

/// Whether a pixel the foreground renders with `alpha` at (alpha-normalised) `depth` is
/// explained by it where the sensor measured `observed` (0: no measurement, never explained):
/// covered, and at the observed depth.
fn explained(alpha: f32, depth: f32, observed: f32) -> bool {
    alpha >= EXPLAINED_ALPHA
        && observed > 0.0
        && (depth - observed).abs() <= EXPLAINED_DEPTH_RATIO * observed
}

/// A foreground object this frame updated, its Gaussians tagged with its index among them.
struct UpdatedObject {
    /// Its Gaussians now (world).
    now: GaussianCloud,
    /// Its Gaussians at the last tracked frame, when it was mapped then.
    then: Option<GaussianCloud>,
}

impl PipelineState {
    /// The items, then the humans, that the frame at `now` updated (one missed now is left
    /// out: it has moved since its map's state), with their Gaussians at `then`.
    fn updated_objects(&self, then: Option<f64>, now: f64) -> Result<Vec<UpdatedObject>> {
        let mut objects = Vec::new();
        for item in self.items.items() {
            if item.trajectory.last().is_none_or(|(t, _)| *t != now) {
                continue;
            }
            let Some(cloud) = item.cloud_at(now) else {
                continue;
            };
            objects.push(UpdatedObject {
                now: cloud,
                then: then.and_then(|t| item.cloud_at(t)),
            });
        }
        let body = self.humans.body();
        for human in self.humans.humans() {
            let Some(k) = human.state_near(now, 0.0) else {
                continue;
            };
            let was = then
                .and_then(|t| human.state_near(t, HUMAN_MAX_GAP_S))
                .filter(|&j| j != k)
                .map(|j| human.cloud_at_state(body, j))
                .transpose()?;
            objects.push(UpdatedObject {
                now: human.cloud_at_state(body, k)?,
                then: was,
            });
        }
        for (index, o) in objects.iter_mut().enumerate() {
            let tag = index as u32;
            o.now.object_ids.fill(tag);
            if let Some(t) = &mut o.then {
                t.object_ids.fill(tag);
            }
        }
        Ok(objects)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_covered_pixel_is_explained_only_at_the_observed_depth() {
        // Rendered at 2 m with alpha 0.8.
        assert!(explained(0.8, 2.0, 2.0));
        assert!(explained(0.8, 2.0, 2.09), "within 5 % of 2.09 m");
        assert!(
            !explained(0.8, 2.0, 2.2),
            "the wall 20 cm behind the render"
        );
        assert!(!explained(0.8, 2.0, 1.8), "something in front of it");
        assert!(!explained(0.8, 2.0, 0.0), "no measurement");
        assert!(!explained(0.4, 2.0, 2.0), "covered too thinly");
    }
}
