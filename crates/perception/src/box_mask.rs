//! A detected person's mask, made inside the detector's box: the depth-connected region at the
//! person's depth (sampled at the confident keypoints), joined with the selfie model's person
//! pixels where depth has holes. Depth separates the person from the wall behind; the selfie
//! probability fills hair and edges where the sensor returns nothing. Neither alone decides
//! whether a person is there: the detector did that.

use splat_core::{DepthImage, Image, Mask};

use crate::components::{ComponentConfig, depth_components};
use crate::multipose::PoseBox;
use crate::{Error, Result};

/// How a box becomes a mask.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BoxMaskConfig {
    /// The box is grown by this fraction of its size on each side (MoveNet's boxes are tight
    /// around the keypoints; hands, hair and feet reach past them).
    pub box_margin: f32,
    /// Keypoints at least this confident seed the mask and give the person's depth.
    pub keypoint_score: f32,
    /// Pixels within this distance (m) of the person's depth are candidates.
    pub depth_band_m: f32,
    /// Pixels without depth are taken where the selfie probability is at least this.
    pub selfie_probability: f32,
    /// A pixel whose depth is within this fraction of the depth found just outside the box in
    /// its row (left or right) is the floor or a wall running through the box, not the person.
    pub outside_ratio: f32,
}

impl Default for BoxMaskConfig {
    fn default() -> Self {
        Self {
            box_margin: 0.1,
            keypoint_score: 0.3,
            depth_band_m: 0.6,
            selfie_probability: 0.5,
            outside_ratio: 0.1,
        }
    }
}

/// The person's mask (full frame). `depth` gives the depth region; `probability` (selfie, per
/// pixel) fills depth holes; without either the whole (grown) box is the mask.
///
/// # Errors
/// [`Error::Input`] when `depth` or `probability` is not `(width, height)`.
pub fn box_mask(
    person: &PoseBox,
    width: u32,
    height: u32,
    depth: Option<&DepthImage>,
    probability: Option<&Image<f32>>,
    cfg: &BoxMaskConfig,
) -> Result<Mask> {
    for (what, size) in [
        ("depth", depth.map(Image::size)),
        ("selfie probability", probability.map(Image::size)),
    ] {
        if let Some(s) = size.filter(|s| *s != (width, height)) {
            return Err(Error::Input(format!(
                "{what} {s:?} is not the frame's size {:?}",
                (width, height)
            )));
        }
    }
    let [x0, y0, x1, y1] = grown_box(person.bbox, width, height, cfg.box_margin);
    let w = width as usize;
    let in_box = |i: usize| {
        let (x, y) = ((i % w) as u32, (i / w) as u32);
        (x0..=x1).contains(&x) && (y0..=y1).contains(&y)
    };
    let selfie = |i: usize| probability.is_some_and(|p| p.as_slice()[i] >= cfg.selfie_probability);
    let Some(depth) = depth else {
        let data = (0..w * height as usize)
            .map(|i| in_box(i) && (probability.is_none() || selfie(i)))
            .collect();
        return Ok(Image::from_vec(width, height, data)?);
    };
    let d = depth.as_slice();
    let seeds = seeds(person, depth, cfg.keypoint_score);
    let person_depth = median(seeds.iter().map(|&(_, z)| z).collect())
        .or_else(|| median(box_depths(depth, [x0, y0, x1, y1])));
    let Some(person_depth) = person_depth else {
        // No depth anywhere in the box: only the selfie pixels (or the box) can say.
        let data = (0..d.len())
            .map(|i| in_box(i) && (probability.is_none() || selfie(i)))
            .collect();
        return Ok(Image::from_vec(width, height, data)?);
    };
    let beside = row_depths_beside(depth, [x0, y0, x1, y1]);
    let near = |i: usize| {
        let z = d[i];
        let continues = beside[i / w - y0 as usize]
            .iter()
            .flatten()
            .any(|&b| (z - b).abs() <= cfg.outside_ratio * b);
        // The selfie model, where it sees a person, overrules the row test (feet stand at the
        // floor's depth).
        (z - person_depth).abs() <= cfg.depth_band_m && (!continues || selfie(i))
    };
    let candidates = Image::from_vec(
        width,
        height,
        (0..d.len())
            .map(|i| {
                in_box(i)
                    && if d[i] > 0.0 {
                        near(i)
                    } else {
                        probability.is_none() || selfie(i)
                    }
            })
            .collect(),
    )?;
    let components = depth_components(
        &candidates,
        Some(depth),
        &ComponentConfig {
            depth_outlier_m: cfg.depth_band_m,
            min_area_fraction: 0.0,
            ..ComponentConfig::default()
        },
    )?;
    // The components the keypoints fall on; with no keypoint on a component (all keypoints
    // on holes), the largest one.
    let mut keep: Vec<&Mask> = components
        .iter()
        .filter(|c| seeds.iter().any(|&(i, _)| c.as_slice()[i]))
        .collect();
    if keep.is_empty() {
        keep.extend(components.first());
    }
    let data = (0..d.len())
        .map(|i| {
            keep.iter().any(|c| c.as_slice()[i])
                || (in_box(i) && selfie(i) && (d[i] == 0.0 || near(i)))
        })
        .collect();
    Ok(Image::from_vec(width, height, data)?)
}

