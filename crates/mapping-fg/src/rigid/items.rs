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
    /// Items removed because they lay on people.
    pub removed: usize,
    /// Candidates still waiting for confirmation after the update.
    pub candidates: usize,
}

/// Frame t's masks that items and candidates are judged by in [`Items::update`].
#[derive(Clone, Copy, Debug, Default)]
pub struct ItemEvidence<'a> {
    /// The pixels that disagree with the background map (something that moved there does; a
    /// patch of background whose flow was wrong does not). `None`: not checked.
    pub unexplained: Option<&'a Mask>,
    /// The people (detector, precomputed masks): a person is never a rigid item.
    pub people: Option<&'a Mask>,
}

/// The rigid items of a run.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Items {
    items: Vec<ItemMap>,
    /// How many items were confirmed, removed ones included: the next id is one more.
    #[serde(default)]
    confirmed: u32,
    /// Would-be items waiting for `birth_frames` steps of consistent motion.
    #[serde(default)]
    candidates: Vec<ItemMap>,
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
    /// covers uses its rendered mask. An item or candidate whose mask at t lies at least half
    /// on `evidence.people` is removed: a person the detector did not find at first, taken by
    /// the motion segmentation, moves nearly rigidly from frame to frame, but it is no rigid
    /// item (removed items leave a gap in the ids). An instance no item takes begins a
    /// candidate when
    /// - it has `min_pixels`,
    /// - at least half of it lies in `evidence.unexplained` when given,
    /// - its first motion exceeds `birth_translation_m` or `birth_rotation_deg` and explains
    ///   `min_inlier_ratio` of its matches (wrong flow is not one rigid motion).
    ///
    /// A candidate is stepped like an item but is neither listed nor masked. It must take an
    /// instance that passes the `evidence.unexplained` test at every step and never be missed; after
    /// `birth_frames` steps it becomes an item when its motion was consistent
    /// ([`ItemConfig::birth_straightness`]), else it is dropped.
    ///
    /// # Errors
    /// A render error, or inputs of different sizes.
    pub fn update(
        &mut self,
        raster: &mut dyn Rasterizer,
        views: &Views<'_>,
        flow: &flow::FlowField,
        instances: &[Mask],
        evidence: ItemEvidence<'_>,
        cfg: &ItemConfig,
    ) -> Result<ItemUpdate> {
        let (f0, c0) = views.before;
        let k = f0.intrinsics;
        let mut taken = vec![false; instances.len()];
        let mut report = ItemUpdate::default();
        let on_people = |own: &Mask| {
            evidence
                .people
                .is_some_and(|p| count(own) > 0 && 2 * overlap(own, p) >= count(own))
        };
        let mut people = vec![false; self.items.len()];
        for (item, person) in self.items.iter_mut().zip(&mut people) {
            if item.is_lost(cfg) {
                continue;
            }
            let own = item.mask(raster, k, &c0, Some(&f0.depth), cfg)?;
            if on_people(&own) {
                *person = true;
                continue;
            }
            let mask = match take(&own, instances, &mut taken, |_| true) {
                Some(j) => &instances[j],
                None => &own,
            };
            match item.step(raster, views, flow, mask, cfg)? {
                Some(_) => report.moved += 1,
                None => report.missed += 1,
            }
        }
        report.removed = people.iter().filter(|&&p| p).count();
        let mut person = people.into_iter();
        self.items.retain(|_| !person.next().unwrap_or(false));
        let supported = |m: &Mask| {
            evidence
                .unexplained
                .is_none_or(|u| 2 * overlap(m, u) >= count(m))
        };
        let mut kept = Vec::new();
        for mut candidate in std::mem::take(&mut self.candidates) {
            let own = candidate.mask(raster, k, &c0, Some(&f0.depth), cfg)?;
            if on_people(&own) {
                continue;
            }
            let Some(j) = take(&own, instances, &mut taken, supported) else {
                continue;
            };
            if candidate
                .step(raster, views, flow, &instances[j], cfg)?
                .is_some()
            {
                kept.push(candidate);
            }
        }
        for (j, m) in instances.iter().enumerate() {
            if taken[j]
                || count(m) < cfg.min_pixels
                || !supported(m)
                || on_people(m)
                || self.active(cfg) + kept.len() >= cfg.max_items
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
            let Some(mut candidate) = ItemMap::new(raster, 0, views.before, m, cfg)? else {
                continue;
            };
            if candidate.step(raster, views, flow, m, cfg)?.is_some() {
                kept.push(candidate);
            }
        }
        for mut candidate in kept {
            let steps = candidate.trajectory.len() - 1;
            if steps < cfg.birth_frames {
                self.candidates.push(candidate);
            } else if candidate.moves_consistently(cfg) {
                // Ids are never reused, removed items' included (a checkpoint from before
                // `confirmed` was kept reads it as 0: the largest id then counts).
                let last = self.items.iter().map(|i| i.id).max().unwrap_or(0);
                self.confirmed = self.confirmed.max(last) + 1;
                candidate.set_id(self.confirmed);
                self.items.push(candidate);
                report.born += 1;
            }
        }
        report.candidates = self.candidates.len();
        Ok(report)
    }

    fn active(&self, cfg: &ItemConfig) -> usize {
        self.items.iter().filter(|i| !i.is_lost(cfg)).count()
    }
}

