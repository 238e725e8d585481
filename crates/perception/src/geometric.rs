//! The network-free dynamic check (issue "dynamic scenes", §VI's "background" made literal):
//! after stage-1 tracking, observed pixels whose depth lies clearly in front of the rendered
//! static background (and optionally those whose colour disagrees strongly where the depth
//! cannot tell) seed regions; the regions grow over depth-continuous observed surface that the
//! background does not explain, small ones are dropped as noise, and the rest is dilated by a
//! margin, since edges of people are where depth and colour are worst. These are the
//! [`GeometricMasks::movers`], except what lies in bands thinner than
//! [`GeometricConfig::min_thickness_px`] allows: [`GeometricMasks::edges`], where a map or pose
//! a little off disagrees along the map's depth edges (people and items are blobs). Large
//! movers extend a bounded distance over their own surface where it agrees with the map: a
//! slow mover still overlaps its own Gaussians, mapped before it was found
//! ([`GeometricConfig::surface_px`]).
//!
//! Pixels whose depth lies clearly *behind* the background are grown the same way into
//! [`GeometricMasks::behind`]: there the frame sees through something the map holds (a person
//! mapped while standing, a blurred edge, a floater). On static scenes that is the map's own
//! error, not a mover, but it can also be a mover receding behind where it was mapped; one
//! frame cannot tell which, so the mask is kept apart from the movers and the caller decides
//! (the pipeline neither tracks nor maps it: docs/tuning.md).
//!
//! It needs a correct background where it looks: what the map has never seen (rendered alpha
//! low) is never marked, so new static surface is mapped, not masked.

use std::borrow::Cow;

use splat_core::{DepthImage, Frame, Image, Mask, RgbImage};

use crate::{Error, Result};

/// Thresholds of the geometric check (TOML section `[perception.geometric_check]`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeometricConfig {
    /// Only pixels the background covers (rendered alpha at least this) are compared.
    pub min_model_alpha: f32,
    /// A seed's observed depth differs from the rendered one by more than this fraction of it…
    pub depth_ratio: f32,
    /// … and by more than this (m), which keeps the sensor's noise at short range out.
    pub depth_min_m: f32,
    /// Also find where the observation lies behind the background
    /// ([`GeometricMasks::behind`]); off, that mask stays empty.
    pub behind: bool,
    /// Seed where depth cannot tell but the colour disagrees by more than [`Self::color`]. Off
    /// by default: on real frames exposure changes and motion blur seed more than movers do.
    pub color_seeds: bool,
    /// Colour seeds: a mean |ΔRGB| above this (colour in [0, 1]).
    pub color: f32,
    /// Regions grow to 4-neighbours whose observed depths differ by at most this fraction.
    pub grow_ratio: f32,
    /// Regions smaller than this fraction of the frame are noise, not movers.
    pub min_area_fraction: f32,
    /// What lies in front of the background in bands thinner than 2·this + 1 pixels (at the
    /// processing resolution) is [`GeometricMasks::edges`], not a mover: a map or pose a
    /// little off disagrees along its depth edges in such bands, while people and items are
    /// blobs. 0 calls every shape a mover.
    pub min_thickness_px: u32,
    /// Movers extend up to this many pixels (at the processing resolution) further over their
    /// own depth-continuous observed surface, whatever the map holds there: a mover that moves
    /// slowly still overlaps its own Gaussians, mapped before it was found, and that part of it
    /// agrees with the map. Left in tracking and mapping, it pulls the camera
    /// and the ghost along with the mover. 0 keeps the movers to where they disagree.
    pub surface_px: u32,
    /// Only movers covering at least this fraction of the frame extend so. Where the map is a
    /// little off after fast motion, the bands that survive the opening are smaller, and
    /// extended they would take whole desks and chairs.
    pub surface_min_fraction: f32,
    /// The final mask is dilated by this many pixels (at the processing resolution).
    pub dilate_px: u32,
}

impl Default for GeometricConfig {
    fn default() -> Self {
        Self {
            min_model_alpha: 0.7,
            // Measured choices: docs/tuning.md.
            depth_ratio: 0.2,
            depth_min_m: 0.2,
            behind: true,
            color_seeds: false,
            color: 0.35,
            grow_ratio: 0.03,
            min_area_fraction: 0.002,
            // fr1_rpy head240's person-free frames: 1.30 % called movers at 0, 0.43 % at 2
            // (docs/tuning.md).
            min_thickness_px: 2,
            // Synthetic `crowd`'s box, 1.6 px a frame: 75 % of it masked at 0, 94 % at 48;
            // fr1_rpy's map errors stay below 2 % of the frame (docs/tuning.md).
            surface_px: 48,
            surface_min_fraction: 0.02,
            dilate_px: 6,
        }
    }
}

