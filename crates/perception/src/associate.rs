//! Instance association over time: stable ids for persons and items across frames. The
//! previous frame's masks are carried into the current frame along the optical flow, then
//! matched to the new detections of the same class by mask IoU (greedy, best pairs first).
//! Where the frame's depth and camera pose are given, a detection no mask overlaps is matched
//! next by position: it is the return of a track of its class whose last position in the world
//! lies within `reid_radius_m`, missed in fewer than `reid_frames` frames (a person hidden behind
//! another, or cut off by the border, while the camera moves). Unmatched detections are born
//! as new tracks; a track unmatched for longer than both limits dies.

use glam::{DVec3, Vec2};
use splat_core::{DepthImage, Image, Intrinsics, Mask, Pose};

use crate::{Class, Error, Instance, Result, iou};

/// Matching thresholds and track lifetime.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InstanceTrackerConfig {
    /// Smallest IoU (warped track vs detection) that is a match.
    pub min_iou: f64,
    /// Frames a track may go unmatched and still be matched by mask IoU.
    pub max_missing: usize,
    /// A track missed in fewer than this many frames in a row may be found again by position
    /// (0: never by position). The default is the humans' `lost_after`: a person who returns
    /// within it continues their map, one missed longer is lost to the humans anyway.
    pub reid_frames: usize,
    /// Largest distance (m) between a detection's position and a track's last one that is a
    /// return. People walk about 1.4 m/s, 0.5 m in the default 10 frames at 30 Hz; two
    /// people rarely stand closer.
    pub reid_radius_m: f64,
}

