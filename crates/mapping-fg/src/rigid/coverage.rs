//! Which observed pixels an item's Gaussian centres lie on.
//!
//! The new-observation mask (§V-A2) asks the render: low alpha, or the observed surface in
//! front of the rendered one by a fraction of the depth. For a small item that misses the
//! faces it turns to the camera: its faces turned away, and the few Gaussians of a new face
//! grown over it, render within a few per cent of the observed depth (10 % of 2.6 m is more
//! than the synthetic box). The face then keeps few Gaussians, and the ICP against the depth
//! holds on to few centres there (docs/items.md, "Where the box's 1 cm slide came from").

use splat_core::{Frame, Image, Mask, Pose};

/// Pixels within this of a centre's own (x and y) are taken as its surface: the item's
/// Gaussians are born every second pixel (`[items.map.mapping.densify] stride = 2`).
const COVER_PX: i64 = 2;

/// The pixels with depth in `frame` that no centre lies on: none of `means` (item frame)
/// projects within `COVER_PX` of them with a depth within `gap_m` of the observed one.
pub(crate) fn bare_surface(
    means: &[glam::Vec3],
    frame: &Frame,
    camera_from_item: &Pose,
    gap_m: f32,
) -> Mask {
    let k = frame.intrinsics;
    let (w, h) = (i64::from(k.width), i64::from(k.height));
    let depth = frame.depth.as_slice();
    let mut covered = vec![false; depth.len()];
    for p in means {
        let c = camera_from_item.transform_point(p.as_dvec3()).as_vec3();
        if !(c.z > 0.0) {
            continue;
        }
        let q = k.project(c).round();
        let (x0, y0) = (q.x as i64, q.y as i64);
        for y in (y0 - COVER_PX).max(0)..=(y0 + COVER_PX).min(h - 1) {
            for x in (x0 - COVER_PX).max(0)..=(x0 + COVER_PX).min(w - 1) {
                let i = (y * w + x) as usize;
                covered[i] |= (depth[i] - c.z).abs() < gap_m;
            }
        }
    }
    let data = depth
        .iter()
        .zip(&covered)
        .map(|(&d, &c)| d > 0.0 && !c)
        .collect();
    Image::from_vec(k.width, k.height, data).expect("frame-sized")
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Vec2, Vec3};
    use splat_core::Intrinsics;

    /// A 40×30 view of a wall 2 m away, depth missing in its first column.
    fn wall() -> Frame {
        let k = Intrinsics::try_new(40.0, 40.0, 19.5, 14.5, 40, 30).unwrap();
        let depth = (0..40 * 30)
            .map(|i| if i % 40 == 0 { 0.0 } else { 2.0 })
            .collect();
        let depth = Image::from_vec(40, 30, depth).unwrap();
        Frame::try_new(0.0, Image::new(40, 30, [0.5; 3]), depth, k).unwrap()
    }

    /// Centres on the wall's left half, every second pixel, at `depth`.
    fn centres(frame: &Frame, depth: f32) -> Vec<Vec3> {
        let k = frame.intrinsics;
        let mut out = Vec::new();
        for y in (0..30).step_by(2) {
            for x in (0..20).step_by(2) {
                out.push(k.unproject(Vec2::new(x as f32, y as f32), depth));
            }
        }
        out
    }

    #[test]
    fn the_surface_the_centres_lie_on_is_covered_and_the_rest_bare() {
        let frame = wall();
        let bare = bare_surface(&centres(&frame, 2.01), &frame, &Pose::IDENTITY, 0.03);
        for y in 0..30 {
            for x in 0..40 {
                // Centres up to x = 18 cover up to x = 20; the column without depth never
                // counts as surface.
                let expected = x > 20;
                assert_eq!(*bare.get(x, y), expected, "pixel ({x}, {y})");
            }
        }
    }

    #[test]
    fn centres_behind_the_observed_surface_cover_nothing() {
        // A face turned away renders under the one in view; its centres lie behind it.
        let frame = wall();
        let bare = bare_surface(&centres(&frame, 2.1), &frame, &Pose::IDENTITY, 0.03);
        let count = bare.as_slice().iter().filter(|&&b| b).count();
        assert_eq!(count, 39 * 30);
    }
}
