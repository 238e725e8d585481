//! 3-D–3-D matches of an item between two frames from optical flow and depth (§IV-B2).

use glam::{DVec3, Vec2};
use splat_core::{DepthImage, Intrinsics, Mask, Pose};

use super::Views;
use crate::{Error, Result};

/// The world points of `mask`'s pixels at t (`before`) and where the flow says they are at
/// t+1 (`after`), each back-projected with its own frame's depth and camera
/// (`world_from_camera`). Only every `stride`-th pixel (x and y) with flow confidence ≥
/// `min_confidence` (the forward–backward check leaves 0 where the round trip fails) and
/// depth at both ends is used; the depth at t+1 is read at the nearest pixel, since
/// interpolating across an item's edge would mix it with what lies behind
/// ([`depth_at`]).
///
/// # Errors
/// [`Error::Input`] when the flow, depths, mask and intrinsics differ in size.
pub fn flow_matches(
    flow: &flow::FlowField,
    mask: &Mask,
    depth: (&DepthImage, &DepthImage),
    k: &Intrinsics,
    cameras: (&Pose, &Pose),
    min_confidence: f32,
    stride: u32,
) -> Result<(Vec<DVec3>, Vec<DVec3>)> {
    let (mut before, mut after) = (Vec::new(), Vec::new());
    for_each_match(
        flow,
        mask,
        depth,
        k,
        cameras,
        (min_confidence, stride),
        |_, b, a| {
            before.push(b);
            after.push(a);
        },
    )?;
    Ok((before, after))
}

/// The pixels of `mask` in frame t whose flow match (as [`flow_matches`], every pixel, at the
/// views' depths and cameras) follows the world motion `delta` (t → t+1) within `tol` m: the
/// part of `mask` that moves with an item.
///
/// # Errors
/// As [`flow_matches`].
pub(crate) fn moving_with(
    views: &Views<'_>,
    flow: &flow::FlowField,
    mask: &Mask,
    (delta, tol): (&Pose, f64),
    min_confidence: f32,
) -> Result<Mask> {
    let ((f0, c0), (f1, c1)) = (views.before, views.after);
    let k = f0.intrinsics;
    let mut out = Mask::new(k.width, k.height, false);
    let inside = |b: DVec3, a: DVec3| (delta.transform_point(b) - a).length_squared() <= tol * tol;
    for_each_match(
        flow,
        mask,
        (&f0.depth, &f1.depth),
        &k,
        (&c0, &c1),
        (min_confidence, 1),
        |(x, y), b, a| *out.get_mut(x, y) |= inside(b, a),
    )?;
    Ok(out)
}

/// Calls `f(pixel, before, after)` for each match of [`flow_matches`] (`sampling`: the
/// minimum confidence and the stride).
fn for_each_match(
    flow: &flow::FlowField,
    mask: &Mask,
    depth: (&DepthImage, &DepthImage),
    k: &Intrinsics,
    cameras: (&Pose, &Pose),
    (min_confidence, stride): (f32, u32),
    mut f: impl FnMut((u32, u32), DVec3, DVec3),
) -> Result<()> {
    let size = (k.width, k.height);
    for (what, s) in [
        ("flow", (flow.width(), flow.height())),
        ("mask", mask.size()),
        ("depth at t", depth.0.size()),
        ("depth at t+1", depth.1.size()),
    ] {
        if s != size {
            return Err(Error::Input(format!(
                "item matches: the {what} is {}×{}, the intrinsics {}×{}",
                s.0, s.1, size.0, size.1
            )));
        }
    }
    let stride = stride.max(1) as usize;
    for y in (0..k.height).step_by(stride) {
        for x in (0..k.width).step_by(stride) {
            let d0 = *depth.0.get(x, y);
            if !*mask.get(x, y) || !(d0 > 0.0) || !(flow.confidence(x, y) >= min_confidence) {
                continue;
            }
            let fl = flow.get(x, y);
            let q = Vec2::new(x as f32 + fl[0], y as f32 + fl[1]);
            let Some(d1) = depth_at(depth.1, q) else {
                continue;
            };
            let p = Vec2::new(x as f32, y as f32);
            f(
                (x, y),
                cameras.0.transform_point(k.unproject(p, d0).as_dvec3()),
                cameras.1.transform_point(k.unproject(q, d1).as_dvec3()),
            );
        }
    }
    Ok(())
}

