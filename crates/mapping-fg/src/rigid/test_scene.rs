//! The synthetic `moving_box` frames the tests of this module share.

use splat_core::{Frame, Image, Intrinsics, Mask, Pose};
use synthetic::{Scene, ScenePreset};

use super::Views;

/// Frames t and t+1 of the synthetic `moving_box` at 320×240, the box's masks (instance 1),
/// the exact flow, and its true world motion ΔM.
pub(crate) struct Pair {
    pub(crate) frames: [Frame; 2],
    pub(crate) cameras: [Pose; 2],
    pub(crate) masks: [Mask; 2],
    pub(crate) flow: flow::FlowField,
    pub(crate) truth: Pose,
}

pub(crate) fn pair(t0: f64, dt: f64) -> Pair {
    let scene = Scene::preset(ScenePreset::MovingBox, 7);
    let k = Intrinsics::try_new(260.0, 260.0, 159.5, 119.5, 320, 240).unwrap();
    let s = [scene.state(t0).unwrap(), scene.state(t0 + dt).unwrap()];
    let r = [scene.render(&k, &s[0]), scene.render(&k, &s[1])];
    let frame = |i: usize| {
        let rgb = Image::from_vec(320, 240, r[i].color.clone()).unwrap();
        let depth = r[i]
            .depth
            .iter()
            .map(|&d| if d.is_finite() { d as f32 } else { 0.0 })
            .collect();
        let depth = Image::from_vec(320, 240, depth).unwrap();
        Frame::try_new(s[i].t, rgb, depth, k).unwrap()
    };
    let mask = |i: usize| {
        let m = r[i].instance.iter().map(|&id| id == 1).collect();
        Image::from_vec(320, 240, m).unwrap()
    };
    let exact = scene.flow(&k, &r[0], &s[1], &r[1]);
    let mut flow = flow::FlowField::from_uv(320, 240, exact.uv).unwrap();
    for (c, &o) in flow.confidences_mut().iter_mut().zip(&exact.occluded) {
        *c = if o { 0.0 } else { 1.0 };
    }
    Pair {
        frames: [frame(0), frame(1)],
        cameras: [s[0].camera, s[1].camera],
        masks: [mask(0), mask(1)],
        flow,
        truth: s[1].items[0] * s[0].items[0].inverse(),
    }
}

pub(crate) fn views(p: &Pair) -> Views<'_> {
    Views {
        before: (&p.frames[0], p.cameras[0]),
        after: (&p.frames[1], p.cameras[1]),
    }
}