/// The box grown by `margin` of its size per side, clamped to the frame, inclusive pixels.
fn grown_box(b: [f32; 4], width: u32, height: u32, margin: f32) -> [u32; 4] {
    let (mx, my) = (margin * (b[2] - b[0]), margin * (b[3] - b[1]));
    let clamp = |v: f32, n: u32| v.floor().clamp(0.0, (n - 1) as f32) as u32;
    [
        clamp(b[0] - mx, width),
        clamp(b[1] - my, height),
        clamp(b[2] + mx, width),
        clamp(b[3] + my, height),
    ]
}

/// Pixel index and depth of each confident keypoint inside the frame with valid depth (the
/// nearest valid depth in its 5×5 neighbourhood: keypoints sit on joints, often on edges).
fn seeds(person: &PoseBox, depth: &DepthImage, min_score: f32) -> Vec<(usize, f32)> {
    let (w, h) = depth.size();
    person
        .keypoints
        .iter()
        .filter(|k| k[2] >= min_score && k[0] >= 0.0 && k[1] >= 0.0)
        .filter_map(|k| {
            let (x, y) = (k[0] as u32, k[1] as u32);
            if x >= w || y >= h {
                return None;
            }
            let mut best: Option<(u32, f32)> = None;
            for yy in y.saturating_sub(2)..(y + 3).min(h) {
                for xx in x.saturating_sub(2)..(x + 3).min(w) {
                    let z = *depth.get(xx, yy);
                    let r = xx.abs_diff(x) + yy.abs_diff(y);
                    if z > 0.0 && best.is_none_or(|(rb, _)| r < rb) {
                        best = Some((r, z));
                    }
                }
            }
            best.map(|(_, z)| ((y * w + x) as usize, z))
        })
        .collect()
}

/// Per box row, the median valid depth of the few pixels just left and just right of the box
/// (`None` at the frame's border or without depth there): the floor and walls continue past a
/// person's box at the same depth, the person does not.
fn row_depths_beside(depth: &DepthImage, [x0, y0, x1, y1]: [u32; 4]) -> Vec<[Option<f32>; 2]> {
    const STRIP: u32 = 6;
    let w = depth.width();
    let strip = |y: u32, xs: std::ops::Range<u32>| {
        median(xs.map(|x| *depth.get(x, y)).filter(|z| *z > 0.0).collect())
    };
    (y0..=y1)
        .map(|y| {
            [
                (x0 > 0)
                    .then(|| strip(y, x0.saturating_sub(STRIP)..x0))
                    .flatten(),
                (x1 + 1 < w)
                    .then(|| strip(y, x1 + 1..(x1 + 1 + STRIP).min(w)))
                    .flatten(),
            ]
        })
        .collect()
}

