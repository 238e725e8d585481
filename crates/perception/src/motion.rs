//! Rigid items without a network (§IV-B needs their masks): a pixel belongs to something
//! moving when its observed optical flow disagrees with the flow the camera's own motion
//! induces on a static scene at that pixel's depth. Moving pixels are grouped into item
//! instances by depth-connected components, together with the pixels of items already being
//! tracked (so an item that stops keeps its mask).

use glam::Vec2;
use splat_core::{DepthImage, Image, Intrinsics, Mask, Pose};

use crate::components::{ComponentConfig, depth_components};
use crate::{Class, Error, Instance, Result};

/// Thresholds of the motion test.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionConfig {
    /// A pixel moves when |observed − induced| exceeds this many pixels …
    pub min_residual_px: f32,
    /// … and this fraction of the induced flow's length (pose and depth errors grow with it).
    pub residual_ratio: f32,
    /// Flow below this confidence is not tested.
    pub min_confidence: f32,
    /// How moving pixels become instances.
    pub components: ComponentConfig,
}

impl Default for MotionConfig {
    fn default() -> Self {
        Self {
            min_residual_px: 2.0,
            residual_ratio: 0.15,
            min_confidence: 0.5,
            components: ComponentConfig::default(),
        }
    }
}

/// The flow a static scene would show: pixel p at depth d of this frame seen from the other
/// camera (`other_from_this` maps this camera's points into the other's); `None` without depth
/// or behind the other camera.
pub fn induced_flow(
    depth: &DepthImage,
    k: &Intrinsics,
    other_from_this: &Pose,
) -> Result<Image<Option<[f32; 2]>>> {
    check_size("depth", depth.size(), k)?;
    let w = k.width as usize;
    let data = depth
        .as_slice()
        .iter()
        .enumerate()
        .map(|(i, &d)| {
            if !(d > 0.0 && d.is_finite()) {
                return None;
            }
            let p = Vec2::new((i % w) as f32, (i / w) as f32);
            let q = other_from_this.transform_point(k.unproject(p, d).as_dvec3());
            if !(q.z > 1e-6) {
                return None;
            }
            let p2 = k.project(q.as_vec3());
            Some([p2.x - p.x, p2.y - p.y])
        })
        .collect();
    Ok(Image::from_vec(k.width, k.height, data)?)
}

/// Pixels of this frame whose observed `flow` (to the other frame) disagrees with the
/// camera-induced flow; `exclude` (e.g. person masks) is never marked.
///
/// # Errors
/// [`Error::Input`] when flow, depth, mask and intrinsics differ in size, or the pose is not
/// finite.
pub fn moving_pixels(
    flow: &flow::FlowField,
    depth: &DepthImage,
    k: &Intrinsics,
    other_from_this: &Pose,
    exclude: Option<&Mask>,
    cfg: &MotionConfig,
) -> Result<Mask> {
    check_size("flow", (flow.width(), flow.height()), k)?;
    if let Some(m) = exclude {
        check_size("exclusion mask", m.size(), k)?;
    }
    if !other_from_this.is_finite() {
        return Err(Error::Input(
            "the relative camera pose is not finite".into(),
        ));
    }
    let induced = induced_flow(depth, k, other_from_this)?;
    let data = induced
        .as_slice()
        .iter()
        .enumerate()
        .map(|(i, ind)| {
            let Some([iu, iv]) = ind else { return false };
            if exclude.is_some_and(|m| m.as_slice()[i]) {
                return false;
            }
            if !(flow.confidences()[i] >= cfg.min_confidence) {
                return false;
            }
            let [u, v] = flow.uv()[i];
            let residual = (u - iu).hypot(v - iv);
            residual > cfg.min_residual_px.max(cfg.residual_ratio * iu.hypot(*iv))
        })
        .collect();
    Ok(Image::from_vec(k.width, k.height, data)?)
}

/// Item instances of this frame: depth-connected components of the moving pixels together
/// with `tracked` (masks of items already tracked, in this frame), largest first.
///
/// # Errors
/// As [`moving_pixels`], or a tracked mask of the wrong size.
pub fn segment_items(
    flow: &flow::FlowField,
    depth: &DepthImage,
    k: &Intrinsics,
    other_from_this: &Pose,
    exclude: Option<&Mask>,
    tracked: &[Mask],
    cfg: &MotionConfig,
) -> Result<Vec<Instance>> {
    let mut mask = moving_pixels(flow, depth, k, other_from_this, exclude, cfg)?;
    for t in tracked {
        check_size("tracked item mask", t.size(), k)?;
        for (i, (m, t)) in mask.as_mut_slice().iter_mut().zip(t.as_slice()).enumerate() {
            *m |= *t && !exclude.is_some_and(|e| e.as_slice()[i]);
        }
    }
    Ok(depth_components(&mask, Some(depth), &cfg.components)?
        .into_iter()
        .map(|mask| Instance {
            class: Class::Item,
            mask,
            score: 1.0,
        })
        .collect())
}

fn check_size(what: &str, size: (u32, u32), k: &Intrinsics) -> Result<()> {
    if size != (k.width, k.height) {
        return Err(Error::Input(format!(
            "{what} is {}×{}, the intrinsics {}×{}",
            size.0, size.1, k.width, k.height
        )));
    }
    Ok(())
}
