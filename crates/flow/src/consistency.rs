//! Forward–backward consistency (Sundaram, Brox, Keutzer, ECCV 2010): a pixel's flow is
//! trusted when following it forward and then the backward flow brings it back.

use splat_core::RgbImage;

use crate::{Error, FlowField, OpticalFlow, Result};

/// Thresholds of the round-trip test |f + b|² < α (|f|² + |b|²) + β.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConsistencyConfig {
    /// Relative tolerance α (grows with the motion).
    pub alpha: f32,
    /// Absolute tolerance β (pixels²).
    pub beta: f32,
}

impl Default for ConsistencyConfig {
    fn default() -> Self {
        Self {
            alpha: 0.01,
            beta: 0.5,
        }
    }
}

/// Marks `forward` with confidence 0 where the round trip through `backward` fails or leaves
/// the image; other confidences are kept.
///
/// # Errors
/// When the two fields differ in size.
pub fn mark_inconsistent(
    forward: &mut FlowField,
    backward: &FlowField,
    cfg: &ConsistencyConfig,
) -> Result<()> {
    let (w, h) = (forward.width(), forward.height());
    if (w, h) != (backward.width(), backward.height()) {
        return Err(Error::Size(format!(
            "forward {w}×{h} vs backward {}×{}",
            backward.width(),
            backward.height()
        )));
    }
    for y in 0..h {
        for x in 0..w {
            let f = forward.get(x, y);
            let (tx, ty) = (x as f32 + f[0], y as f32 + f[1]);
            let inside = tx >= 0.0 && ty >= 0.0 && tx <= (w - 1) as f32 && ty <= (h - 1) as f32;
            let ok = inside && {
                let b = backward.sample(tx, ty);
                let d = (f[0] + b[0]).powi(2) + (f[1] + b[1]).powi(2);
                let m = f[0] * f[0] + f[1] * f[1] + b[0] * b[0] + b[1] * b[1];
                d < cfg.alpha * m + cfg.beta
            };
            if !ok {
                let i = (y * w + x) as usize;
                forward.confidences_mut()[i] = 0.0;
            }
        }
    }
    Ok(())
}

/// The flow from `a` to `b` with occluded or inconsistent pixels at confidence 0: computes
/// both directions with `method` and applies [`mark_inconsistent`].
///
/// # Errors
/// The method's errors.
pub fn forward_backward(
    method: &dyn OpticalFlow,
    a: &RgbImage,
    b: &RgbImage,
    cfg: &ConsistencyConfig,
) -> Result<FlowField> {
    let mut forward = method.flow(a, b)?;
    let backward = method.flow(b, a)?;
    mark_inconsistent(&mut forward, &backward, cfg)?;
    Ok(forward)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_round_trip_that_returns_is_kept_and_one_that_does_not_is_marked() {
        let fwd = FlowField::from_uv(8, 4, vec![[2.0, 0.0]; 32]).unwrap();
        let back = FlowField::from_uv(8, 4, vec![[-2.0, 0.0]; 32]).unwrap();
        let mut f = fwd.clone();
        mark_inconsistent(&mut f, &back, &ConsistencyConfig::default()).unwrap();
        // Pixels whose target leaves the image (x + 2 > 7) are marked, the rest kept.
        for x in 0..8 {
            assert_eq!(f.confidence(x, 1), if x <= 5 { 1.0 } else { 0.0 }, "x {x}");
        }
        let wrong = FlowField::from_uv(8, 4, vec![[1.0, 1.0]; 32]).unwrap();
        let mut g = fwd;
        mark_inconsistent(&mut g, &wrong, &ConsistencyConfig::default()).unwrap();
        assert!(g.confidences().iter().all(|c| *c == 0.0));
    }
}
