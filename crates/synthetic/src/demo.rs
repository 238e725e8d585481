//! The embedded default sequence: a procedurally textured room of Gaussians filmed along a
//! smooth handheld-like path, rendered by splat-core (colour and depth), with its exact
//! ground-truth trajectory. It lets `pgslam run` show the system working on a fresh machine
//! with no dataset; it is not a benchmark (the data comes from the renderer the system uses).

use glam::{DQuat, DVec3, Quat, Vec3};
use splat_core::{
    Camera, DepthImage, Frame, GaussianCloud, GaussianInit, Image, Intrinsics, Pose, RenderOptions,
    RgbImage, Twist, render,
};

use datasets::{FrameSource, Trajectory};

/// The demo room: floor, back wall and two side walls, 4 × 3 × 2.5 m.
fn room() -> GaussianCloud {
    let mut rng = fastrand::Rng::with_seed(11);
    let mut c = GaussianCloud::new();
    let step = 0.05f32;
    let mut add = |p: Vec3, color: Vec3| {
        // ±1 cm jitter keeps the splats' depth order stable across views.
        let j = Vec3::new(rng.f32() - 0.5, rng.f32() - 0.5, rng.f32() - 0.5) * 0.02;
        c.push(GaussianInit {
            mean: p + j,
            scale: Vec3::splat(0.03),
            rotation: Quat::IDENTITY,
            opacity: 0.95,
            color,
        });
    };
    let tex = |a: f32, b: f32| {
        Vec3::new(
            0.5 + 0.35 * (a * 9.0).sin() * (b * 7.0).cos(),
            0.5 + 0.35 * (a * 5.0 + b * 11.0).sin(),
            0.5 + 0.3 * (b * 13.0 - a * 3.0).cos(),
        )
    };
    let n = |len: f32| (len / step) as usize;
    for i in 0..n(4.0) {
        for j in 0..n(2.5) {
            let (x, y) = (-2.0 + i as f32 * step, -1.5 + j as f32 * step);
            add(Vec3::new(x, y, 3.0), tex(x, y)); // back wall (z = 3)
        }
    }
    for i in 0..n(3.0) {
        for j in 0..n(2.5) {
            let (z, y) = (i as f32 * step, -1.5 + j as f32 * step);
            add(Vec3::new(-2.0, y, z), tex(z + 3.0, y)); // left wall
            add(Vec3::new(2.0, y, z), tex(z - 3.0, y)); // right wall
        }
    }
    for i in 0..n(4.0) {
        for j in 0..n(3.0) {
            let (x, z) = (-2.0 + i as f32 * step, j as f32 * step);
            add(Vec3::new(x, 1.0, z), tex(x + 7.0, z)); // floor (y down)
        }
    }
    c
}

/// The demo camera path: a slow sideways sweep with a gentle pan and a little shake.
fn path(frames: usize) -> Vec<Pose> {
    (0..frames)
        .map(|i| {
            let t = i as f64 / 30.0;
            let shake = 0.003 * (t * 17.0).sin();
            Pose {
                rotation: DQuat::from_rotation_y(0.15 * (t * 0.8).sin())
                    * DQuat::from_rotation_x(0.05 * (t * 1.1).sin() + shake),
                translation: DVec3::new(
                    0.4 * (t * 0.6).sin(),
                    -0.1 + 0.05 * (t * 0.9).cos(),
                    0.3 + 0.2 * t.sin(),
                ),
            }
        })
        .collect()
}

/// The demo sequence at 320 × 240: frames (rendered lazily) and ground truth.
pub struct DemoRoom {
    cloud: GaussianCloud,
    intrinsics: Intrinsics,
    /// Ground-truth `world_from_camera` of every frame (of its middle row, with a rolling
    /// shutter).
    pub groundtruth: Trajectory,
    /// Time from the first image row to the last, s (0: a global shutter).
    readout_s: f64,
}

/// Rows rendered at one pose by a rolling shutter: 30 bands of a 240-row frame, each read
/// within 0.5 ms of its pose at a 30 ms readout.
const BAND_ROWS: u32 = 8;

