//! Instance association over time: stable ids for persons and items across frames. The
//! previous frame's masks are carried into the current frame along the optical flow, then
//! matched to the new detections of the same class by mask IoU (greedy, best pairs first).
//! Unmatched detections are born as new tracks; a track unmatched for more than
//! `max_missing` frames dies.

use splat_core::{Image, Mask};

use crate::{Class, Error, Instance, Result, iou};

/// Matching thresholds and track lifetime.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InstanceTrackerConfig {
    /// Smallest IoU (warped track vs detection) that is a match.
    pub min_iou: f64,
    /// Frames a track may go unmatched before it dies.
    pub max_missing: usize,
}

impl Default for InstanceTrackerConfig {
    fn default() -> Self {
        Self {
            min_iou: 0.3,
            max_missing: 5,
        }
    }
}

/// A tracked instance.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Track {
    /// Stable id, unique over the tracker's life.
    pub id: u32,
    /// Person or item.
    pub class: Class,
    /// The latest mask: the matched detection, or the carried mask while missing.
    pub mask: Mask,
    /// Frame index of its birth.
    pub born: usize,
    /// Consecutive frames without a match (0 = matched this frame).
    pub missing: usize,
}

/// What one [`InstanceTracker::update`] did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrackEvents {
    /// Per input detection, the id it was given.
    pub ids: Vec<u32>,
    /// Ids born this frame.
    pub born: Vec<u32>,
    /// Ids that died this frame.
    pub died: Vec<u32>,
}

/// Stable ids over a sequence.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct InstanceTracker {
    cfg: InstanceTrackerConfig,
    tracks: Vec<Track>,
    next_id: u32,
    frame: usize,
}

/// `mask` carried along `flow` (from the mask's frame to the next): each pixel lands at its
/// displaced position, rounded, and fills the 2×2 block there so stretched regions keep no
/// holes. Pixels of zero confidence stay where they are.
///
/// # Errors
/// [`Error::Input`] for a flow of another size.
pub fn warp_mask(mask: &Mask, flow: &flow::FlowField) -> Result<Mask> {
    let (w, h) = mask.size();
    if (flow.width(), flow.height()) != (w, h) {
        return Err(Error::Input(format!(
            "flow {}×{} for a {w}×{h} mask",
            flow.width(),
            flow.height()
        )));
    }
    let mut out = Image::new(w, h, false);
    for (i, _) in mask.as_slice().iter().enumerate().filter(|(_, m)| **m) {
        let (x, y) = ((i % w as usize) as f32, (i / w as usize) as f32);
        let [u, v] = if flow.confidences()[i] > 0.0 {
            flow.uv()[i]
        } else {
            [0.0, 0.0]
        };
        let (tx, ty) = ((x + u).floor(), (y + v).floor());
        for (dx, dy) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)] {
            let (px, py) = (tx + dx, ty + dy);
            if px >= 0.0 && py >= 0.0 && px < w as f32 && py < h as f32 {
                *out.get_mut(px as u32, py as u32) = true;
            }
        }
    }
    Ok(out)
}

impl InstanceTracker {
    /// A tracker with no tracks.
    pub fn new(cfg: InstanceTrackerConfig) -> Self {
        Self {
            cfg,
            ..Self::default()
        }
    }