/// The background rendered at a frame's pose: colour, alpha-normalised depth, alpha.
pub struct BackgroundView<'a> {
    /// Rendered colour.
    pub color: &'a RgbImage,
    /// Rendered depth divided by alpha (0 where nothing is rendered).
    pub depth: &'a DepthImage,
    /// Rendered alpha.
    pub alpha: &'a Image<f32>,
}

/// What the geometric check finds in one frame (all masks frame-sized, dilated by the margin,
/// disjoint). Tracking and mapping leave out all three; only the movers are dynamic.
#[derive(Clone, Debug, PartialEq)]
pub struct GeometricMasks {
    /// Observed surface in front of the background (or of another colour, with
    /// [`GeometricConfig::color_seeds`]), in regions thicker than
    /// [`GeometricConfig::min_thickness_px`]: something that is not the static scene.
    pub movers: Mask,
    /// Observed surface in front of the background in thin bands only: where the map (or the
    /// pose) is a little off, along the map's depth edges. No mover, and no place to compare
    /// against the map either.
    pub edges: Mask,
    /// Observed surface behind the background: seen through something the map holds there
    /// (mostly the map's own error; or a mover receding behind its mapped ghost). No place to
    /// compare against the map.
    pub behind: Mask,
}

/// Which way an observed pixel disagrees with the background.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Disagreement {
    Front,
    Behind,
}

/// Where `frame` disagrees with the static background seen from the same pose.
///
/// # Errors
/// [`Error::Input`] when the rendered images are not the frame's size.
pub fn geometric_check(
    frame: &Frame,
    background: &BackgroundView<'_>,
    cfg: &GeometricConfig,
) -> Result<GeometricMasks> {
    let (w, h) = frame.depth.size();
    for (what, size) in [
        ("colour", background.color.size()),
        ("depth", background.depth.size()),
        ("alpha", background.alpha.size()),
    ] {
        if size != (w, h) {
            return Err(Error::Input(format!(
                "rendered {what} is {size:?}, the frame {:?}",
                (w, h)
            )));
        }
    }
    let n = (w * h) as usize;
    let observed = frame.depth.as_slice();
    let disagrees: Vec<Option<Disagreement>> = (0..n)
        .map(|i| disagreement(frame, background, i, cfg))
        .collect();
    let growable: Vec<bool> = (0..n)
        .map(|i| growable(frame, background, i, cfg))
        .collect();
    let grown = |kind: Disagreement| {
        let seeds: Vec<bool> = disagrees.iter().map(|&d| d == Some(kind)).collect();
        grow(&seeds, &growable, observed, (w, h), cfg)
    };
    let (front, back) = (grown(Disagreement::Front), grown(Disagreement::Behind));
    // Size is judged on the whole region: a mover that has stepped aside leaves a thin band
    // in front of the map and one behind it, each of which alone may look like noise.
    let either: Vec<bool> = front.iter().zip(&back).map(|(&f, &b)| f || b).collect();
    let kept = drop_small(&either, (w, h), cfg.min_area_fraction);
    // `a` and (`keep` or not) `b`, as a frame-sized mask.
    let both = |a: &[bool], b: &[bool], keep: bool| {
        let m = a.iter().zip(b).map(|(&x, &y)| x && y == keep).collect();
        Image::from_vec(w, h, m).expect("frame-sized")
    };
    let front = both(&front, &kept, true);
    let thick = open(&front, cfg.min_thickness_px);
    // The opening keeps a subset of the front, so the three dilated masks together cover what
    // the two of front and behind did, and what the movers' extension adds.
    let movers = dilate(&extend_over_surface(&thick, observed, cfg), cfg.dilate_px);
    let mut edges = dilate(
        &both(front.as_slice(), thick.as_slice(), false),
        cfg.dilate_px,
    );
    let mut behind = dilate(&both(&back, &kept, true), cfg.dilate_px);
    // A pixel several regions reach is left out of the map's use either way; it counts as
    // the first of movers, edges, behind, which keeps the masks disjoint.
    for ((b, e), &m) in behind
        .as_mut_slice()
        .iter_mut()
        .zip(edges.as_mut_slice())
        .zip(movers.as_slice())
    {
        *e &= !m;
        *b &= !m && !*e;
    }
    Ok(GeometricMasks {
        movers,
        edges,
        behind,
    })
}

