//! Losses of the appearance constraint (eq. 3), each returning its value and its gradient with
//! respect to the rendered image.
//!
//! - [`l1`]: mean absolute colour error.
//! - [`ssim`]: mean SSIM with the 11×11 Gaussian window (σ = 1.5) and zero padding of 3DGS.
//! - [`photometric`]: L_P = λ·L1 + (1 − λ)·(1 − SSIM) (eq. 3).
//! - [`depth_l1`]: L_D, mean absolute depth error over pixels with a valid observation.
//!
//! Means are taken over the selected pixels (all, or those of a mask) and, for colour, the
//! three channels.

use rayon::prelude::*;

use crate::{DepthImage, Error, Image, Mask, Result, RgbImage};

/// Weight of the L1 term in L_P. The paper leaves λ open; 0.8 is 3DGS's and Gaussian-SLAM's.
pub const DEFAULT_LAMBDA_L1: f64 = 0.8;
/// λ_P of the paper (§VII-A3): weight of L_P in λ_P·L_P + λ_D·L_D.
pub const DEFAULT_LAMBDA_P: f64 = 0.6;
/// λ_D of the paper (§VII-A3): weight of L_D.
pub const DEFAULT_LAMBDA_D: f64 = 0.4;

const SSIM_C1: f32 = 0.01 * 0.01;
const SSIM_C2: f32 = 0.03 * 0.03;
const WINDOW_RADIUS: usize = 5;
const WINDOW_SIGMA: f32 = 1.5;

/// A loss value and its gradient with respect to the rendered image.
#[derive(Clone, Debug, PartialEq)]
pub struct Loss<G> {
    /// The loss (for SSIM: the similarity itself).
    pub value: f64,
    /// d value / d rendered image.
    pub grad: G,
    /// Pixels the mean was taken over; 0 means nothing was compared.
    pub pixels: usize,
}

fn check_pair<A, B>(
    what: &str,
    rendered: &Image<A>,
    target: &Image<B>,
    mask: Option<&Mask>,
) -> Result<()> {
    let (w, h) = rendered.size();
    target.check_size(&format!("{what}: target"), w, h)?;
    if let Some(m) = mask {
        m.check_size(&format!("{what}: mask"), w, h)?;
    }
    Ok(())
}

fn selected(mask: Option<&Mask>, i: usize) -> bool {
    mask.is_none_or(|m| m.as_slice()[i])
}

/// Mean |rendered − target| over selected pixels and channels.
///
/// # Errors
/// [`Error::SizeMismatch`] when the images or mask differ in size.
pub fn l1(rendered: &RgbImage, target: &RgbImage, mask: Option<&Mask>) -> Result<Loss<RgbImage>> {
    check_pair("l1", rendered, target, mask)?;
    let (value, grad, entries) = mean_abs(
        rendered
            .as_slice()
            .iter()
            .zip(target.as_slice())
            .enumerate()
            .flat_map(|(i, (r, t))| (0..3).map(move |c| selected(mask, i).then(|| r[c] - t[c]))),
    );
    let grad = grad.chunks_exact(3).map(|g| [g[0], g[1], g[2]]).collect();
    Ok(Loss {
        value,
        grad: Image::from_vec(rendered.width(), rendered.height(), grad)?,
        pixels: entries / 3,
    })
}

/// Mean |d| over the selected differences (`None` = not selected) and its gradient sign(d)/n,
/// with the number of selected entries.
fn mean_abs(diffs: impl Iterator<Item = Option<f32>>) -> (f64, Vec<f32>, usize) {
    let mut sum = 0.0f64;
    let mut n = 0usize;
    let mut grad: Vec<f32> = diffs
        .map(|d| {
            d.map_or(0.0, |d| {
                sum += f64::from(d.abs());
                n += 1;
                sign(d)
            })
        })
        .collect();
    if n == 0 {
        return (0.0, grad, 0);
    }
    let scale = 1.0 / n as f32;
    grad.iter_mut().for_each(|g| *g *= scale);
    (sum / n as f64, grad, n)
}