    /// The live tracks.
    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// Associates this frame's `detections`; `flow` (previous frame → this one) carries the
    /// tracks' masks first (without it they are compared where they were).
    ///
    /// # Errors
    /// [`Error::Input`] for masks or flow of a size other than the tracks'.
    pub fn update(
        &mut self,
        detections: &[Instance],
        flow: Option<&flow::FlowField>,
    ) -> Result<TrackEvents> {
        let carried: Vec<Mask> = self
            .tracks
            .iter()
            .map(|t| flow.map_or_else(|| Ok(t.mask.clone()), |f| warp_mask(&t.mask, f)))
            .collect::<Result<_>>()?;
        let mut pairs = Vec::new();
        for (ti, (t, m)) in self.tracks.iter().zip(&carried).enumerate() {
            for (di, d) in detections.iter().enumerate() {
                if d.class == t.class {
                    let s = iou(m, &d.mask)?;
                    if s >= self.cfg.min_iou {
                        pairs.push((s, ti, di));
                    }
                }
            }
        }
        // Best pairs first; ties by track age (older first), then detection order.
        pairs.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let mut track_of = vec![None; detections.len()];
        let mut matched = vec![false; self.tracks.len()];
        for (_, ti, di) in pairs {
            if !matched[ti] && track_of[di].is_none() {
                matched[ti] = true;
                track_of[di] = Some(ti);
            }
        }
        let mut events = TrackEvents::default();
        for (ti, (t, m)) in self.tracks.iter_mut().zip(carried).enumerate() {
            if !matched[ti] {
                t.missing += 1;
                t.mask = m;
            }
        }
        for (di, d) in detections.iter().enumerate() {
            let id = match track_of[di] {
                Some(ti) => {
                    let t = &mut self.tracks[ti];
                    t.mask = d.mask.clone();
                    t.missing = 0;
                    t.id
                }
                None => {
                    let id = self.next_id;
                    self.next_id += 1;
                    self.tracks.push(Track {
                        id,
                        class: d.class,
                        mask: d.mask.clone(),
                        born: self.frame,
                        missing: 0,
                    });
                    events.born.push(id);
                    id
                }
            };
            events.ids.push(id);
        }
        let max_missing = self.cfg.max_missing;
        self.tracks.retain(|t| {
            let alive = t.missing <= max_missing;
            if !alive {
                events.died.push(t.id);
            }
            alive
        });
        self.frame += 1;
        Ok(events)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x0: u32, y0: u32, s: u32) -> Mask {
        let mut m = Image::new(64, 48, false);
        for y in y0..y0 + s {
            for x in x0..x0 + s {
                *m.get_mut(x, y) = true;
            }
        }
        m
    }

    fn item(mask: Mask) -> Instance {
        Instance {
            class: Class::Item,
            mask,
            score: 1.0,
        }
    }

    #[test]
    fn ids_follow_a_moving_square_through_the_flow_and_new_ones_are_born() {
        let mut t = InstanceTracker::new(InstanceTrackerConfig::default());
        let first = t.update(&[item(square(2, 2, 8))], None).unwrap();
        assert_eq!((first.ids.clone(), first.born.clone()), (vec![0], vec![0]));
        // The square moves 6 px right, too far for IoU without the flow (2/14 overlap)…
        let flow = flow::FlowField::from_uv(64, 48, vec![[6.0, 0.0]; 64 * 48]).unwrap();
        let second = t
            .update(
                &[item(square(8, 2, 8)), item(square(40, 30, 6))],
                Some(&flow),
            )
            .unwrap();
        // … but carried along the flow it matches; the second square is new.
        assert_eq!(second.ids, vec![0, 1]);
        assert_eq!(second.born, vec![1]);
    }

    #[test]
    fn classes_never_match_and_missing_tracks_die_after_the_limit() {
        let mut t = InstanceTracker::new(InstanceTrackerConfig {
            max_missing: 2,
            ..InstanceTrackerConfig::default()
        });
        t.update(&[item(square(2, 2, 8))], None).unwrap();
        let person = Instance {
            class: Class::Person,
            ..item(square(2, 2, 8))
        };
        let e = t.update(&[person], None).unwrap();
        assert_eq!(e.ids, vec![1], "a person is not the item's continuation");
        let mut died = Vec::new();
        for _ in 0..3 {
            died.extend(t.update(&[], None).unwrap().died);
        }
        assert_eq!(died, vec![0, 1]);
        assert!(t.tracks().is_empty());
    }

    #[test]
    fn a_track_that_reappears_within_the_limit_keeps_its_id() {
        let mut t = InstanceTracker::new(InstanceTrackerConfig::default());
        t.update(&[item(square(10, 10, 10))], None).unwrap();
        t.update(&[], None).unwrap();
        let e = t.update(&[item(square(11, 10, 10))], None).unwrap();
        assert_eq!((e.ids, e.born), (vec![0], vec![]));
    }

    #[test]
    fn warping_keeps_the_area_of_a_translated_mask() {
        let m = square(5, 5, 10);
        let flow = flow::FlowField::from_uv(64, 48, vec![[3.5, -2.0]; 64 * 48]).unwrap();
        let w = warp_mask(&m, &flow).unwrap();
        assert!(*w.get(9, 3) && *w.get(18, 12));
        assert!(!*w.get(5, 5));
        let bad = flow::FlowField::zeros(8, 8);
        assert!(warp_mask(&m, &bad).is_err());
    }
}