/// The depth at sub-pixel `q`: bilinear where the four neighbours are valid and lie on one
/// surface (within 5 % of each other), else the nearest pixel's, since interpolating across an
/// item's edge would mix it with what lies behind; `None` outside the image or without depth.
pub(crate) fn depth_at(depth: &DepthImage, q: Vec2) -> Option<f32> {
    let (w, h) = depth.size();
    let (u, v) = (q.x.round(), q.y.round());
    if !(u >= 0.0 && v >= 0.0 && u < w as f32 && v < h as f32) {
        return None;
    }
    let nearest = *depth.get(u as u32, v as u32);
    if !(nearest > 0.0) {
        return None;
    }
    let (x0, y0) = (q.x.floor(), q.y.floor());
    if !(x0 >= 0.0 && y0 >= 0.0 && x0 + 1.0 < w as f32 && y0 + 1.0 < h as f32) {
        return Some(nearest);
    }
    let (x0, y0) = (x0 as u32, y0 as u32);
    let d = [
        *depth.get(x0, y0),
        *depth.get(x0 + 1, y0),
        *depth.get(x0, y0 + 1),
        *depth.get(x0 + 1, y0 + 1),
    ];
    let (lo, hi) = d.iter().fold((f32::INFINITY, 0.0f32), |(lo, hi), &z| {
        (lo.min(z), hi.max(z))
    });
    if !(lo > 0.0) || hi - lo > 0.05 * lo {
        return Some(nearest);
    }
    let (fx, fy) = (q.x - x0 as f32, q.y - y0 as f32);
    let top = d[0] + (d[1] - d[0]) * fx;
    let bottom = d[2] + (d[3] - d[2]) * fx;
    Some(top + (bottom - top) * fy)
}

#[cfg(test)]
mod tests {
    use super::*;
    use splat_core::{Image, Twist};

    /// A fronto-parallel plane at 2 m moved by a known motion: the matches map onto each other.
    #[test]
    fn matches_of_a_moved_plane_follow_its_motion() {
        let k = Intrinsics::try_new(400.0, 400.0, 80.0, 60.0, 160, 120).unwrap();
        let depth0 = Image::new(160, 120, 2.0f32);
        let cam0 = Pose::IDENTITY;
        let cam1 = Pose::exp(Twist::from_array([0.01, 0.0, 0.0, 0.0, 0.01, 0.0]));
        // The plane moves 5 cm along x in the world; the camera moves too.
        let motion = Pose::exp(Twist::from_array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0]));
        let cam1_from_world = cam1.inverse();
        let mut uv = Vec::new();
        let mut depth1 = Image::new(160, 120, 0.0f32);
        for y in 0..120 {
            for x in 0..160 {
                let p = k.unproject(Vec2::new(x as f32, y as f32), 2.0).as_dvec3();
                let c1 = cam1_from_world.transform_point(motion.transform_point(p));
                let q = k.project(c1.as_vec3());
                uv.push([q.x - x as f32, q.y - y as f32]);
                let (u, v) = (q.x.round(), q.y.round());
                if u >= 0.0 && v >= 0.0 && u < 160.0 && v < 120.0 {
                    *depth1.get_mut(u as u32, v as u32) = c1.z as f32;
                }
            }
        }
        let flow = flow::FlowField::from_uv(160, 120, uv).unwrap();
        let mask = Mask::new(160, 120, true);
        let (b, a) =
            flow_matches(&flow, &mask, (&depth0, &depth1), &k, (&cam0, &cam1), 0.5, 2).unwrap();
        assert!(b.len() > 3000, "{}", b.len());
        for (b, a) in b.iter().zip(&a) {
            // Depth interpolated on one surface: the plane is matched exactly.
            assert!((motion.transform_point(*b) - *a).length() < 2e-3);
        }
        let small = Mask::new(80, 60, true);
        assert!(
            flow_matches(
                &flow,
                &small,
                (&depth0, &depth1),
                &k,
                (&cam0, &cam1),
                0.5,
                2
            )
            .is_err()
        );
    }

    /// On the synthetic box, a mask of the box and the background around it: only the box's
    /// pixels move with the box's motion.
    #[test]
    fn only_the_pixels_that_move_with_the_item_are_kept() {
        let p = crate::rigid::test_scene::pair(1.0, 1.0 / 30.0);
        let (w, h) = p.masks[0].size();
        // The box's bounding rectangle grown by 20 px.
        let on: Vec<(u32, u32)> = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| *p.masks[0].get(x, y))
            .collect();
        let lo = |v: u32| v.saturating_sub(20);
        let (x0, x1) = on
            .iter()
            .fold((w, 0), |(a, b), &(x, _)| (a.min(x), b.max(x)));
        let (y0, y1) = on
            .iter()
            .fold((h, 0), |(a, b), &(_, y)| (a.min(y), b.max(y)));
        let mut around = Mask::new(w, h, false);
        for y in lo(y0)..(y1 + 20).min(h) {
            for x in lo(x0)..(x1 + 20).min(w) {
                *around.get_mut(x, y) = true;
            }
        }
        let views = crate::rigid::test_scene::views(&p);
        let kept = moving_with(&views, &p.flow, &around, (&p.truth, 0.02), 0.5).unwrap();
        let count = |m: &Mask| m.as_slice().iter().filter(|&&b| b).count();
        let on_box = count(&super::super::item::intersect(&kept, &p.masks[0]));
        let background = count(&around) - count(&p.masks[0]);
        assert!(background > 5000, "{background}");
        // Some background pixels move like the box by chance (flow nearly equal); the box's
        // occluded edge has no confident flow.
        assert!(
            count(&kept) - on_box < background / 50,
            "{} of {background} background pixels kept",
            count(&kept) - on_box
        );
        assert!(
            on_box as f64 > 0.8 * count(&p.masks[0]) as f64,
            "{on_box} of {} box pixels kept",
            count(&p.masks[0])
        );
    }
}