/// Sign with sign(0) = 0 (the subgradient L1 uses at a perfect match).
fn sign(d: f32) -> f32 {
    if d > 0.0 {
        1.0
    } else if d < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Mean |rendered − observed| over pixels whose observed depth is valid (> 0 and finite) and
/// selected by `mask`.
///
/// # Errors
/// [`Error::SizeMismatch`] when the images or mask differ in size.
pub fn depth_l1(
    rendered: &DepthImage,
    observed: &DepthImage,
    mask: Option<&Mask>,
) -> Result<Loss<DepthImage>> {
    check_pair("depth_l1", rendered, observed, mask)?;
    let (value, grad, pixels) = mean_abs(
        rendered
            .as_slice()
            .iter()
            .zip(observed.as_slice())
            .enumerate()
            .map(|(i, (&r, &o))| (o > 0.0 && o.is_finite() && selected(mask, i)).then_some(r - o)),
    );
    Ok(Loss {
        value,
        grad: Image::from_vec(rendered.width(), rendered.height(), grad)?,
        pixels,
    })
}

/// L_P = λ·L1 + (1 − λ)·(1 − SSIM) (eq. 3); `lambda_l1` is λ ([`DEFAULT_LAMBDA_L1`]).
///
/// # Errors
/// [`Error::SizeMismatch`] when the images or mask differ in size, [`Error::InvalidOption`]
/// when λ is outside [0, 1].
pub fn photometric(
    rendered: &RgbImage,
    target: &RgbImage,
    lambda_l1: f32,
    mask: Option<&Mask>,
) -> Result<Loss<RgbImage>> {
    if !(0.0..=1.0).contains(&lambda_l1) {
        return Err(Error::InvalidOption {
            reason: format!("photometric λ {lambda_l1} outside [0, 1]"),
        });
    }
    let l = l1(rendered, target, mask)?;
    let s = ssim(rendered, target, mask)?;
    let (a, b) = (lambda_l1, 1.0 - lambda_l1);
    let grad = l
        .grad
        .as_slice()
        .iter()
        .zip(s.grad.as_slice())
        .map(|(gl, gs)| std::array::from_fn(|c| a * gl[c] - b * gs[c]))
        .collect();
    Ok(Loss {
        value: f64::from(a) * l.value + f64::from(b) * (1.0 - s.value),
        grad: Image::from_vec(rendered.width(), rendered.height(), grad)?,
        pixels: l.pixels,
    })
}

/// Weights of the appearance constraint λ_P·L_P + λ_D·L_D (the paper's loss everywhere).
///
/// Weights are configuration values, kept in f64 so the Gauss–Newton tracker uses them as
/// written; the image kernels round them to f32.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields, default)
)]
pub struct AppearanceWeights {
    /// λ_P.
    pub lambda_p: f64,
    /// λ_D.
    pub lambda_d: f64,
    /// λ inside L_P.
    pub lambda_l1: f64,
}

impl Default for AppearanceWeights {
    fn default() -> Self {
        Self {
            lambda_p: DEFAULT_LAMBDA_P,
            lambda_d: DEFAULT_LAMBDA_D,
            lambda_l1: DEFAULT_LAMBDA_L1,
        }
    }
}

/// λ_P·L_P(colour) + λ_D·L_D(depth) and its image gradients, ready for `Render::backward`.
#[derive(Clone, Debug, PartialEq)]
pub struct AppearanceLoss {
    /// The weighted loss.
    pub value: f64,
    /// d value / d rendered colour.
    pub v_color: RgbImage,
    /// d value / d rendered depth (eq. 2).
    pub v_depth: DepthImage,
}

impl AppearanceLoss {
    /// The gradients as backward-pass input.
    pub fn grads(&self) -> crate::ImageGrads<'_> {
        crate::ImageGrads {
            color: Some(&self.v_color),
            depth: Some(&self.v_depth),
            alpha: None,
        }
    }
}

/// The appearance constraint of a render (colour, eq. 2 depth) against an observation, over
/// the pixels `mask` selects (all without one; e.g. the static ones).
///
/// # Errors
/// As [`photometric`] and [`depth_l1`].
pub fn appearance(
    color: &RgbImage,
    depth: &DepthImage,
    observed_rgb: &RgbImage,
    observed_depth: &DepthImage,
    w: AppearanceWeights,
    mask: Option<&Mask>,
) -> Result<AppearanceLoss> {
    let lp = photometric(color, observed_rgb, w.lambda_l1 as f32, mask)?;
    let ld = depth_l1(depth, observed_depth, mask)?;
    let (lambda_p, lambda_d) = (w.lambda_p as f32, w.lambda_d as f32);
    let mut v_color = lp.grad;
    for g in v_color.as_mut_slice() {
        g.iter_mut().for_each(|c| *c *= lambda_p);
    }
    let mut v_depth = ld.grad;
    v_depth
        .as_mut_slice()
        .iter_mut()
        .for_each(|g| *g *= lambda_d);
    Ok(AppearanceLoss {
        // The f32 weights the gradients used, so the value is the loss they descend.
        value: f64::from(lambda_p) * lp.value + f64::from(lambda_d) * ld.value,
        v_color,
        v_depth,
    })
}

