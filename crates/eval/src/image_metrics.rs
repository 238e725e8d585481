//! Image metrics of a rendered view against the observed image: PSNR and SSIM, over all pixels
//! or the pixels of a mask (e.g. the static ones).

use splat_core::{Mask, RgbImage};

use crate::{Error, Result};

/// PSNR (dB) of `rendered` (clamped to [0, 1], as a display would show it) against `target`,
/// over the pixels selected by `mask` (all without one), for a peak of 1. A perfect match is
/// reported as 120 dB (MSE floored at 1e-12) rather than infinity.
///
/// # Errors
/// [`Error::Image`] when the sizes differ, [`Error::Degenerate`] when the mask selects nothing.
pub fn psnr(rendered: &RgbImage, target: &RgbImage, mask: Option<&Mask>) -> Result<f64> {
    check_sizes(rendered, target, mask)?;
    let selected = |i: usize| mask.is_none_or(|m| m.as_slice()[i]);
    let mut sse = 0.0f64;
    let mut n = 0usize;
    for (i, (a, b)) in rendered
        .as_slice()
        .iter()
        .zip(target.as_slice())
        .enumerate()
    {
        if selected(i) {
            sse += (0..3)
                .map(|c| f64::from(a[c].clamp(0.0, 1.0) - b[c]).powi(2))
                .sum::<f64>();
            n += 3;
        }
    }
    if n == 0 {
        return Err(Error::Degenerate(
            "PSNR over a mask that selects no pixel".into(),
        ));
    }
    let mse = sse / n as f64;
    Ok(-10.0 * mse.max(1e-12).log10())
}

/// Mean SSIM (11×11 Gaussian window, σ 1.5, as 3DGS evaluates it; splat-core's loss kernel)
/// of `rendered` against `target` over the pixels selected by `mask`.
///
/// # Errors
/// [`Error::Image`] when the sizes differ, [`Error::Degenerate`] when the mask selects nothing.
pub fn ssim(rendered: &RgbImage, target: &RgbImage, mask: Option<&Mask>) -> Result<f64> {
    let s = splat_core::loss::ssim(rendered, target, mask)?;
    if s.pixels == 0 {
        return Err(Error::Degenerate(
            "SSIM over a mask that selects no pixel".into(),
        ));
    }
    Ok(s.value)
}

fn check_sizes(rendered: &RgbImage, target: &RgbImage, mask: Option<&Mask>) -> Result<()> {
    let size = rendered.size();
    let sizes = [Some(target.size()), mask.map(Mask::size)];
    if let Some(other) = sizes.into_iter().flatten().find(|&s| s != size) {
        return Err(Error::Image(splat_core::Error::SizeMismatch {
            what: "image metric input".into(),
            expected: format!("{}×{}", size.0, size.1),
            got: format!("{}×{}", other.0, other.1),
        }));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use splat_core::Image;

    #[test]
    fn psnr_of_a_uniform_error_is_its_closed_form() {
        let a = Image::new(4, 3, [0.5f32; 3]);
        let b = Image::new(4, 3, [0.6f32; 3]);
        // MSE 0.01 → 20 dB.
        assert!((psnr(&a, &b, None).unwrap() - 20.0).abs() < 1e-5);
    }

    #[test]
    fn masked_psnr_sees_only_selected_pixels() {
        let a = Image::new(2, 1, [0.5f32; 3]);
        let mut b = a.clone();
        *b.get_mut(1, 0) = [0.0; 3];
        let left = Image::from_vec(2, 1, vec![true, false]).unwrap();
        assert!((psnr(&a, &b, Some(&left)).unwrap() - 120.0).abs() < 1e-9);
        assert!(psnr(&a, &b, None).unwrap() < 10.0);
        let none = Image::new(2, 1, false);
        assert!(matches!(
            psnr(&a, &b, Some(&none)),
            Err(Error::Degenerate(_))
        ));
    }

    #[test]
    fn psnr_clamps_the_render_and_checks_sizes() {
        let over = Image::new(2, 2, [1.5f32; 3]);
        let one = Image::new(2, 2, [1.0f32; 3]);
        assert!((psnr(&over, &one, None).unwrap() - 120.0).abs() < 1e-9);
        let small = Image::new(1, 2, [1.0f32; 3]);
        assert!(matches!(psnr(&over, &small, None), Err(Error::Image(_))));
    }

    #[test]
    fn ssim_is_one_for_equal_images_and_lower_otherwise() {
        let a = Image::from_vec(
            16,
            16,
            (0..256).map(|i| [(i % 7) as f32 / 7.0; 3]).collect(),
        )
        .unwrap();
        assert!((ssim(&a, &a, None).unwrap() - 1.0).abs() < 1e-6);
        let b = Image::new(16, 16, [0.5f32; 3]);
        assert!(ssim(&a, &b, None).unwrap() < 0.5);
    }
}
