//! Depth-aware connected components: how a network's or a motion test's pixel mask becomes
//! instances. Two 4-neighbours belong together when both are in the mask and their depths do
//! not jump (a person in front of another, an item in front of the wall, split apart); a pixel
//! without depth joins its neighbours, so sensor holes do not cut an instance in two.

use splat_core::{DepthImage, Image, Mask};

use crate::{Error, Result};

/// How masks are split and cleaned.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ComponentConfig {
    /// Neighbours with valid depths d₁, d₂ are connected when |d₁ − d₂| ≤ ratio · min(d₁, d₂).
    pub depth_jump_ratio: f32,
    /// Pixels whose depth is further than this (m) from their component's median depth are
    /// removed: the background a mask's edge bleeds onto.
    pub depth_outlier_m: f32,
    /// Components smaller than this fraction of the frame are dropped.
    pub min_area_fraction: f32,
}

impl Default for ComponentConfig {
    fn default() -> Self {
        Self {
            depth_jump_ratio: 0.05,
            depth_outlier_m: 0.4,
            min_area_fraction: 0.003,
        }
    }
}

/// The components of `mask`, cleaned and largest first.
///
/// # Errors
/// [`Error::Input`] when `depth` is not the mask's size.
pub fn depth_components(
    mask: &Mask,
    depth: Option<&DepthImage>,
    cfg: &ComponentConfig,
) -> Result<Vec<Mask>> {
    let (w, h) = mask.size();
    if let Some(d) = depth {
        if d.size() != (w, h) {
            return Err(Error::Input(format!(
                "depth {:?} and mask {:?} differ in size",
                d.size(),
                (w, h)
            )));
        }
    }
    let d = |i: usize| depth.map_or(0.0, |d| d.as_slice()[i]);
    let joined = |a: usize, b: usize| {
        let (da, db) = (d(a), d(b));
        !(da > 0.0 && db > 0.0) || (da - db).abs() <= cfg.depth_jump_ratio * da.min(db)
    };
    let (wu, hu) = (w as usize, h as usize);
    let m = mask.as_slice();
    let mut label = vec![u32::MAX; wu * hu];
    let mut components: Vec<Vec<usize>> = Vec::new();
    let mut stack = Vec::new();
    for seed in 0..wu * hu {
        if !m[seed] || label[seed] != u32::MAX {
            continue;
        }
        let id = components.len() as u32;
        let mut pixels = vec![seed];
        label[seed] = id;
        stack.push(seed);
        while let Some(p) = stack.pop() {
            let (x, y) = (p % wu, p / wu);
            let neighbours = [
                (x > 0).then(|| p - 1),
                (x + 1 < wu).then(|| p + 1),
                (y > 0).then(|| p - wu),
                (y + 1 < hu).then(|| p + wu),
            ];
            for q in neighbours.into_iter().flatten() {
                if m[q] && label[q] == u32::MAX && joined(p, q) {
                    label[q] = id;
                    pixels.push(q);
                    stack.push(q);
                }
            }
        }
        components.push(pixels);
    }
    let min_area = (cfg.min_area_fraction * (wu * hu) as f32).ceil() as usize;
    let mut out: Vec<Vec<usize>> = components
        .into_iter()
        .map(|px| remove_depth_outliers(px, &d, cfg.depth_outlier_m))
        .filter(|px| px.len() >= min_area.max(1))
        .collect();
    out.sort_by_key(|px| std::cmp::Reverse(px.len()));
    Ok(out
        .into_iter()
        .map(|px| {
            let mut mask = Image::new(w, h, false);
            for p in px {
                mask.as_mut_slice()[p] = true;
            }
            mask
        })
        .collect())
}

/// Drops pixels whose valid depth is more than `limit` from the component's median.
fn remove_depth_outliers(pixels: Vec<usize>, d: &impl Fn(usize) -> f32, limit: f32) -> Vec<usize> {
    let mut depths: Vec<f32> = pixels.iter().map(|&p| d(p)).filter(|&z| z > 0.0).collect();
    if depths.is_empty() {
        return pixels;
    }
    let mid = depths.len() / 2;
    let median = *depths.select_nth_unstable_by(mid, f32::total_cmp).1;
    pixels
        .into_iter()
        .filter(|&p| {
            let z = d(p);
            !(z > 0.0) || (z - median).abs() <= limit
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two 10×10 squares side by side on a 40×20 frame: the left at 1 m, the right at 2 m,
    /// touching; a depth hole inside the left one; a 2-pixel speck.
    fn scene() -> (Mask, DepthImage) {
        let (w, h) = (40u32, 20u32);
        let mut mask = Image::new(w, h, false);
        let mut depth = Image::new(w, h, 3.0f32);
        for y in 5..15 {
            for x in 5..25 {
                *mask.get_mut(x, y) = true;
                *depth.get_mut(x, y) = if x < 15 { 1.0 } else { 2.0 };
            }
        }
        *depth.get_mut(8, 8) = 0.0;
        *mask.get_mut(35, 2) = true;
        *mask.get_mut(36, 2) = true;
        (mask, depth)
    }

    #[test]
    fn a_depth_jump_splits_a_mask_and_holes_do_not() {
        let (mask, depth) = scene();
        let cfg = ComponentConfig {
            min_area_fraction: 0.01,
            ..ComponentConfig::default()
        };
        let parts = depth_components(&mask, Some(&depth), &cfg).unwrap();
        assert_eq!(parts.len(), 2, "speck dropped, squares apart");
        let areas: Vec<usize> = parts.iter().map(crate::area).collect();
        assert_eq!(areas, vec![100, 100]);
        assert!(*parts.iter().find(|p| *p.get(8, 8)).unwrap().get(5, 5));
        // Without depth the squares are one component.
        let one = depth_components(&mask, None, &cfg).unwrap();
        assert_eq!(one.len(), 1);
        assert_eq!(crate::area(&one[0]), 200);
    }

    #[test]
    fn edge_pixels_on_the_background_are_removed() {
        let (mut mask, mut depth) = scene();
        // A bleed column left of the near square: no depth except one pixel that sees the
        // wall at 3 m, which joins through the holes and must then go.
        for y in 5..15 {
            *mask.get_mut(4, y) = true;
            *depth.get_mut(4, y) = 0.0;
        }
        *depth.get_mut(4, 10) = 3.0;
        let parts = depth_components(&mask, Some(&depth), &ComponentConfig::default()).unwrap();
        let near = parts.iter().find(|p| *p.get(5, 5)).unwrap();
        assert!(!*near.get(4, 10), "wall pixel kept");
        assert!(*near.get(4, 9), "hole pixel removed");
    }

    #[test]
    fn a_depth_of_another_size_is_an_error() {
        let (mask, _) = scene();
        let depth = Image::new(4, 4, 1.0f32);
        assert!(depth_components(&mask, Some(&depth), &ComponentConfig::default()).is_err());
    }
}