impl DemoRoom {
    /// A demo of `frames` frames at 30 Hz.
    pub fn new(frames: usize) -> Self {
        Self::along(path(frames))
    }

    /// The demo room filmed at 30 Hz along any `world_from_camera` path (the room spans
    /// x ∈ [−2, 2], y ∈ [−1.5, 1] (down), z ∈ [0, 3] m; the default path looks along +z).
    pub fn along(path: Vec<Pose>) -> Self {
        let mut groundtruth = Trajectory::default();
        for (i, p) in path.into_iter().enumerate() {
            groundtruth.push(i as f64 / 30.0, p);
        }
        Self {
            cloud: room(),
            intrinsics: Intrinsics::try_new(260.0, 260.0, 159.5, 119.5, 320, 240).expect("valid"),
            groundtruth,
            readout_s: 0.0,
        }
    }

    /// The same frames as a rolling-shutter camera reads them: its rows top to bottom over
    /// `readout_s` seconds, each seen from the path's pose at its own time (interpolated
    /// between the frames' poses, the ground truth being the middle row's; a negative value
    /// reads them bottom to top). For checking `rolling_shutter_readout_s` against a known
    /// readout.
    pub fn with_rolling_shutter(mut self, readout_s: f64) -> Self {
        self.readout_s = readout_s;
        self
    }

    /// The path's pose `s` seconds after frame `i`'s, on the screw motion towards the next
    /// frame's pose (the previous one's before it). There is no neighbour before the first
    /// frame or after the last, so those rows keep the frame's own pose.
    fn pose_after(&self, i: usize, s: f64) -> Pose {
        let (t, p) = (&self.groundtruth.timestamps, &self.groundtruth.poses);
        let j = if s >= 0.0 {
            (i + 1).min(p.len() - 1)
        } else {
            i.saturating_sub(1)
        };
        if j == i {
            return p[i];
        }
        let step = (p[i].inverse() * p[j]).log();
        let f = s / (t[j] - t[i]);
        p[i] * Pose::exp(Twist {
            rho: step.rho * f,
            phi: step.phi * f,
        })
    }

    fn render_at(&self, pose: Pose) -> splat_core::Result<(RgbImage, DepthImage)> {
        let out = render(
            &self.cloud,
            &Camera::from_world_pose(self.intrinsics, pose),
            &RenderOptions::default(),
        )?;
        let depth = out.normalized_depth(0.5);
        Ok((out.color, depth))
    }
}

impl FrameSource for DemoRoom {
    type Error = splat_core::Error;

    fn name(&self) -> String {
        "built-in demo room".into()
    }

    fn len(&self) -> usize {
        self.groundtruth.len()
    }

    /// Renders frame `i` (never fails for the built-in scene).
    fn frame(&self, i: usize) -> splat_core::Result<Frame> {
        let t = self.groundtruth.timestamps[i];
        if self.readout_s == 0.0 {
            let (rgb, depth) = self.render_at(self.groundtruth.poses[i])?;
            return Frame::try_new(t, rgb, depth, self.intrinsics);
        }
        let (w, h) = (self.intrinsics.width, self.intrinsics.height);
        let (mut rgb, mut depth) = (Image::new(w, h, [0.0; 3]), Image::new(w, h, 0.0));
        for start in (0..h).step_by(BAND_ROWS as usize) {
            let end = (start + BAND_ROWS).min(h);
            let middle = f64::from(start + end - 1) / 2.0;
            let s = (middle / f64::from(h - 1) - 0.5) * self.readout_s;
            let (band_rgb, band_depth) = self.render_at(self.pose_after(i, s))?;
            for y in start..end {
                for x in 0..w {
                    *rgb.get_mut(x, y) = *band_rgb.get(x, y);
                    *depth.get_mut(x, y) = *band_depth.get(x, y);
                }
            }
        }
        Frame::try_new(t, rgb, depth, self.intrinsics)
    }

    fn groundtruth(&self) -> Option<&Trajectory> {
        Some(&self.groundtruth)
    }
}
