//! Anchors: points of the item's own frame followed through the frames by the optical flow.
//!
//! Chaining frame-to-frame motions ΔM adds each frame's depth noise to the pose for good (a
//! random walk: at 2.6 m the synthetic Kinect's depth is ±1–2 cm per pixel). An anchor keeps
//! the item-frame point it was seeded with, and only its pixel moves with the flow; each
//! frame's pose then comes from the SVD of the fixed item-frame points against that frame's
//! back-projected pixels, so depth noise no longer accumulates (flow error still does, in the
//! anchors' pixels).

use glam::{DVec3, Vec2};
use splat_core::{DepthImage, Frame, Intrinsics, Mask, Pose};

use super::matches::depth_at;

/// An item-frame point and where it is seen in the latest frame.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) struct Anchor {
    /// In the item frame.
    pub(crate) point: DVec3,
    /// Pixel of the latest frame.
    pub(crate) pixel: Vec2,
}

/// Anchors on every `stride`-th pixel of `mask` with depth, at `item_from_camera`.
pub(crate) fn seed(
    frame: &Frame,
    mask: &Mask,
    item_from_camera: &Pose,
    stride: u32,
) -> Vec<Anchor> {
    let k = frame.intrinsics;
    let stride = stride.max(1) as usize;
    let mut out = Vec::new();
    for y in (0..k.height).step_by(stride) {
        for x in (0..k.width).step_by(stride) {
            let d = *frame.depth.get(x, y);
            if *mask.get(x, y) && d > 0.0 {
                let pixel = Vec2::new(x as f32, y as f32);
                let point = item_from_camera.transform_point(k.unproject(pixel, d).as_dvec3());
                out.push(Anchor { point, pixel });
            }
        }
    }
    out
}

/// Moves each anchor's pixel by the flow (bilinear); drops anchors whose flow at their pixel
/// is not confident or that leave the image.
pub(crate) fn follow(anchors: &mut Vec<Anchor>, flow: &flow::FlowField, min_confidence: f32) {
    let (w, h) = (flow.width() as f32, flow.height() as f32);
    anchors.retain_mut(|a| {
        let (x, y) = (a.pixel.x.round(), a.pixel.y.round());
        let inside = x >= 0.0 && y >= 0.0 && x < w && y < h;
        if !(inside && flow.confidence(x as u32, y as u32) >= min_confidence) {
            return false;
        }
        let f = flow.sample(a.pixel.x, a.pixel.y);
        a.pixel += Vec2::new(f[0], f[1]);
        a.pixel.x >= 0.0 && a.pixel.y >= 0.0 && a.pixel.x <= w - 1.0 && a.pixel.y <= h - 1.0
    });
}

/// The anchors seen with depth in a frame: their indices, item-frame points and world points
/// (back-projected at their pixels and moved by `world_from_camera`).
pub(crate) fn matches(
    anchors: &[Anchor],
    depth: &DepthImage,
    k: &Intrinsics,
    world_from_camera: &Pose,
) -> (Vec<usize>, Vec<DVec3>, Vec<DVec3>) {
    let mut out = (Vec::new(), Vec::new(), Vec::new());
    for (i, a) in anchors.iter().enumerate() {
        if let Some(d) = depth_at(depth, a.pixel) {
            out.0.push(i);
            out.1.push(a.point);
            out.2
                .push(world_from_camera.transform_point(k.unproject(a.pixel, d).as_dvec3()));
        }
    }
    out
}
