//! A run's rigid items: which instance mask of frame t is which item, births, and the step of
//! every item to frame t+1.

use splat_core::{Mask, Pose, Rasterizer};

use super::{ItemConfig, ItemMap, Views};
use crate::Result;

/// What one update did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ItemUpdate {
    /// Items born from instances no item explained.
    pub born: usize,
    /// Items whose motion to t+1 was estimated.
    pub moved: usize,
    /// Items missed this frame.
    pub missed: usize,
}

/// The rigid items of a run.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Items {
    items: Vec<ItemMap>,
}

/// An instance is an item's when this fraction of the item's mask at t lies inside it.
const MIN_OVERLAP: f64 = 0.3;

impl Items {
    /// No items yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Every item ever born, lost ones included, in order of birth.
    pub fn items(&self) -> &[ItemMap] {
        &self.items
    }

    /// The masks, seen by `camera`, of the items not lost, at their latest poses (see
    /// [`ItemMap::mask`]); `depth`, when given, keeps only pixels where the item is what is
    /// observed.
    ///
    /// # Errors
    /// A render error.
    pub fn masks(
        &self,
        raster: &mut dyn Rasterizer,
        k: splat_core::Intrinsics,
        camera: &Pose,
        depth: Option<&splat_core::DepthImage>,
        cfg: &ItemConfig,
    ) -> Result<Vec<(u32, Mask)>> {
        self.items
            .iter()
            .filter(|i| !i.is_lost(cfg))
            .map(|i| Ok((i.id, i.mask(raster, k, camera, depth, cfg)?)))
            .collect()
    }

    /// Steps every item from t to t+1. `instances` are frame t's item masks (motion
    /// segmentation, which includes the items already tracked). Each item takes the instance
    /// that covers most of its own mask at t (at least [`MIN_OVERLAP`]); an item no instance
    /// covers uses its rendered mask. An instance no item takes begins an item when
    /// - it has `min_pixels`,
    /// - at least half of it lies in `unexplained` when given (frame t's pixels that disagree
    ///   with the background map: something that moved there does; a patch of background
    ///   whose flow was wrong does not),
    /// - its first motion exceeds `birth_translation_m` or `birth_rotation_deg` and explains
    ///   `min_inlier_ratio` of its matches (wrong flow is not one rigid motion).
    ///
    /// # Errors
    /// A render error, or inputs of different sizes.
    pub fn update(
        &mut self,
        raster: &mut dyn Rasterizer,
        views: &Views<'_>,
        flow: &flow::FlowField,
        instances: &[Mask],
        unexplained: Option<&Mask>,
        cfg: &ItemConfig,
    ) -> Result<ItemUpdate> {
        let (f0, c0) = views.before;
        let k = f0.intrinsics;
        let mut taken = vec![false; instances.len()];
        let mut report = ItemUpdate::default();
        for item in self.items.iter_mut().filter(|i| !i.is_lost(cfg)) {
            let own = item.mask(raster, k, &c0, Some(&f0.depth), cfg)?;
            let area = count(&own);
            let best = instances
                .iter()
                .enumerate()
                .filter(|(j, _)| !taken[*j])
                .map(|(j, m)| (j, overlap(&own, m)))
                .max_by_key(|&(_, o)| o);
            let mask = match best {
                Some((j, o)) if area > 0 && o as f64 >= MIN_OVERLAP * area as f64 => {
                    taken[j] = true;
                    &instances[j]
                }
                _ => &own,
            };
            match item.step(raster, views, flow, mask, cfg)? {
                Some(_) => report.moved += 1,
                None => report.missed += 1,
            }
        }
        for (j, m) in instances.iter().enumerate() {
            let area = count(m);
            let supported = unexplained.is_none_or(|u| 2 * overlap(m, u) >= area);
            if taken[j] || area < cfg.min_pixels || !supported || self.active(cfg) >= cfg.max_items
            {
                continue;
            }
            let first = ItemMap::motion(views, flow, m, cfg)?;
            let rigid = |e: &super::MotionEstimate| {
                let moves = e.delta.translation.length() > cfg.birth_translation_m
                    || e.delta.angle_rad().to_degrees() > cfg.birth_rotation_deg;
                moves && e.inliers as f64 >= cfg.min_inlier_ratio * e.matches as f64
            };
            if !first.as_ref().is_some_and(rigid) {
                continue;
            }
            let id = self.items.len() as u32 + 1;
            let Some(mut item) = ItemMap::new(raster, id, views.before, m, cfg)? else {
                continue;
            };
            if item.step(raster, views, flow, m, cfg)?.is_some() {
                self.items.push(item);
                report.born += 1;
            }
        }
        Ok(report)
    }

    fn active(&self, cfg: &ItemConfig) -> usize {
        self.items.iter().filter(|i| !i.is_lost(cfg)).count()
    }
}

fn count(m: &Mask) -> usize {
    m.as_slice().iter().filter(|&&b| b).count()
}

fn overlap(a: &Mask, b: &Mask) -> usize {
    a.as_slice()
        .iter()
        .zip(b.as_slice())
        .filter(|&(&a, &b)| a && b)
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rigid::test_scene::{Pair, pair, views};
    use splat_core::CpuRasterizer;

    /// One update of `items` with the box's true mask in the pair's first frame.
    fn update(items: &mut Items, p: &Pair, unexplained: Option<&Mask>) -> ItemUpdate {
        let cfg = ItemConfig::default();
        let instances = [p.masks[0].clone()];
        items
            .update(
                &mut CpuRasterizer,
                &views(p),
                &p.flow,
                &instances,
                unexplained,
                &cfg,
            )
            .unwrap()
    }

    #[test]
    fn a_moving_instance_begins_an_item_that_then_keeps_its_id() {
        let mut items = Items::new();
        let first = update(&mut items, &pair(1.0, 1.0 / 30.0), None);
        assert_eq!(
            first,
            ItemUpdate {
                born: 1,
                moved: 0,
                missed: 0
            }
        );
        // The next pair: the box's instance is the item's, no second item begins.
        let next = update(&mut items, &pair(1.0 + 1.0 / 30.0, 1.0 / 30.0), None);
        assert_eq!(
            next,
            ItemUpdate {
                born: 0,
                moved: 1,
                missed: 0
            }
        );
        assert_eq!(items.items().len(), 1);
        assert_eq!(items.items()[0].trajectory.len(), 3);
    }

    #[test]
    fn an_instance_the_background_explains_begins_no_item() {
        let p = pair(1.0, 1.0 / 30.0);
        let mut items = Items::new();
        let (w, h) = p.masks[0].size();
        assert_eq!(
            update(&mut items, &p, Some(&Mask::new(w, h, false))).born,
            0
        );
        assert_eq!(update(&mut items, &p, Some(&p.masks[0])).born, 1);
    }

    #[test]
    fn a_still_instance_begins_no_item() {
        let mut items = Items::new();
        assert_eq!(update(&mut items, &pair(1.0, 0.0), None).born, 0);
        assert!(items.items().is_empty());
    }
}