/// The index of the untaken instance `accept`ed that covers most of `own` (at least
/// [`MIN_OVERLAP`] of it), marked taken.
fn take(
    own: &Mask,
    instances: &[Mask],
    taken: &mut [bool],
    accept: impl Fn(&Mask) -> bool,
) -> Option<usize> {
    let area = count(own);
    let (j, o) = instances
        .iter()
        .enumerate()
        .filter(|(j, m)| !taken[*j] && accept(m))
        .map(|(j, m)| (j, overlap(own, m)))
        .max_by_key(|&(_, o)| o)?;
    (area > 0 && o as f64 >= MIN_OVERLAP * area as f64).then(|| {
        taken[j] = true;
        j
    })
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

    const DT: f64 = 1.0 / 30.0;

    /// Born at once: the one-frame tests alone.
    fn at_once() -> ItemConfig {
        ItemConfig {
            birth_frames: 1,
            ..Default::default()
        }
    }

    /// One update of `items` with the box's true mask in the pair's first frame, nobody in
    /// view.
    fn update(
        items: &mut Items,
        p: &Pair,
        unexplained: Option<&Mask>,
        cfg: &ItemConfig,
    ) -> ItemUpdate {
        let evidence = ItemEvidence {
            unexplained,
            people: None,
        };
        update_with(items, p, evidence, cfg)
    }

    /// As [`update`], with `evidence`.
    fn update_with(
        items: &mut Items,
        p: &Pair,
        evidence: ItemEvidence<'_>,
        cfg: &ItemConfig,
    ) -> ItemUpdate {
        let instances = [p.masks[0].clone()];
        items
            .update(
                &mut CpuRasterizer,
                &views(p),
                &p.flow,
                &instances,
                evidence,
                cfg,
            )
            .unwrap()
    }

    fn report(born: usize, moved: usize, candidates: usize) -> ItemUpdate {
        ItemUpdate {
            born,
            moved,
            missed: 0,
            removed: 0,
            candidates,
        }
    }

    #[test]
    fn a_moving_instance_begins_an_item_that_then_keeps_its_id() {
        let mut items = Items::new();
        let cfg = at_once();
        assert_eq!(
            update(&mut items, &pair(1.0, DT), None, &cfg),
            report(1, 0, 0)
        );
        // The next pair: the box's instance is the item's, no second item begins.
        assert_eq!(
            update(&mut items, &pair(1.0 + DT, DT), None, &cfg),
            report(0, 1, 0)
        );
        assert_eq!(items.items().len(), 1);
        assert_eq!(items.items()[0].id, 1);
        assert_eq!(items.items()[0].trajectory.len(), 3);
    }

    #[test]
    fn a_candidate_moving_one_way_is_confirmed_after_birth_frames_steps() {
        let mut items = Items::new();
        let cfg = ItemConfig::default();
        assert_eq!(cfg.birth_frames, 3);
        let reports: Vec<ItemUpdate> = (0..4)
            .map(|i| update(&mut items, &pair(1.0 + i as f64 * DT, DT), None, &cfg))
            .collect();
        assert_eq!(
            reports,
            [
                report(0, 0, 1),
                report(0, 0, 1),
                report(1, 0, 0),
                report(0, 1, 0)
            ]
        );
        let item = &items.items()[0];
        assert_eq!(item.id, 1);
        assert!(item.cloud().local_map_ids.iter().all(|&id| id == 1));
        // Birth frame, three candidate steps, one item step.
        assert_eq!(item.trajectory.len(), 5);
    }

    #[test]
    fn a_candidate_moving_back_and_forth_is_dropped() {
        // The box's true motion forwards, backwards, forwards: net one step of a path of
        // three, below the straightness of 0.75.
        let mut items = Items::new();
        let cfg = ItemConfig::default();
        let pairs = [pair(1.0, DT), pair(1.0 + DT, -DT), pair(1.0, DT)];
        let reports: Vec<ItemUpdate> = pairs
            .iter()
            .map(|p| update(&mut items, p, None, &cfg))
            .collect();
        assert_eq!(reports, [report(0, 0, 1), report(0, 0, 1), report(0, 0, 0)]);
        assert!(items.items().is_empty());
    }

    #[test]
    fn a_candidate_the_background_explains_later_is_dropped() {
        let mut items = Items::new();
        let cfg = ItemConfig::default();
        let first = pair(1.0, DT);
        assert_eq!(update(&mut items, &first, None, &cfg).candidates, 1);
        let next = pair(1.0 + DT, DT);
        let (w, h) = next.masks[0].size();
        let explained = Mask::new(w, h, false);
        assert_eq!(
            update(&mut items, &next, Some(&explained), &cfg),
            report(0, 0, 0)
        );
    }

    #[test]
    fn items_and_candidates_on_people_are_removed() {
        let mut items = Items::new();
        let first = pair(1.0, DT);
        let (w, h) = first.masks[0].size();
        let nobody = Mask::new(w, h, false);
        let evidence = |people| ItemEvidence {
            unexplained: None,
            people: Some(people),
        };
        update_with(&mut items, &first, evidence(&nobody), &at_once());
        assert_eq!(items.items().len(), 1);
        // The box is now covered by a person's mask: it was one all along.
        let next = pair(1.0 + DT, DT);
        let r = update_with(&mut items, &next, evidence(&next.masks[0]), &at_once());
        assert_eq!((r.removed, r.moved, r.born), (1, 0, 0));
        assert!(items.items().is_empty());
        // A candidate on a person is dropped before it is confirmed.
        let cfg = ItemConfig::default();
        assert_eq!(
            update_with(&mut items, &first, evidence(&nobody), &cfg).candidates,
            1
        );
        let r = update_with(&mut items, &next, evidence(&next.masks[0]), &cfg);
        assert_eq!(r.candidates, 0);
        // Ids are not reused: the next item is the second.
        for i in 0..3 {
            let p = pair(1.0 + (i + 2) as f64 * DT, DT);
            update_with(&mut items, &p, evidence(&nobody), &cfg);
        }
        assert_eq!(items.items().iter().map(|i| i.id).collect::<Vec<_>>(), [2]);
    }

    #[test]
    fn an_instance_the_background_explains_begins_no_item() {
        let p = pair(1.0, DT);
        let mut items = Items::new();
        let (w, h) = p.masks[0].size();
        let cfg = at_once();
        assert_eq!(
            update(&mut items, &p, Some(&Mask::new(w, h, false)), &cfg).born,
            0
        );
        assert_eq!(update(&mut items, &p, Some(&p.masks[0]), &cfg).born, 1);
    }

    #[test]
    fn a_still_instance_begins_no_item() {
        let mut items = Items::new();
        let r = update(&mut items, &pair(1.0, 0.0), None, &ItemConfig::default());
        assert_eq!(r, report(0, 0, 0));
        assert!(items.items().is_empty());
    }
}
