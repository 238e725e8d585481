//! The window of a frame a foreground object occupies: item and human maps render, compare and
//! optimise on it rather than on the whole frame, which at the CPU's cost per pixel is most of their time.

use glam::Vec2;
use splat_core::{Frame, GaussianCloud, Image, Intrinsics, Mask, Pose};

/// Pixels added around what an item covers: its Gaussians' extent beyond their centres and
/// some motion.
const MARGIN_PX: u32 = 12;

/// A `w × h` window at `(x0, y0)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Window {
    x0: u32,
    y0: u32,
    w: u32,
    h: u32,
}

impl Window {
    /// Around `mask`'s pixels (`None` when there are none).
    pub(crate) fn around_mask(mask: &Mask) -> Option<Self> {
        let (w, h) = mask.size();
        let mut b = Bounds::default();
        for (i, _) in mask.as_slice().iter().enumerate().filter(|(_, m)| **m) {
            b.add((i as u32 % w) as f32, (i as u32 / w) as f32);
        }
        b.window(w, h)
    }

    /// Around the projections of `cloud`'s centres seen from `item_from_camera` (`None` when
    /// none lies in front of the camera and inside the image).
    pub(crate) fn around_cloud(
        cloud: &GaussianCloud,
        item_from_camera: &Pose,
        k: &Intrinsics,
    ) -> Option<Self> {
        let camera_from_item = item_from_camera.inverse();
        let mut b = Bounds::default();
        for m in &cloud.means {
            let c = camera_from_item.transform_point(m.as_dvec3());
            if c.z > 1e-3 {
                let p: Vec2 = k.project(c.as_vec3());
                b.add(p.x, p.y);
            }
        }
        b.window(k.width, k.height)
    }

    /// The window of `frame`, with its intrinsics.
    pub(crate) fn frame(&self, frame: &Frame) -> Frame {
        frame.cropped(self.x0, self.y0, self.w, self.h)
    }

    /// The window of an image of the frame's size (mask, depth).
    pub(crate) fn crop<T: Clone>(&self, image: &Image<T>) -> Image<T> {
        image.crop(self.x0, self.y0, self.w, self.h)
    }

    /// The window's intrinsics within `k`.
    pub(crate) fn intrinsics(&self, k: &Intrinsics) -> Intrinsics {
        k.cropped(self.x0, self.y0, self.w, self.h)
    }

    /// A window-sized mask placed into an empty `width × height` one.
    pub(crate) fn paste(&self, mask: &Mask, width: u32, height: u32) -> Mask {
        let mut full = Image::new(width, height, false);
        for y in 0..self.h {
            for x in 0..self.w {
                *full.get_mut(self.x0 + x, self.y0 + y) = *mask.get(x, y);
            }
        }
        full
    }
}

/// Running bounds of pixel positions.
struct Bounds {
    lo: Vec2,
    hi: Vec2,
}

impl Default for Bounds {
    fn default() -> Self {
        Self {
            lo: Vec2::splat(f32::INFINITY),
            hi: Vec2::splat(f32::NEG_INFINITY),
        }
    }
}

impl Bounds {
    fn add(&mut self, x: f32, y: f32) {
        self.lo = self.lo.min(Vec2::new(x, y));
        self.hi = self.hi.max(Vec2::new(x, y));
    }

    /// The bounds grown by the margin and clipped to a `width × height` image.
    fn window(&self, width: u32, height: u32) -> Option<Window> {
        let m = MARGIN_PX as f32;
        let x0 = (self.lo.x - m).floor().max(0.0);
        let y0 = (self.lo.y - m).floor().max(0.0);
        let x1 = (self.hi.x + m).ceil().min(width as f32 - 1.0);
        let y1 = (self.hi.y + m).ceil().min(height as f32 - 1.0);
        // A window needs at least 4 px a side (the tracker's and the renderer's smallest).
        (x1 - x0 >= 3.0 && y1 - y0 >= 3.0).then(|| Window {
            x0: x0 as u32,
            y0: y0 as u32,
            w: (x1 - x0) as u32 + 1,
            h: (y1 - y0) as u32 + 1,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mask_window_holds_the_mask_with_its_margin_and_pastes_back() {
        let mut m = Image::new(100, 80, false);
        for (x, y) in [(30, 20), (40, 35)] {
            *m.get_mut(x, y) = true;
        }
        let w = Window::around_mask(&m).unwrap();
        assert_eq!(
            w,
            Window {
                x0: 18,
                y0: 8,
                w: 35,
                h: 40
            }
        );
        assert_eq!(w.paste(&w.crop(&m), 100, 80), m);
        assert!(Window::around_mask(&Image::new(100, 80, false)).is_none());
        // Clipped at the border.
        let mut edge = Image::new(100, 80, false);
        *edge.get_mut(99, 79) = true;
        let w = Window::around_mask(&edge).unwrap();
        assert_eq!(
            w,
            Window {
                x0: 87,
                y0: 67,
                w: 13,
                h: 13
            }
        );
    }
}