/// The normalised 1D Gaussian window.
fn window() -> [f32; 2 * WINDOW_RADIUS + 1] {
    let mut w: [f32; 2 * WINDOW_RADIUS + 1] = std::array::from_fn(|i| {
        let x = i as f32 - WINDOW_RADIUS as f32;
        (-x * x / (2.0 * WINDOW_SIGMA * WINDOW_SIGMA)).exp()
    });
    let sum: f32 = w.iter().sum();
    w.iter_mut().for_each(|v| *v /= sum);
    w
}

/// "Same" separable Gaussian filtering with zero padding. The window is symmetric, so this is
/// also the adjoint of itself, which the SSIM gradient relies on.
fn blur(src: &[f32], width: usize, height: usize) -> Vec<f32> {
    let w = window();
    let r = WINDOW_RADIUS;
    // Horizontal pass over a zero-padded copy of each row: a fixed 11-tap loop without bounds
    // tests, which vectorises across x.
    let mut tmp = vec![0.0f32; src.len()];
    tmp.par_chunks_mut(width).enumerate().for_each(|(y, row)| {
        let mut pad = vec![0.0f32; width + 2 * r];
        pad[r..r + width].copy_from_slice(&src[y * width..(y + 1) * width]);
        // Tap-major: each tap is an element-wise multiply-add over the row.
        for (k, &wk) in w.iter().enumerate() {
            for (out, v) in row.iter_mut().zip(&pad[k..k + width]) {
                *out += wk * v;
            }
        }
    });
    let mut dst = vec![0.0f32; src.len()];
    dst.par_chunks_mut(width).enumerate().for_each(|(y, row)| {
        for (k, &wk) in w.iter().enumerate() {
            let Some(yy) = (y + k).checked_sub(r).filter(|&yy| yy < height) else {
                continue;
            };
            let s = &tmp[yy * width..(yy + 1) * width];
            for (o, v) in row.iter_mut().zip(s) {
                *o += wk * v;
            }
        }
    });
    dst
}

/// Mean SSIM(rendered, target) over selected pixels and channels, and its gradient with
/// respect to `rendered`.
///
/// # Errors
/// [`Error::SizeMismatch`] when the images or mask differ in size.
pub fn ssim(rendered: &RgbImage, target: &RgbImage, mask: Option<&Mask>) -> Result<Loss<RgbImage>> {
    check_pair("ssim", rendered, target, mask)?;
    let (w, h) = (rendered.width() as usize, rendered.height() as usize);
    let n_px = w * h;
    let n = (0..n_px).filter(|&i| selected(mask, i)).count();
    let g = if n > 0 { 1.0 / (3 * n) as f32 } else { 0.0 };
    // Channels are independent: run them in parallel and combine in channel order.
    let channels: Vec<(f64, Vec<f32>)> = (0..3)
        .into_par_iter()
        .map(|c| {
            let x: Vec<f32> = rendered.as_slice().iter().map(|p| p[c]).collect();
            let y: Vec<f32> = target.as_slice().iter().map(|p| p[c]).collect();
            ssim_channel(&x, &y, (w, h), mask, g)
        })
        .collect();
    let value: f64 = channels.iter().map(|c| c.0).sum();
    let grad = (0..n_px)
        .map(|i| [channels[0].1[i], channels[1].1[i], channels[2].1[i]])
        .collect();
    Ok(Loss {
        value: value * f64::from(g),
        grad: Image::from_vec(rendered.width(), rendered.height(), grad)?,
        pixels: n,
    })
}

/// Pixels per parallel work item of the SSIM map; fixed so sums do not depend on threads.
const SSIM_CHUNK: usize = 4096;

