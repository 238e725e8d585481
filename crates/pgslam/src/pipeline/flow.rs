//! The optical flow between the last tracked frame and the current one, computed once per
//! frame for all that use it (the items' motion, the flow constraint of both tracking
//! stages), and the constraint's residual term (eq. 15–17).

use std::sync::Arc;
use std::time::Instant;

use flow::FlowField;
use glam::Vec3;
use splat_core::{Camera, Frame, GaussianCloud, Mask, Pose, Rasterizer, RenderOptions};
use tracking::{FlowConstraintConfig, FlowTerm, PreviousView};

use super::{Pipeline, PipelineState, Previous};
use crate::Result;

impl Pipeline {
    /// The observed flow from the last tracked frame to `frame`, with occluded or
    /// inconsistent pixels at confidence 0: the precomputed flow when the run has it (`pgslam
    /// run --flow DIR`), else DIS (`[flow] preset`) both ways. `None` without a last tracked
    /// frame.
    pub(super) fn observed_flow(&mut self, frame: &Frame) -> Result<Option<Arc<FlowField>>> {
        let Some(prev) = &self.state.previous else {
            return Ok(None);
        };
        if let Some((t, f)) = &self.frame_flow
            && *t == frame.timestamp_s
        {
            return Ok(Some(Arc::clone(f)));
        }
        let start = Instant::now();
        let k = frame.intrinsics;
        let flow = match &self.precomputed_flow {
            Some(p) => p.flow(prev.frame.timestamp_s, (k.width, k.height))?,
            None => flow::forward_backward(
                &flow::Dis::new(self.config.flow.preset),
                &prev.frame.rgb,
                &frame.rgb,
                &flow::ConsistencyConfig::default(),
            )?,
        };
        let flow = Arc::new(flow);
        self.frame_flow = Some((frame.timestamp_s, Arc::clone(&flow)));
        self.times.flow_ms += start.elapsed().as_secs_f64() * 1e3;
        Ok(Some(flow))
    }
}

/// The flow constraint between the last tracked frame and `frame` (eq. 15–17) with the
/// `observed` flow, linearised about the `model` pose; `None` without a last tracked frame.
///
/// `scene` is what the renderer blends at the last frame's pose (the background, or the
/// background with the foreground as it was then); `motion`, where each of its Gaussians is
/// at `frame`, with the index of the first dynamic one (`None`: all static). A pixel of the
/// last frame is constrained where its flow is confident, where it was not dynamic there
/// unless the dynamic Gaussians carry most of its weight, and where it lands on a pixel
/// `frame` keeps (depth > 0).
///
/// # Errors
/// A render error.
#[allow(clippy::too_many_arguments)]
pub(super) fn flow_term(
    raster: &mut dyn Rasterizer,
    state: &PipelineState,
    cfg: &FlowConstraintConfig,
    observed: &FlowField,
    frame: &Frame,
    scene: &GaussianCloud,
    motion: Option<(&[Option<Vec3>], usize)>,
    model: Pose,
) -> Result<Option<FlowTerm>> {
    let Some(Previous {
        frame: prev,
        pose: prev_pose,
        ..
    }) = &state.previous
    else {
        return Ok(None);
    };
    let render = raster.render(
        scene,
        &Camera::from_world_pose(prev.intrinsics, *prev_pose),
        &RenderOptions {
            top_k: cfg.top_k.max(1),
            ..RenderOptions::default()
        },
    )?;
    let Some(contributors) = render.contributors else {
        return Ok(None);
    };
    let view = PreviousView {
        cloud: scene,
        contributors: &contributors,
        pose: *prev_pose,
        intrinsics: prev.intrinsics,
        next_means: motion.map(|(m, _)| m),
    };
    let first_dynamic = motion.map_or(usize::MAX, |(_, f)| f);
    let carried_by_foreground = |x: u32, y: u32| {
        let (mut fg, mut all) = (0.0, 0.0);
        for (id, w) in contributors.pixel(x, y) {
            all += w;
            if id as usize >= first_dynamic {
                fg += w;
            }
        }
        fg > 0.5 * all
    };
    let (w, h) = frame.depth.size();
    let dynamic: Option<&Mask> = state.untracked.as_ref().filter(|d| d.size() == (w, h));
    Ok(Some(FlowTerm::new(
        &view,
        model,
        |x, y| {
            if observed.confidence(x, y) <= 0.0
                || (dynamic.is_some_and(|d| *d.get(x, y)) && !carried_by_foreground(x, y))
            {
                return None;
            }
            let f = observed.get(x, y);
            let (u, v) = ((x as f32 + f[0]).round(), (y as f32 + f[1]).round());
            let inside = u >= 0.0 && v >= 0.0 && u < w as f32 && v < h as f32;
            (inside && *frame.depth.get(u as u32, v as u32) > 0.0).then_some(f)
        },
        cfg.stride,
        cfg.weight,
        cfg.sigma_px,
    )))
}