/// Valid depths of the box's central third (columns) and middle rows: where a person's torso is.
fn box_depths(depth: &DepthImage, [x0, y0, x1, y1]: [u32; 4]) -> Vec<f32> {
    let (cw, ch) = ((x1 - x0) / 3, (y1 - y0) / 4);
    let mut v = Vec::new();
    for y in y0 + ch..=y1 - ch {
        for x in x0 + cw..=x1 - cw {
            let z = *depth.get(x, y);
            if z > 0.0 {
                v.push(z);
            }
        }
    }
    v
}

fn median(mut v: Vec<f32>) -> Option<f32> {
    if v.is_empty() {
        return None;
    }
    let mid = v.len() / 2;
    Some(*v.select_nth_unstable_by(mid, f32::total_cmp).1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::multipose::KEYPOINTS;

    /// A 60×40 frame: wall at 3 m, a "person" block at 1.5 m over x 20..30, y 5..35, with a
    /// depth hole at its top (hair) and a chair at 1.4 m beside it but outside the box.
    fn scene() -> (DepthImage, PoseBox) {
        let mut depth = Image::new(60, 40, 3.0f32);
        for y in 5..35 {
            for x in 20..30 {
                *depth.get_mut(x, y) = if y < 8 { 0.0 } else { 1.5 };
            }
        }
        for y in 20..35 {
            for x in 45..55 {
                *depth.get_mut(x, y) = 1.4;
            }
        }
        let mut keypoints = [[0.0; 3]; KEYPOINTS];
        for (k, kp) in keypoints.iter_mut().enumerate() {
            *kp = [24.0, 9.0 + k as f32 * 1.5, 0.8];
        }
        let person = PoseBox {
            bbox: [19.0, 4.0, 31.0, 36.0],
            score: 0.7,
            keypoints,
        };
        (depth, person)
    }

    #[test]
    fn the_mask_is_the_depth_region_of_the_keypoints_inside_the_box() {
        let (depth, person) = scene();
        let cfg = BoxMaskConfig::default();
        let m = box_mask(&person, 60, 40, Some(&depth), None, &cfg).unwrap();
        assert!(*m.get(25, 20) && *m.get(20, 34), "person pixels");
        assert!(*m.get(25, 6), "hole in the person's depth, inside the box");
        assert!(!*m.get(17, 20) && !*m.get(33, 20), "wall beside the person");
        assert!(!*m.get(50, 25), "the chair is outside the box");
        let wall_in_box = (19..=31)
            .filter(|&x| !(20..30).contains(&x))
            .any(|x| *m.get(x, 20));
        assert!(!wall_in_box, "wall pixels inside the box");
    }

    #[test]
    fn the_floor_running_through_the_box_is_not_the_person() {
        let (mut depth, person) = scene();
        // A floor over the bottom rows: its depth at each row is the same inside and outside
        // the box, and reaches the person's at the feet (where, without the selfie model, the
        // feet go with the floor).
        for y in 30..40 {
            for x in 0..60 {
                if !(20..30).contains(&x) || y >= 35 {
                    *depth.get_mut(x, y) = 1.2 + 0.1 * (40 - y) as f32;
                }
            }
        }
        let m = box_mask(
            &person,
            60,
            40,
            Some(&depth),
            None,
            &BoxMaskConfig::default(),
        )
        .unwrap();
        assert!(*m.get(25, 32), "the person's legs");
        assert!(!*m.get(22, 37) && !*m.get(19, 33), "floor inside the box");
    }

    #[test]
    fn without_depth_the_selfie_pixels_inside_the_box_are_the_mask() {
        let (_, person) = scene();
        let mut p = Image::new(60, 40, 0.0f32);
        *p.get_mut(25, 20) = 0.9;
        *p.get_mut(50, 20) = 0.9; // outside the box: not the person
        let m = box_mask(&person, 60, 40, None, Some(&p), &BoxMaskConfig::default()).unwrap();
        assert_eq!(crate::area(&m), 1);
        assert!(*m.get(25, 20));
    }

    #[test]
    fn a_probability_map_of_another_size_is_an_error() {
        let (depth, person) = scene();
        let p = Image::new(10, 10, 0.0f32);
        let e = box_mask(
            &person,
            60,
            40,
            Some(&depth),
            Some(&p),
            &BoxMaskConfig::default(),
        );
        assert!(e.unwrap_err().to_string().contains("selfie probability"));
    }
}
