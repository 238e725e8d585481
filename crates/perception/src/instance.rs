//! Instances and instance maps: what every source of masks (networks, motion segmentation,
//! precomputed files) produces and the tracker consumes.

use splat_core::{Image, Mask};

use crate::{Error, Result};

/// What an instance is, for the mapping stage that takes it over (§IV): non-rigid humans on a
/// body model, rigid items moved by rigid transforms.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Class {
    /// A person (non-rigid, SMPL-attached Gaussians).
    Person,
    /// A rigid moving item.
    Item,
}

/// Inclusive pixel box `[x0, y0, x1, y1]`.
pub type BBox = [u32; 4];

/// One detected instance in one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Instance {
    /// Person or item.
    pub class: Class,
    /// Its pixels (full-frame mask).
    pub mask: Mask,
    /// Detection confidence in [0, 1] (mean network probability, or 1 for precomputed and
    /// motion masks).
    pub score: f32,
}

impl Instance {
    /// Number of pixels.
    pub fn area(&self) -> usize {
        area(&self.mask)
    }

    /// The tight box around the mask, `None` when it is empty.
    pub fn bbox(&self) -> Option<BBox> {
        bbox(&self.mask)
    }
}

/// Number of true pixels.
pub fn area(mask: &Mask) -> usize {
    mask.as_slice().iter().filter(|m| **m).count()
}

/// The tight box around the true pixels, `None` when there are none.
pub fn bbox(mask: &Mask) -> Option<BBox> {
    let w = mask.width() as usize;
    let mut b: Option<BBox> = None;
    for (i, _) in mask.as_slice().iter().enumerate().filter(|(_, m)| **m) {
        let (x, y) = ((i % w) as u32, (i / w) as u32);
        b = Some(match b {
            None => [x, y, x, y],
            Some([x0, y0, x1, y1]) => [x0.min(x), y0.min(y), x1.max(x), y1.max(y)],
        });
    }
    b
}

/// Intersection over union of two masks of one size (0 when both are empty).
///
/// # Errors
/// [`Error::Input`] for masks of different sizes.
pub fn iou(a: &Mask, b: &Mask) -> Result<f64> {
    if a.size() != b.size() {
        return Err(Error::Input(format!(
            "IoU of a {:?} and a {:?} mask",
            a.size(),
            b.size()
        )));
    }
    let (mut inter, mut union) = (0usize, 0usize);
    for (x, y) in a.as_slice().iter().zip(b.as_slice()) {
        inter += usize::from(*x && *y);
        union += usize::from(*x || *y);
    }
    Ok(if union == 0 {
        0.0
    } else {
        inter as f64 / union as f64
    })
}

/// The union of `masks`, each `width`×`height` (all false for none).
///
/// # Errors
/// [`Error::Input`] for a mask of another size.
pub fn union<'a>(
    masks: impl IntoIterator<Item = &'a Mask>,
    width: u32,
    height: u32,
) -> Result<Mask> {
    let mut u = Image::new(width, height, false);
    for m in masks {
        if m.size() != (width, height) {
            return Err(Error::Input(format!(
                "union of a {:?} mask into {width}×{height}",
                m.size()
            )));
        }
        for (a, b) in u.as_mut_slice().iter_mut().zip(m.as_slice()) {
            *a |= *b;
        }
    }
    Ok(u)
}

/// Instances painted into one id image: pixel = 1 + index of the instance covering it (later
/// instances win overlaps), 0 = none.
///
/// # Errors
/// [`Error::Input`] when the masks are not all `width`×`height` or there are more than 65 535.
pub fn id_image(instances: &[Instance], width: u32, height: u32) -> Result<Image<u16>> {
    if instances.len() > usize::from(u16::MAX) {
        return Err(Error::Input(format!(
            "{} instances do not fit 16-bit ids",
            instances.len()
        )));
    }
    let mut ids = Image::new(width, height, 0u16);
    for (k, inst) in instances.iter().enumerate() {
        if inst.mask.size() != (width, height) {
            return Err(Error::Input(format!(
                "instance {k} mask is {:?}, the frame {width}×{height}",
                inst.mask.size()
            )));
        }
        for (id, m) in ids.as_mut_slice().iter_mut().zip(inst.mask.as_slice()) {
            if *m {
                *id = k as u16 + 1;
            }
        }
    }
    Ok(ids)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn union_iou_and_id_image_agree_on_two_squares() {
        let square = |x0: u32| {
            let mut m = Image::new(8, 4, false);
            for y in 0..4 {
                for x in x0..x0 + 4 {
                    *m.get_mut(x, y) = true;
                }
            }
            m
        };
        let (a, b) = (square(0), square(2));
        let u = union([&a, &b], 8, 4).unwrap();
        assert_eq!((area(&u), bbox(&u)), (24, Some([0, 0, 5, 3])));
        assert!((iou(&a, &b).unwrap() - 8.0 / 24.0).abs() < 1e-12);
        let inst = |mask| Instance {
            class: Class::Item,
            mask,
            score: 1.0,
        };
        let ids = id_image(&[inst(a), inst(b)], 8, 4).unwrap();
        assert_eq!(&ids.as_slice()[..8], &[1, 1, 2, 2, 2, 2, 0, 0]);
        assert!(union([&Image::new(2, 2, false)], 8, 4).is_err());
    }
}
