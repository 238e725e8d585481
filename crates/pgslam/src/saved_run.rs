//! A finished or interrupted run read back from its folder, to render it again without
//! re-running it (`pgslam render`).
//!
//! What it reads is the run's last `checkpoint.bin`: background local maps with their
//! corrections, the rigid items with their poses over time, the keyframes and the trajectory.
//! A complete run writes one at its end, an interrupted one when it stops, so the render is of
//! the run's last state (with `--checkpoint-every 0` there is none, and this says so).

use std::path::Path;

use datasets::Trajectory;
use glam::DVec3;
use splat_core::{Intrinsics, Pose, Rasterizer, Render};

use crate::checkpoint::Checkpoint;
use crate::pipeline::PipelineState;
use crate::{Backend, Error, Result};

/// How far outside the run's time span a requested time may lie, seconds: a rounded
/// timestamp at either end still names the first or last frame.
const TIME_SLACK_S: f64 = 0.05;

/// A run read back from its folder.
pub struct SavedRun {
    state: PipelineState,
    raster: Box<dyn Rasterizer>,
}

/// One keyframe rendered again from its pose, against its input image.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct KeyframeQuality {
    /// The keyframe's timestamp, seconds.
    pub timestamp_s: f64,
    /// PSNR over all pixels, dB.
    pub psnr_db: f64,
    /// PSNR over the static pixels (what the background map is meant to explain), dB;
    /// `None` for a keyframe with no static pixel.
    pub psnr_static_db: Option<f64>,
    /// SSIM over all pixels.
    pub ssim: f64,
    /// SSIM over the static pixels; `None` for a keyframe with no static pixel.
    pub ssim_static: Option<f64>,
}

impl SavedRun {
    /// Reads the run in `dir`, rendering on `backend` (default: the run's own).
    ///
    /// # Errors
    /// [`Error::Checkpoint`] when the folder has no readable state (no run, a run with
    /// `--checkpoint-every 0`, another format version, corrupt), or the backend cannot be
    /// opened.
    pub fn open(dir: &Path, backend: Option<Backend>) -> Result<Self> {
        let ck = Checkpoint::load(dir)?;
        if ck.pipeline.trajectory().is_empty() {
            return Err(Error::Checkpoint {
                path: dir.join(crate::checkpoint::FILE),
                reason: "holds no processed frame to render".into(),
            });
        }
        Ok(Self {
            raster: backend.unwrap_or(ck.config.backend).open()?,
            state: ck.pipeline,
        })
    }

    /// The run's estimated `world_from_camera` poses (corrected), one per processed frame.
    pub fn trajectory(&self) -> &Trajectory {
        self.state.trajectory()
    }

    /// The processed frame nearest to `t_s`: its timestamp and estimated pose.
    ///
    /// # Errors
    /// [`Error::NotInRun`] when `t_s` lies outside the run's time span (beyond a 0.05 s
    /// slack).
    pub fn frame_at(&self, t_s: f64) -> Result<(f64, Pose)> {
        let traj = self.trajectory();
        let (first, last) = (traj.timestamps[0], traj.timestamps[traj.len() - 1]);
        if !(t_s >= first - TIME_SLACK_S && t_s <= last + TIME_SLACK_S) {
            return Err(Error::NotInRun(format!(
                "time {t_s} is outside the run's processed frames, {first:.6} to {last:.6} s"
            )));
        }
        let i = (0..traj.len())
            .min_by(|&a, &b| {
                (traj.timestamps[a] - t_s)
                    .abs()
                    .total_cmp(&(traj.timestamps[b] - t_s).abs())
            })
            .expect("a saved run has a frame");
        Ok((traj.timestamps[i], traj.poses[i]))
    }

    /// The camera the run processed its frames with (processing resolution).
    pub fn intrinsics(&self) -> Intrinsics {
        self.state
            .intrinsics()
            .expect("a run with a frame has a keyframe")
    }

    /// Background and rigid items as they were at `t_s`, seen from `world_from_camera`
    /// with the run's camera.
    ///
    /// # Errors
    /// A render error.
    pub fn render(&mut self, t_s: f64, world_from_camera: Pose) -> Result<Render> {
        let intrinsics = self.intrinsics();
        self.state
            .render_scene(self.raster.as_mut(), t_s, world_from_camera, &intrinsics)
    }