/// Σ SSIM of one channel over selected pixels, and g·d(Σ SSIM)/dx.
fn ssim_channel(
    x: &[f32],
    y: &[f32],
    (w, h): (usize, usize),
    mask: Option<&Mask>,
    g: f32,
) -> (f64, Vec<f32>) {
    let n_px = w * h;
    let mu_x = blur(x, w, h);
    let mu_y = blur(y, w, h);
    let xx = blur(&x.iter().map(|v| v * v).collect::<Vec<_>>(), w, h);
    let yy = blur(&y.iter().map(|v| v * v).collect::<Vec<_>>(), w, h);
    let xy = blur(
        &x.iter().zip(y).map(|(a, b)| a * b).collect::<Vec<_>>(),
        w,
        h,
    );
    // Per pixel: SSIM and its partials with respect to the filtered maps
    // m1 = G*x, m2 = G*x², m3 = G*(x·y).
    let mut d1 = vec![0.0f32; n_px];
    let mut d2 = vec![0.0f32; n_px];
    let mut d3 = vec![0.0f32; n_px];
    let partial: Vec<f64> = d1
        .par_chunks_mut(SSIM_CHUNK)
        .zip(d2.par_chunks_mut(SSIM_CHUNK))
        .zip(d3.par_chunks_mut(SSIM_CHUNK))
        .enumerate()
        .map(|(chunk, ((d1, d2), d3))| {
            let mut sum = 0.0f64;
            for j in 0..d1.len() {
                let i = chunk * SSIM_CHUNK + j;
                if !selected(mask, i) {
                    continue;
                }
                let (mx, my) = (mu_x[i], mu_y[i]);
                let sxx = xx[i] - mx * mx;
                let syy = yy[i] - my * my;
                let sxy = xy[i] - mx * my;
                let a = 2.0 * mx * my + SSIM_C1;
                let b = 2.0 * sxy + SSIM_C2;
                let cc = mx * mx + my * my + SSIM_C1;
                let d = sxx + syy + SSIM_C2;
                let s = a * b / (cc * d);
                sum += f64::from(s);
                let ds_dmx = 2.0 * my * b / (cc * d) - s * 2.0 * mx / cc;
                let ds_dsxx = -s / d;
                let ds_dsxy = 2.0 * a / (cc * d);
                d1[j] = g * (ds_dmx - 2.0 * mx * ds_dsxx - my * ds_dsxy);
                d2[j] = g * ds_dsxx;
                d3[j] = g * ds_dsxy;
            }
            sum
        })
        .collect();
    let (b1, b2, b3) = (blur(&d1, w, h), blur(&d2, w, h), blur(&d3, w, h));
    let grad = (0..n_px)
        .map(|i| b1[i] + 2.0 * x[i] * b2[i] + y[i] * b3[i])
        .collect();
    (partial.iter().sum(), grad)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random_rgb(w: u32, h: u32, seed: u64) -> RgbImage {
        // A small LCG keeps the unit tests free of dependencies.
        let mut s = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        Image::from_vec(w, h, (0..w * h).map(|_| [next(), next(), next()]).collect()).unwrap()
    }

    /// SSIM evaluated straight from its definition, with 2D window sums.
    fn naive_ssim(x: &RgbImage, y: &RgbImage) -> f64 {
        let win = window();
        let (w, h) = (x.width() as isize, x.height() as isize);
        let r = WINDOW_RADIUS as isize;
        let mut total = 0.0f64;
        for c in 0..3 {
            for py in 0..h {
                for px in 0..w {
                    let mut m = [0.0f64; 5];
                    for dy in -r..=r {
                        for dx in -r..=r {
                            let (qx, qy) = (px + dx, py + dy);
                            if qx < 0 || qy < 0 || qx >= w || qy >= h {
                                continue;
                            }
                            let wt = f64::from(win[(dx + r) as usize] * win[(dy + r) as usize]);
                            let a = f64::from(x.get(qx as u32, qy as u32)[c]);
                            let b = f64::from(y.get(qx as u32, qy as u32)[c]);
                            m[0] += wt * a;
                            m[1] += wt * b;
                            m[2] += wt * a * a;
                            m[3] += wt * b * b;
                            m[4] += wt * a * b;
                        }
                    }
                    let (c1, c2) = (f64::from(SSIM_C1), f64::from(SSIM_C2));
                    let sxx = m[2] - m[0] * m[0];
                    let syy = m[3] - m[1] * m[1];
                    let sxy = m[4] - m[0] * m[1];
                    total += (2.0 * m[0] * m[1] + c1) * (2.0 * sxy + c2)
                        / ((m[0] * m[0] + m[1] * m[1] + c1) * (sxx + syy + c2));
                }
            }
        }
        total / (3 * w * h) as f64
    }

    #[test]
    fn ssim_matches_its_definition_and_is_one_on_equal_images() {
        let x = random_rgb(23, 17, 1);
        let y = random_rgb(23, 17, 2);
        let fast = ssim(&x, &y, None).unwrap().value;
        assert!((fast - naive_ssim(&x, &y)).abs() < 1e-5, "{fast}");
        assert!((ssim(&x, &x, None).unwrap().value - 1.0).abs() < 1e-5);
    }

    #[test]
    fn ssim_gradient_matches_finite_differences() {
        let x = random_rgb(20, 14, 3);
        let y = random_rgb(20, 14, 4);
        let mut mask = Mask::new(20, 14, true);
        *mask.get_mut(3, 3) = false;
        let s = ssim(&x, &y, Some(&mask)).unwrap();
        let eps = 1e-2;
        for (px, py, c) in [
            (0u32, 0u32, 0usize),
            (7, 5, 1),
            (19, 13, 2),
            (10, 2, 0),
            (3, 3, 1),
        ] {
            let mut xp = x.clone();
            xp.get_mut(px, py)[c] += eps;
            let mut xm = x.clone();
            xm.get_mut(px, py)[c] -= eps;
            let n = (ssim(&xp, &y, Some(&mask)).unwrap().value
                - ssim(&xm, &y, Some(&mask)).unwrap().value)
                / (2.0 * f64::from(eps));
            let a = f64::from(s.grad.get(px, py)[c]);
            assert!(
                (a - n).abs() < 1e-3 * n.abs().max(1e-3),
                "({px},{py},{c}): {a} vs {n}"
            );
        }
    }

    #[test]
    fn photometric_combines_l1_and_ssim() {
        let x = random_rgb(16, 16, 5);
        let y = random_rgb(16, 16, 6);
        let l = l1(&x, &y, None).unwrap().value;
        let s = ssim(&x, &y, None).unwrap().value;
        let p = photometric(&x, &y, 0.8, None).unwrap();
        assert!((p.value - (0.8 * l + 0.2 * (1.0 - s))).abs() < 1e-6);
        assert!(photometric(&x, &y, 1.5, None).is_err());
    }

    #[test]
    fn appearance_weights_both_terms_and_their_gradients() {
        let (x, y) = (random_rgb(12, 10, 7), random_rgb(12, 10, 8));
        let d = Image::new(12, 10, 2.0f32);
        let o = Image::new(12, 10, 2.5f32);
        let w = AppearanceWeights::default();
        let a = appearance(&x, &d, &y, &o, w, None).unwrap();
        let lp = photometric(&x, &y, w.lambda_l1 as f32, None).unwrap();
        let ld = depth_l1(&d, &o, None).unwrap();
        assert!((a.value - (0.6 * lp.value + 0.4 * ld.value)).abs() < 1e-6);
        assert!((a.v_depth.as_slice()[0] - 0.4 * ld.grad.as_slice()[0]).abs() < 1e-9);
        assert!((a.v_color.as_slice()[5][1] - 0.6 * lp.grad.as_slice()[5][1]).abs() < 1e-9);
    }

    #[test]
    fn depth_l1_ignores_invalid_observations() {
        let r = Image::from_vec(2, 2, vec![1.0, 2.0, 3.0, 4.0]).unwrap();
        let o = Image::from_vec(2, 2, vec![1.5, 0.0, f32::NAN, 3.0]).unwrap();
        let l = depth_l1(&r, &o, None).unwrap();
        assert_eq!(l.pixels, 2);
        assert!((l.value - 0.75).abs() < 1e-9);
        assert_eq!(l.grad.as_slice(), &[-0.5, 0.0, 0.0, 0.5]);
        let empty = depth_l1(&r, &Image::new(2, 2, 0.0), None).unwrap();
        assert_eq!((empty.pixels, empty.value), (0, 0.0));
    }
}
