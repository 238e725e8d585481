//! Rolling-shutter rectification by the motion model.
//!
//! The colour cameras of most RGB-D sensors (Kinect v1, Xtion, RealSense's RGB) read their
//! rows out one after the other, so a frame taken while the camera turns is sheared: each row
//! was seen from a slightly different orientation. Direct alignment assumes one pose per frame
//! and is biased by that shear (Kerl et al., ICCV 2015). Here the frame is rectified before
//! it is tracked and mapped: each row is turned back to the orientation of the middle row,
//! by the rotation the constant-velocity motion model predicts over the row's time offset, as
//! a gyroscope-driven rectification would do with a measured rate.
//!
//! Rotation only: over a readout of some 20 ms the camera's translation moves the image by
//! far less than its rotation does at room scale, and a translation would need each pixel's
//! depth to warp by.

use glam::{DMat3, DQuat, DVec3};
use splat_core::{DepthImage, Frame, Image};

/// `frame` as a global-shutter camera would have seen it at the time of its middle row, for a
/// sensor whose first and last rows are read `readout_s` seconds apart (top to bottom) while
/// the camera turns at `angular_velocity` (rad/s, axis-angle rate in the camera frame, the
/// orientation at time `t + s` being the one at `t` turned by `exp(s · angular_velocity)`).
///
/// Colour is sampled bilinearly, the edge pixels standing in where a row turns past the image
/// border; depth is taken from the nearest source pixel (no blend across a silhouette), its
/// point turned with the row, and is 0 (no measurement) where the source lies outside.
pub fn rectify_rolling_shutter(frame: &Frame, angular_velocity: DVec3, readout_s: f64) -> Frame {
    // Nothing to undo: the frame as it is, not resampled.
    if readout_s == 0.0 || angular_velocity == DVec3::ZERO {
        return frame.clone();
    }
    let k = frame.intrinsics;
    let (w, h) = (k.width, k.height);
    let (fx, fy) = (f64::from(k.fx), f64::from(k.fy));
    let (cx, cy) = (f64::from(k.cx), f64::from(k.cy));
    let (max_x, max_y) = (f64::from(w - 1), f64::from(h - 1));
    let mut rgb = Vec::with_capacity((w * h) as usize);
    let mut depth = Vec::with_capacity((w * h) as usize);
    for y in 0..h {
        // Row y is read at s after the middle row; rectified pixels look up where that row saw
        // them: the rectified ray turned by exp(−s ω) into the row's own camera.
        let s = (f64::from(y) / max_y.max(1.0) - 0.5) * readout_s;
        let row_from_mid = DMat3::from_quat(DQuat::from_scaled_axis(-s * angular_velocity));
        let mid_from_row = row_from_mid.transpose();
        for x in 0..w {
            let ray = DVec3::new((f64::from(x) - cx) / fx, (f64::from(y) - cy) / fy, 1.0);
            let seen = row_from_mid * ray;
            let (u, v) = (fx * seen.x / seen.z + cx, fy * seen.y / seen.z + cy);
            rgb.push(bilinear_clamped(
                &frame.rgb,
                u.clamp(0.0, max_x),
                v.clamp(0.0, max_y),
            ));
            depth.push(turned_depth(
                &frame.depth,
                (u, v),
                (fx, fy, cx, cy),
                &mid_from_row,
            ));
        }
    }
    Frame {
        timestamp_s: frame.timestamp_s,
        rgb: Image::from_vec(w, h, rgb).expect("the frame's own size"),
        depth: Image::from_vec(w, h, depth).expect("the frame's own size"),
        intrinsics: k,
    }
}

/// Bilinear colour at (u, v), which lies within the image.
fn bilinear_clamped(img: &Image<[f32; 3]>, u: f64, v: f64) -> [f32; 3] {
    let (w, h) = img.size();
    let (x0, y0) = (u.floor() as u32, v.floor() as u32);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (ax, ay) = ((u - f64::from(x0)) as f32, (v - f64::from(y0)) as f32);
    let (a, b, c, d) = (
        img.get(x0, y0),
        img.get(x1, y0),
        img.get(x0, y1),
        img.get(x1, y1),
    );
    std::array::from_fn(|i| {
        (a[i] * (1.0 - ax) + b[i] * ax) * (1.0 - ay) + (c[i] * (1.0 - ax) + d[i] * ax) * ay
    })
}