    /// The foreground (rigid items and humans) as it was at `t_s`, in the world frame.
    ///
    /// # Errors
    /// A body model that cannot be posed.
    pub fn foreground_at(&self, t_s: f64) -> Result<splat_core::GaussianCloud> {
        self.state.foreground_at(t_s)
    }

    /// Poses the humans with `body` (the SMPL model the run was given with `--body`) instead
    /// of OpenBody.
    pub fn with_body_model(mut self, body: std::sync::Arc<smpl::BodyModel>) -> Self {
        self.state.set_body_model(body);
        self
    }

    /// Every keyframe rendered again (background and items at its time) from its pose,
    /// against its input image.
    ///
    /// # Errors
    /// A render error.
    pub fn keyframe_quality(&mut self) -> Result<Vec<KeyframeQuality>> {
        let mut out = Vec::new();
        for kf in self.state.keyframes() {
            let t = kf.frame.timestamp_s;
            let view =
                self.state
                    .render_scene(self.raster.as_mut(), t, kf.pose, &kf.frame.intrinsics)?;
            let mask = crate::pipeline::static_pixels(kf);
            out.push(KeyframeQuality {
                timestamp_s: t,
                psnr_db: eval::psnr(&view.color, &kf.frame.rgb, None)?,
                psnr_static_db: mask
                    .map(|m| eval::psnr(&view.color, &kf.frame.rgb, m))
                    .transpose()?,
                ssim: eval::ssim(&view.color, &kf.frame.rgb, None)?,
                ssim_static: mask
                    .map(|m| eval::ssim(&view.color, &kf.frame.rgb, m))
                    .transpose()?,
            });
        }
        Ok(out)
    }
}

/// `world_from_camera` moved `degrees` along a circle around the point `distance_m` ahead of
/// the camera, about the camera's own vertical (image-down) axis, still looking at that point:
/// a small orbit that shows the map from beside the estimated view.
pub fn orbit(world_from_camera: &Pose, distance_m: f64, degrees: f64) -> Pose {
    let r = world_from_camera.rotation;
    let pivot = world_from_camera.transform_point(DVec3::new(0.0, 0.0, distance_m));
    let turn = glam::DQuat::from_axis_angle(r * DVec3::Y, degrees.to_radians());
    Pose {
        rotation: (turn * r).normalize(),
        translation: pivot + turn * (world_from_camera.translation - pivot),
    }
}

/// The median rendered depth of the valid pixels of `view`, metres (`None`: nothing rendered).
pub fn median_depth(view: &Render) -> Option<f64> {
    let mut d: Vec<f32> = (0..view.depth.size().1)
        .flat_map(|y| (0..view.depth.size().0).map(move |x| (x, y)))
        .filter(|&(x, y)| *view.alpha.get(x, y) > 0.5)
        .map(|(x, y)| view.depth.get(x, y) / view.alpha.get(x, y))
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect();
    if d.is_empty() {
        return None;
    }
    let mid = d.len() / 2;
    let (_, m, _) = d.select_nth_unstable_by(mid, f32::total_cmp);
    Some(f64::from(*m))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_orbit_keeps_the_pivot_ahead_at_the_same_distance() {
        let pose = Pose {
            rotation: glam::DQuat::from_rotation_x(0.3),
            translation: DVec3::new(1.0, -2.0, 0.5),
        };
        let pivot = pose.transform_point(DVec3::new(0.0, 0.0, 2.0));
        let moved = orbit(&pose, 2.0, 15.0);
        let seen = moved.inverse().transform_point(pivot);
        assert!(
            (seen - DVec3::new(0.0, 0.0, 2.0)).length() < 1e-12,
            "{seen}"
        );
        let turned = (moved.translation - pose.translation).length();
        let chord = 2.0 * 2.0 * (7.5f64).to_radians().sin();
        assert!((turned - chord).abs() < 1e-12);
        assert!(
            orbit(&pose, 2.0, 0.0)
                .translation
                .distance(pose.translation)
                < 1e-12
        );
    }
}