/// How pixel `i` disagrees with the background, if it does: depth in front of it or behind it
/// (behind only with [`GeometricConfig::behind`]), or, where depth cannot tell, a strong colour
/// difference (counted as in front).
fn disagreement(
    frame: &Frame,
    bg: &BackgroundView<'_>,
    i: usize,
    cfg: &GeometricConfig,
) -> Option<Disagreement> {
    if !(bg.alpha.as_slice()[i] >= cfg.min_model_alpha) {
        return None;
    }
    let d = frame.depth.as_slice()[i];
    let r = bg.depth.as_slice()[i];
    if d > 0.0 && r > 0.0 {
        let diff = (d - r).abs();
        if diff > cfg.depth_ratio * r && diff > cfg.depth_min_m {
            return if d < r {
                Some(Disagreement::Front)
            } else {
                cfg.behind.then_some(Disagreement::Behind)
            };
        }
        if diff <= cfg.depth_ratio * r {
            // Depth agrees: the surface is the mapped one, whatever its colour does.
            return None;
        }
    }
    if !cfg.color_seeds {
        return None;
    }
    let (a, b) = (frame.rgb.as_slice()[i], bg.color.as_slice()[i]);
    let dc = (0..3).map(|c| (a[c] - b[c]).abs()).sum::<f32>() / 3.0;
    (dc > cfg.color).then_some(Disagreement::Front)
}

/// Whether pixel `i` may join a region: the background covers it (what the map has not seen
/// cannot be judged) and its observed depth is not the background's.
fn growable(frame: &Frame, bg: &BackgroundView<'_>, i: usize, cfg: &GeometricConfig) -> bool {
    let d = frame.depth.as_slice()[i];
    let r = bg.depth.as_slice()[i];
    bg.alpha.as_slice()[i] >= cfg.min_model_alpha
        && d > 0.0
        && !(r > 0.0 && (d - r).abs() <= cfg.depth_ratio * r)
}

/// Grows the seeds over 4-neighbours on a depth-continuous observed surface, into
/// [`growable`] pixels only: a person's feet must not flood the floor, nor a region the map
/// has never seen.
fn grow(
    seeds: &[bool],
    growable: &[bool],
    depth: &[f32],
    (w, h): (u32, u32),
    cfg: &GeometricConfig,
) -> Vec<bool> {
    let (wu, hu) = (w as usize, h as usize);
    let mut out = seeds.to_vec();
    let mut stack: Vec<usize> = (0..wu * hu).filter(|&i| seeds[i]).collect();
    while let Some(i) = stack.pop() {
        let di = depth[i];
        if !(di > 0.0) {
            continue;
        }
        for j in neighbours4(i, wu, hu) {
            if !out[j] && growable[j] && continuous(di, depth[j], cfg) {
                out[j] = true;
                stack.push(j);
            }
        }
    }
    out
}

/// Whether a neighbour's observed depth `dj` continues the surface at depth `di`
/// ([`GeometricConfig::grow_ratio`]).
fn continuous(di: f32, dj: f32, cfg: &GeometricConfig) -> bool {
    dj > 0.0 && (dj - di).abs() <= cfg.grow_ratio * di.min(dj)
}

/// `movers` whose regions cover [`GeometricConfig::surface_min_fraction`] grown by up to
/// [`GeometricConfig::surface_px`] 4-neighbour steps over their depth-continuous observed
/// surface (the same continuity as [`grow`]), whatever the map holds there.
fn extend_over_surface<'a>(
    movers: &'a Mask,
    depth: &[f32],
    cfg: &GeometricConfig,
) -> Cow<'a, Mask> {
    if cfg.surface_px == 0 || !movers.as_slice().contains(&true) {
        return Cow::Borrowed(movers);
    }
    let (w, h) = movers.size();
    let (wu, hu) = (w as usize, h as usize);
    let large = drop_small(movers.as_slice(), (w, h), cfg.surface_min_fraction);
    let mut out = movers.as_slice().to_vec();
    let mut layer: Vec<usize> = (0..wu * hu).filter(|&i| large[i]).collect();
    for _ in 0..cfg.surface_px {
        let mut next = Vec::new();
        for &i in &layer {
            let di = depth[i];
            if !(di > 0.0) {
                continue;
            }
            for j in neighbours4(i, wu, hu) {
                if !out[j] && continuous(di, depth[j], cfg) {
                    out[j] = true;
                    next.push(j);
                }
            }
        }
        if next.is_empty() {
            break;
        }
        layer = next;
    }
    Cow::Owned(Image::from_vec(w, h, out).expect("frame-sized"))
}