/// The depth of the source pixel nearest (u, v), its point turned into the middle row's camera;
/// 0 outside the image or without a measurement.
fn turned_depth(
    depth: &DepthImage,
    (u, v): (f64, f64),
    (fx, fy, cx, cy): (f64, f64, f64, f64),
    mid_from_row: &DMat3,
) -> f32 {
    let (w, h) = depth.size();
    let (x, y) = (u.round(), v.round());
    if !(x >= 0.0 && y >= 0.0 && x < f64::from(w) && y < f64::from(h)) {
        return 0.0;
    }
    let d = f64::from(*depth.get(x as u32, y as u32));
    if d <= 0.0 {
        return 0.0;
    }
    let point = d * DVec3::new((x - cx) / fx, (y - cy) / fy, 1.0);
    (*mid_from_row * point).z as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Quat, Vec3};
    use splat_core::{Camera, CpuRasterizer, GaussianCloud, GaussianInit, Intrinsics, Pose};
    use splat_core::{Rasterizer, RenderOptions};

    /// A wall of Gaussians about 2 m in front of the origin, with a nearer block.
    fn scene() -> GaussianCloud {
        let mut cloud = GaussianCloud::new();
        for i in 0..134 {
            for j in 0..100 {
                let (x, y) = (-2.0 + 0.03 * i as f32, -1.5 + 0.03 * j as f32);
                let near = x.abs() < 0.3 && y.abs() < 0.3;
                cloud.push(GaussianInit {
                    // Slanted, so that overlapping neighbours keep their depth order under
                    // the rows' small turns (a flat wall's ties would flip colours).
                    mean: Vec3::new(x, y, if near { 1.5 } else { 2.0 } + 0.1 * x + 0.07 * y),
                    scale: Vec3::splat(0.04),
                    rotation: Quat::IDENTITY,
                    opacity: 0.99,
                    // Smooth colour, a few pixels per cycle at most: what a resampling
                    // keeps.
                    color: Vec3::new(
                        0.5 + 0.35 * (2.5 * x + 1.3 * y).sin(),
                        0.5 + 0.35 * (1.7 * x - 2.1 * y).cos(),
                        0.5,
                    ),
                });
            }
        }
        cloud
    }

    fn intrinsics() -> Intrinsics {
        Intrinsics::try_new(150.0, 150.0, 79.5, 59.5, 160, 120).unwrap()
    }

    /// The scene seen from `pose`: colour and depth (alpha-normalised).
    fn view(cloud: &GaussianCloud, pose: Pose) -> Frame {
        let out = CpuRasterizer
            .render(
                cloud,
                &Camera::from_world_pose(intrinsics(), pose),
                &RenderOptions::default(),
            )
            .unwrap();
        Frame::try_new(
            0.0,
            out.color.clone(),
            out.normalized_depth(0.5),
            intrinsics(),
        )
        .unwrap()
    }

    /// A rolling-shutter frame whose middle row is seen from `mid`: each row rendered at the
    /// orientation of its own read time.
    fn rolling(cloud: &GaussianCloud, mid: Pose, omega: DVec3, readout_s: f64) -> Frame {
        let (w, h) = (160, 120);
        let mut rgb = Image::new(w, h, [0.0f32; 3]);
        let mut depth = Image::new(w, h, 0.0f32);
        for y in 0..h {
            let s = (f64::from(y) / f64::from(h - 1) - 0.5) * readout_s;
            let turn = Pose::try_new(DQuat::from_scaled_axis(s * omega), DVec3::ZERO).unwrap();
            let row = view(cloud, mid * turn);
            for x in 0..w {
                *rgb.get_mut(x, y) = *row.rgb.get(x, y);
                *depth.get_mut(x, y) = *row.depth.get(x, y);
            }
        }
        Frame::try_new(0.0, rgb, depth, intrinsics()).unwrap()
    }

    /// Mean absolute luminance and depth difference against `truth`, away from the border.
    fn difference(a: &Frame, truth: &Frame) -> (f64, f64) {
        let (mut lum, mut dep, mut n) = (0.0, 0.0, 0usize);
        for y in 8..112 {
            for x in 8..152 {
                let (p, q) = (a.rgb.get(x, y), truth.rgb.get(x, y));
                let (da, dt) = (*a.depth.get(x, y), *truth.depth.get(x, y));
                if da > 0.0 && dt > 0.0 {
                    lum += (0..3).map(|i| f64::from((p[i] - q[i]).abs())).sum::<f64>() / 3.0;
                    dep += f64::from((da - dt).abs());
                    n += 1;
                }
            }
        }
        (lum / n as f64, dep / n as f64)
    }

    #[test]
    fn a_sheared_frame_is_brought_back_to_the_middle_rows_view() {
        let cloud = scene();
        // A pan and a tilt of 60 °/s with a 30 ms readout: the first and last rows are seen
        // 1.8° apart, about 4.7 px at this focal length.
        let omega = DVec3::new(0.5, 0.9, 0.1);
        let readout = 0.03;
        let truth = view(&cloud, Pose::IDENTITY);
        let sheared = rolling(&cloud, Pose::IDENTITY, omega, readout);
        let rectified = rectify_rolling_shutter(&sheared, omega, readout);
        let (lum_before, depth_before) = difference(&sheared, &truth);
        let (lum_after, depth_after) = difference(&rectified, &truth);
        assert!(
            lum_after < 0.2 * lum_before,
            "luminance {lum_before} → {lum_after}"
        );
        assert!(
            depth_after < 0.35 * depth_before,
            "depth {depth_before} → {depth_after} m"
        );
    }

    #[test]
    fn a_still_camera_or_a_global_shutter_leaves_the_frame_as_it_is() {
        let frame = rolling(&scene(), Pose::IDENTITY, DVec3::new(0.5, 0.9, 0.1), 0.03);
        for (omega, readout) in [(DVec3::ZERO, 0.03), (DVec3::new(0.5, 0.9, 0.1), 0.0)] {
            let same = rectify_rolling_shutter(&frame, omega, readout);
            assert_eq!(same.rgb.as_slice(), frame.rgb.as_slice());
            assert_eq!(same.depth.as_slice(), frame.depth.as_slice());
        }
    }

    #[test]
    fn tracking_the_rectified_frame_removes_the_shutters_bias() {
        let cloud = scene();
        let truth =
            Pose::try_new(DQuat::from_rotation_y(0.01), DVec3::new(0.01, -0.005, 0.0)).unwrap();
        let (omega, readout) = (DVec3::new(0.5, 0.9, 0.1), 0.03);
        let sheared = rolling(&cloud, truth, omega, readout);
        let error = |frame: &Frame| {
            let mut tracker = crate::CameraTracker::default();
            let out = tracker
                .track(&mut CpuRasterizer, &cloud, frame, Pose::IDENTITY)
                .unwrap();
            assert!(out.ok);
            let e = truth.inverse() * out.pose;
            (e.translation.length(), e.angle_rad())
        };
        let (t_sheared, r_sheared) = error(&sheared);
        let (t_rectified, r_rectified) = error(&rectify_rolling_shutter(&sheared, omega, readout));
        // For scale: a global-shutter frame at `truth` tracks to 0.8 mm and 0.7 mrad here.
        // The shear's bias: 4.9 mm and 23 mrad. Rectification takes out most of the rotation's
        // and half of the translation's (what it leaves: the rotation-only model, each row's
        // time taken at the rectified row, the nearest depth).
        assert!(
            t_rectified < 0.5 * t_sheared && r_rectified < 0.2 * r_sheared,
            "sheared {t_sheared} m, {r_sheared} rad; rectified {t_rectified} m, {r_rectified} rad"
        );
    }
}