impl Default for InstanceTrackerConfig {
    fn default() -> Self {
        Self {
            min_iou: 0.3,
            max_missing: 5,
            reid_frames: 10,
            reid_radius_m: 0.5,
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
    /// Its position in the world when last matched (see [`world_position`]); `None` without
    /// a placement or depth.
    #[serde(default)]
    pub position: Option<DVec3>,
}

/// A frame's depth and camera pose, which place its detections in the world. A predicted
/// pose serves: a re-identification radius is far larger than a prediction's error.
#[derive(Clone, Copy, Debug)]
pub struct Placement<'a> {
    /// The frame's depth (metres, 0 = none), of the detections' masks' size.
    pub depth: &'a DepthImage,
    /// Its intrinsics.
    pub intrinsics: &'a Intrinsics,
    /// `world_from_camera`.
    pub world_from_camera: Pose,
}

/// Points a position needs; fewer are a sliver whose centre says little.
const MIN_POSITION_POINTS: usize = 50;
/// Depth band (m) about a mask's median depth whose points make its position: a mask's edges
/// bleed onto what lies behind.
const POSITION_BAND_M: f32 = 0.3;

/// The centre of `mask`'s depth points within 0.3 m of their median depth, in the world;
/// `None` with fewer than 50 such points or a depth of another size.
pub fn world_position(mask: &Mask, placement: &Placement<'_>) -> Option<DVec3> {
    if mask.size() != placement.depth.size() {
        return None;
    }
    let w = mask.width() as usize;
    let points: Vec<(usize, f32)> = mask
        .as_slice()
        .iter()
        .zip(placement.depth.as_slice())
        .enumerate()
        .filter(|(_, (m, z))| **m && z.is_finite() && **z > 0.0)
        .map(|(i, (_, z))| (i, *z))
        .collect();
    if points.len() < MIN_POSITION_POINTS {
        return None;
    }
    let mut depths: Vec<f32> = points.iter().map(|(_, z)| *z).collect();
    let mid = depths.len() / 2;
    let median = *depths.select_nth_unstable_by(mid, f32::total_cmp).1;
    let near: Vec<DVec3> = points
        .iter()
        .filter(|(_, z)| (z - median).abs() <= POSITION_BAND_M)
        .map(|&(i, z)| {
            let uv = Vec2::new((i % w) as f32, (i / w) as f32);
            placement.intrinsics.unproject(uv, z).as_dvec3()
        })
        .collect();
    if near.len() < MIN_POSITION_POINTS {
        return None;
    }
    let centre = near.iter().sum::<DVec3>() / near.len() as f64;
    Some(placement.world_from_camera.transform_point(centre))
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
    /// tracks' masks first (without it they are compared where they were); `placement` lets
    /// a detection no track's mask overlaps be matched by position.
    ///
    /// # Errors
    /// [`Error::Input`] for masks or flow of a size other than the tracks'.
    pub fn update(
        &mut self,
        detections: &[Instance],
        flow: Option<&flow::FlowField>,
        placement: Option<&Placement<'_>>,
    ) -> Result<TrackEvents> {
        let carried: Vec<Mask> = self
            .tracks
            .iter()
            .map(|t| flow.map_or_else(|| Ok(t.mask.clone()), |f| warp_mask(&t.mask, f)))
            .collect::<Result<_>>()?;
        let positions: Vec<Option<DVec3>> = detections
            .iter()
            .map(|d| placement.and_then(|p| world_position(&d.mask, p)))
            .collect();
        let mut pairs = Vec::new();
        for (ti, (t, m)) in self.tracks.iter().zip(&carried).enumerate() {
            if t.missing > self.cfg.max_missing {
                continue;
            }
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
        let mut assign = |pairs: Vec<(f64, usize, usize)>, track_of: &mut [Option<usize>]| {
            for (_, ti, di) in pairs {
                if !matched[ti] && track_of[di].is_none() {
                    matched[ti] = true;
                    track_of[di] = Some(ti);
                }
            }
        };
        assign(pairs, &mut track_of);
        // What the masks left: returns by position, nearest pairs first.
        let mut near = Vec::new();
        for (ti, t) in self.tracks.iter().enumerate() {
            let within = t.missing < self.cfg.reid_frames;
            let Some(at) = t.position.filter(|_| within) else {
                continue;
            };
            for (di, (d, p)) in detections.iter().zip(&positions).enumerate() {
                if let Some(p) = p
                    && d.class == t.class
                    && track_of[di].is_none()
                {
                    let dist = p.distance(at);
                    if dist <= self.cfg.reid_radius_m {
                        // Negated, so that the same best-first order serves.
                        near.push((-dist, ti, di));
                    }
                }
            }
        }
        near.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        assign(near, &mut track_of);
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
                    t.position = positions[di].or(t.position);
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
                        position: positions[di],
                    });
                    events.born.push(id);
                    id
                }
            };
            events.ids.push(id);
        }
        let cfg = self.cfg;
        self.tracks.retain(|t| {
            let alive = t.missing <= cfg.max_missing || t.missing < cfg.reid_frames;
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
        let first = t.update(&[item(square(2, 2, 8))], None, None).unwrap();
        assert_eq!((first.ids.clone(), first.born.clone()), (vec![0], vec![0]));
        // The square moves 6 px right, too far for IoU without the flow (2/14 overlap)…
        let flow = flow::FlowField::from_uv(64, 48, vec![[6.0, 0.0]; 64 * 48]).unwrap();
        let second = t
            .update(
                &[item(square(8, 2, 8)), item(square(40, 30, 6))],
                Some(&flow),
                None,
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
            reid_frames: 0,
            ..InstanceTrackerConfig::default()
        });
        t.update(&[item(square(2, 2, 8))], None, None).unwrap();
        let person = Instance {
            class: Class::Person,
            ..item(square(2, 2, 8))
        };
        let e = t.update(&[person], None, None).unwrap();
        assert_eq!(e.ids, vec![1], "a person is not the item's continuation");
        let mut died = Vec::new();
        for _ in 0..3 {
            died.extend(t.update(&[], None, None).unwrap().died);
        }
        assert_eq!(died, vec![0, 1]);
        assert!(t.tracks().is_empty());
    }

    #[test]
    fn a_track_that_reappears_within_the_limit_keeps_its_id() {
        let mut t = InstanceTracker::new(InstanceTrackerConfig::default());
        t.update(&[item(square(10, 10, 10))], None, None).unwrap();
        t.update(&[], None, None).unwrap();
        let e = t.update(&[item(square(11, 10, 10))], None, None).unwrap();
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

    /// A flat wall 2 m in front of a 64×48 camera of focal length 50 px.
    fn wall() -> (DepthImage, Intrinsics) {
        let k = Intrinsics {
            fx: 50.0,
            fy: 50.0,
            cx: 32.0,
            cy: 24.0,
            width: 64,
            height: 48,
        };
        (Image::new(64, 48, 2.0), k)
    }

    fn camera_at(x_m: f64) -> Pose {
        Pose::try_new(glam::DQuat::IDENTITY, DVec3::new(x_m, 0.0, 0.0)).unwrap()
    }

    fn person(mask: Mask) -> Instance {
        Instance {
            class: Class::Person,
            ..item(mask)
        }
    }

    #[test]
    fn a_position_is_the_centre_of_the_masks_points_at_its_depth() {
        let (mut depth, k) = wall();
        // A 10×10 square centred on pixel (24.5, 14.5); its left column sees a wall 2 m
        // further back, which the depth band leaves out.
        for y in 10..20 {
            *depth.get_mut(20, y) = 4.0;
        }
        let at = Placement {
            depth: &depth,
            intrinsics: &k,
            world_from_camera: camera_at(1.0),
        };
        let p = world_position(&square(20, 10, 10), &at).unwrap();
        // Columns 21–29: centre x = 25 px → (25 − 32)/50·2 = −0.28 m, then the camera's +1 m.
        let expected = DVec3::new(1.0 - 0.28, (14.5 - 24.0) / 50.0 * 2.0, 2.0);
        assert!(p.distance(expected) < 1e-6, "{p} against {expected}");
        assert_eq!(world_position(&square(20, 10, 5), &at), None, "25 points");
    }

    #[test]
    fn a_person_hidden_a_while_returns_with_their_id_where_the_masks_no_longer_overlap() {
        let (depth, k) = wall();
        let placed = |x_m| Placement {
            depth: &depth,
            intrinsics: &k,
            world_from_camera: camera_at(x_m),
        };
        let run = |placements: bool| {
            // The person standing still, seen at column `x` from the camera at `camera_x_m`.
            let see = |t: &mut InstanceTracker, x: u32, camera_x_m: f64| {
                let at = placed(camera_x_m);
                let seen = [person(square(x, 10, 10))];
                t.update(&seen, None, placements.then_some(&at)).unwrap()
            };
            let mut t = InstanceTracker::new(InstanceTrackerConfig::default());
            let first = see(&mut t, 30, 0.0);
            for _ in 0..4 {
                t.update(&[], None, None).unwrap();
            }
            // The camera moved 0.4 m to the right: the person shows 10 px further left, where
            // the last mask does not overlap.
            let back = see(&mut t, 20, 0.4);
            (first.ids, back)
        };
        let (first, back) = run(true);
        assert_eq!((back.ids, back.born), (first, vec![]));
        let (first, back) = run(false);
        assert_ne!(back.ids, first, "by masks alone it is a new person");
    }

    #[test]
    fn a_return_further_than_the_radius_or_later_than_the_window_is_a_new_track() {
        let (depth, k) = wall();
        let at = Placement {
            depth: &depth,
            intrinsics: &k,
            world_from_camera: Pose::IDENTITY,
        };
        let cfg = InstanceTrackerConfig::default();
        // 16 px at 2 m is 0.64 m, beyond the 0.5 m radius.
        let mut t = InstanceTracker::new(cfg);
        t.update(&[person(square(40, 10, 10))], None, Some(&at))
            .unwrap();
        let far = t
            .update(&[person(square(24, 10, 10))], None, Some(&at))
            .unwrap();
        assert_eq!(far.born, vec![1]);
        // Missed as many frames as the window: a return in place (no overlap) is new.
        let mut t = InstanceTracker::new(cfg);
        t.update(&[person(square(40, 10, 10))], None, Some(&at))
            .unwrap();
        let mut died = Vec::new();
        for _ in 0..cfg.reid_frames {
            died.extend(t.update(&[], None, None).unwrap().died);
        }
        assert_eq!(died, vec![0], "no longer to be found by mask or position");
        let late = t
            .update(&[person(square(30, 10, 10))], None, Some(&at))
            .unwrap();
        assert_eq!(late.born, vec![1]);
    }
}