/// The 4-neighbours of pixel `i` in a `w`×`h` image.
fn neighbours4(i: usize, w: usize, h: usize) -> impl Iterator<Item = usize> {
    let (x, y) = (i % w, i / w);
    [
        (x > 0).then(|| i - 1),
        (x + 1 < w).then(|| i + 1),
        (y > 0).then(|| i - w),
        (y + 1 < h).then(|| i + w),
    ]
    .into_iter()
    .flatten()
}

/// Removes 4-connected regions smaller than `min_fraction` of the image.
fn drop_small(mask: &[bool], (w, h): (u32, u32), min_fraction: f32) -> Vec<bool> {
    let (wu, hu) = (w as usize, h as usize);
    let min_area = (min_fraction * (wu * hu) as f32).ceil() as usize;
    let mut out = vec![false; wu * hu];
    let mut seen = vec![false; wu * hu];
    let mut region = Vec::new();
    for start in 0..wu * hu {
        if !mask[start] || seen[start] {
            continue;
        }
        region.clear();
        let mut stack = vec![start];
        seen[start] = true;
        while let Some(i) = stack.pop() {
            region.push(i);
            for j in neighbours4(i, wu, hu) {
                if mask[j] && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        if region.len() >= min_area {
            for &i in &region {
                out[i] = true;
            }
        }
    }
    out
}

/// Dilates `mask` by `radius` pixels (a square structuring element, separable).
pub fn dilate(mask: &Mask, radius: u32) -> Mask {
    // An empty mask (the usual edges and behind masks) stays empty: skip the passes.
    if radius == 0 || !mask.as_slice().contains(&true) {
        return mask.clone();
    }
    let (w, h) = mask.size();
    let (wu, hu, r) = (w as usize, h as usize, radius as usize);
    let src = mask.as_slice();
    let mut rows = vec![false; wu * hu];
    for y in 0..hu {
        for x in 0..wu {
            let (a, b) = (x.saturating_sub(r), (x + r).min(wu - 1));
            rows[y * wu + x] = src[y * wu + a..=y * wu + b].iter().any(|&v| v);
        }
    }
    let mut out = vec![false; wu * hu];
    for y in 0..hu {
        let (a, b) = (y.saturating_sub(r), (y + r).min(hu - 1));
        for x in 0..wu {
            out[y * wu + x] = (a..=b).any(|yy| rows[yy * wu + x]);
        }
    }
    Image::from_vec(w, h, out).expect("same size")
}

/// Morphological opening with a square of side 2·`radius` + 1: erosion (the dilation of the
/// complement, complemented) then dilation; what is thinner than the square goes.
fn open(mask: &Mask, radius: u32) -> Mask {
    // Most frames have no front region at all: nothing to open.
    if radius == 0 || !mask.as_slice().contains(&true) {
        return mask.clone();
    }
    let complement = |m: &Mask| {
        let (w, h) = m.size();
        Image::from_vec(w, h, m.as_slice().iter().map(|&v| !v).collect()).expect("same size")
    };
    dilate(&complement(&dilate(&complement(mask), radius)), radius)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use splat_core::Intrinsics;

    /// A 40×30 view of a wall at 3 m with a 10×12 "person" at 1.5 m in columns `xs`.
    fn body_depth(xs: std::ops::Range<u32>) -> DepthImage {
        let (w, h) = (40u32, 30u32);
        let person = |x: u32, y: u32| xs.contains(&x) && (8..20).contains(&y);
        Image::from_vec(
            w,
            h,
            (0..w * h)
                .map(|i| if person(i % w, i / w) { 1.5 } else { 3.0 })
                .collect(),
        )
        .unwrap()
    }

    /// A wall at 3 m seen by the background; the frame has a 10×12 "person" at 1.5 m.
    fn scene() -> (Frame, RgbImage, DepthImage, Image<f32>) {
        let (w, h) = (40u32, 30u32);
        let k = Intrinsics::try_new(40.0, 40.0, 19.5, 14.5, w, h).unwrap();
        let depth = body_depth(10..20);
        let rgb = Image::new(w, h, [0.5f32; 3]);
        let frame = Frame::try_new(0.0, rgb.clone(), depth, k).unwrap();
        (frame, rgb, Image::new(w, h, 3.0), Image::new(w, h, 1.0))
    }

    /// The defaults with a 2-pixel margin.
    fn narrow_margin() -> GeometricConfig {
        GeometricConfig {
            dilate_px: 2,
            ..GeometricConfig::default()
        }
    }

    /// The check of `frame` against the wall of [`scene`].
    fn against_the_wall(frame: &Frame, cfg: &GeometricConfig) -> GeometricMasks {
        let (_, color, depth, alpha) = scene();
        let bg = BackgroundView {
            color: &color,
            depth: &depth,
            alpha: &alpha,
        };
        geometric_check(frame, &bg, cfg).unwrap()
    }

    #[test]
    fn a_body_in_front_of_the_background_is_masked_with_its_margin() {
        let cfg = narrow_margin();
        assert!(
            cfg.depth_ratio < 0.5,
            "the 1.5 m body is clearly in front of the 3 m wall"
        );
        let m = against_the_wall(&scene().0, &cfg).movers;
        assert!(
            *m.get(15, 14) && *m.get(8, 14) && *m.get(21, 14),
            "body and margin"
        );
        assert!(!*m.get(5, 14) && !*m.get(30, 25), "the wall stays static");
        let area = m.as_slice().iter().filter(|v| **v).count();
        assert_eq!(area, 14 * 16, "10×12 dilated by 2 on each side");
    }

    #[test]
    fn a_thin_band_in_front_of_the_background_is_an_edge_not_a_mover() {
        // A band two pixels wide at 1.5 m before the 3 m wall (a depth edge of a map a little
        // off), beside the 10-pixel-wide body.
        let mut frame = scene().0;
        for y in 8..20 {
            for x in 30..32 {
                *frame.depth.get_mut(x, y) = 1.5;
            }
        }
        let cfg = narrow_margin();
        let m = against_the_wall(&frame, &cfg);
        let count = |m: &Mask| m.as_slice().iter().filter(|v| **v).count();
        // The body is a mover as without the band; the band and its margin are edges.
        assert_eq!(count(&m.movers), 14 * 16);
        assert!(!*m.movers.get(30, 14) && *m.edges.get(30, 14) && *m.edges.get(33, 14));
        assert_eq!(count(&m.edges), 6 * 16);
        assert!(m.behind.as_slice().iter().all(|v| !v));
        // Turned off, the band is a mover again: the three masks together are the same.
        let all = GeometricConfig {
            min_thickness_px: 0,
            ..cfg
        };
        let n = against_the_wall(&frame, &all);
        assert_eq!(count(&n.movers), 14 * 16 + 6 * 16);
        assert!(n.edges.as_slice().iter().all(|v| !v));
    }

    #[test]
    fn unmapped_surface_and_agreeing_depth_are_not_dynamic() {
        let (frame, color, depth, _) = scene();
        let none = Image::new(40, 30, 0.0f32);
        let bg = BackgroundView {
            color: &color,
            depth: &depth,
            alpha: &none,
        };
        let m = geometric_check(&frame, &bg, &GeometricConfig::default()).unwrap();
        assert!(m.behind.as_slice().iter().all(|v| !v));
        let m = m.movers;
        assert!(
            m.as_slice().iter().all(|v| !v),
            "nothing mapped, nothing dynamic"
        );
        // The same depth as the background but another colour is lighting, not motion.
        let (frame, _, _, alpha) = scene();
        let other = Image::new(40, 30, [0.9f32; 3]);
        let flat = Image::new(40, 30, 3.0f32);
        let mut f = frame.clone();
        f.depth = flat.clone();
        let bg = BackgroundView {
            color: &other,
            depth: &flat,
            alpha: &alpha,
        };
        let m = geometric_check(&f, &bg, &GeometricConfig::default()).unwrap();
        assert!(m.behind.as_slice().iter().all(|v| !v));
        let m = m.movers;
        assert!(m.as_slice().iter().all(|v| !v));
    }

    /// The body of [`scene`] against a map that holds its left four columns (its own
    /// Gaussians, mapped before it moved right): only its right six columns disagree.
    fn against_its_ghost(cfg: &GeometricConfig) -> Mask {
        let (frame, color, _, alpha) = scene();
        let ghost = body_depth(10..14);
        let bg = BackgroundView {
            color: &color,
            depth: &ghost,
            alpha: &alpha,
        };
        geometric_check(&frame, &bg, cfg).unwrap().movers
    }

    #[test]
    fn a_large_mover_extends_over_its_own_surface_where_the_map_holds_its_ghost() {
        let count = |m: &Mask| m.as_slice().iter().filter(|v| **v).count();
        let cfg = narrow_margin();
        assert!(cfg.surface_px >= 4 && cfg.surface_min_fraction * 1200.0 < 72.0);
        // The whole 10×12 body with its margin, and not the wall: the extension stays on the
        // body's depth-continuous surface.
        let m = against_its_ghost(&cfg);
        assert_eq!(count(&m), 14 * 16);
        assert!(*m.get(10, 14) && !*m.get(7, 14));
        // Off, only the six disagreeing columns are movers.
        let off = GeometricConfig {
            surface_px: 0,
            ..cfg
        };
        assert_eq!(count(&against_its_ghost(&off)), 10 * 16);
        // Two steps reach two of the four ghost columns.
        let two = GeometricConfig {
            surface_px: 2,
            ..cfg
        };
        assert_eq!(count(&against_its_ghost(&two)), 12 * 16);
        // A mover smaller than the threshold (72 px of 1200) does not extend.
        let small = GeometricConfig {
            surface_min_fraction: 0.1,
            ..cfg
        };
        assert_eq!(count(&against_its_ghost(&small)), 10 * 16);
    }

    #[test]
    fn isolated_noise_is_dropped_and_sizes_are_checked() {
        let (mut frame, color, depth, alpha) = scene();
        frame.depth = Image::new(40, 30, 3.0);
        *frame.depth.get_mut(30, 5) = 1.0; // one bad depth pixel
        let bg = BackgroundView {
            color: &color,
            depth: &depth,
            alpha: &alpha,
        };
        let m = geometric_check(&frame, &bg, &GeometricConfig::default()).unwrap();
        assert!(m.behind.as_slice().iter().all(|v| !v));
        let m = m.movers;
        assert!(m.as_slice().iter().all(|v| !v));
        let small = Image::new(4, 3, 1.0f32);
        let bad = BackgroundView {
            color: &color,
            depth: &depth,
            alpha: &small,
        };
        assert!(geometric_check(&frame, &bad, &GeometricConfig::default()).is_err());
    }

    /// The check of a frame that observes `observed` against a map that holds the scene's body
    /// at x 10–19 (a ghost, once the body has gone or moved).
    fn against_the_ghost(observed: DepthImage, cfg: &GeometricConfig) -> GeometricMasks {
        let (mut frame, color, _, alpha) = scene();
        let ghost = std::mem::replace(&mut frame.depth, observed);
        let bg = BackgroundView {
            color: &color,
            depth: &ghost,
            alpha: &alpha,
        };
        geometric_check(&frame, &bg, cfg).unwrap()
    }

    #[test]
    fn a_ghost_in_the_map_is_behind_not_a_mover() {
        // The map holds the "person" at 1.5 m; the frame sees the 3 m wall where they stood.
        let wall = || Image::new(40, 30, 3.0f32);
        let cfg = narrow_margin();
        let m = against_the_ghost(wall(), &cfg);
        assert!(m.movers.as_slice().iter().all(|v| !v), "no mover");
        assert!(*m.behind.get(15, 14) && *m.behind.get(8, 14));
        assert!(!*m.behind.get(5, 14) && !*m.behind.get(30, 25));
        let off = GeometricConfig {
            behind: false,
            ..cfg
        };
        let m = against_the_ghost(wall(), &off);
        assert!(m.behind.as_slice().iter().all(|v| !v), "behind off");
    }

    #[test]
    fn a_mover_beside_its_ghost_gives_disjoint_masks() {
        // The map holds the body at x 10–19; it has stepped to x 22–31.
        let cfg = GeometricConfig {
            dilate_px: 1,
            ..GeometricConfig::default()
        };
        let m = against_the_ghost(body_depth(22..32), &cfg);
        assert!(*m.movers.get(26, 14) && !*m.movers.get(15, 14));
        assert!(*m.behind.get(15, 14) && !*m.behind.get(26, 14));
        let both = m
            .movers
            .as_slice()
            .iter()
            .zip(m.behind.as_slice())
            .filter(|&(&a, &b)| a && b)
            .count();
        assert_eq!(both, 0, "disjoint");
    }
}
