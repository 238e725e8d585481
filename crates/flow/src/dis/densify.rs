//! Densification (§2.2 of Kroeger et al.): each pixel's flow is the average of the patches
//! covering it, weighted by how well each patch's displacement explains that pixel.

use rayon::prelude::*;

use super::search::{PatchFlow, Placement, bilinear_row};
use crate::plane::Plane;

/// For each coordinate, the range of patch indices whose extent covers it.
fn covering(positions: &[usize], size: usize, len: usize) -> Vec<(usize, usize)> {
    let (mut lo, mut hi) = (0usize, 0usize);
    (0..len)
        .map(|x| {
            while hi < positions.len() && positions[hi] <= x {
                hi += 1;
            }
            while lo < hi && positions[lo] + size <= x {
                lo += 1;
            }
            (lo, hi)
        })
        .collect()
}

/// The dense flow of the level: per pixel, Σ λ_i u_i / Σ λ_i over covering patches with
/// λ_i = 1 / max(1, |I1(x + u_i) − I0(x)|).
pub(crate) fn densify(patches: &PatchFlow, i0: &Plane, i1: &Plane, border: usize) -> Vec<[f32; 2]> {
    let (w, h) = (i0.w, i0.h);
    let ps = patches.size;
    let rows = covering(&patches.ys, ps, h);
    let nx = patches.xs.len();
    let placements: Vec<(isize, isize, [f32; 4])> = patches
        .flow
        .iter()
        .enumerate()
        .map(|(k, u)| {
            let (px, py) = (patches.xs[k % nx], patches.ys[k / nx]);
            let p = Placement::new(i1, border, ps, (px, py), *u);
            // Offsets from the patch corner, so pixel (x, y) of the level reads at
            // (x + dx, y + dy); negative when the patch moved left or up past its padding,
            // but x + dx ≥ 0 for every pixel the patch covers.
            (
                p.x0 as isize - px as isize,
                p.y0 as isize - py as isize,
                p.w,
            )
        })
        .collect();
    let wp = i1.w;
    let mut out = vec![[0.0f32; 2]; w * h];
    // Each row scatters the segments of the patches over it into per-pixel sums, in patch
    // order, so each pixel sums its covering patches in the same order as a per-pixel loop
    // would; the 12-pixel segments share one set of bilinear weights and vectorise.
    out.par_chunks_mut(w).enumerate().for_each_init(
        || (vec![[0.0f32; 3]; w], vec![0.0f32; ps]),
        |(sums, warped), (y, line)| {
            sums.fill([0.0; 3]);
            let i0row = &i0.data[y * w..(y + 1) * w];
            let (r0, r1) = rows[y];
            for k in r0 * nx..r1 * nx {
                let (dx, dy, wt) = placements[k];
                let px = patches.xs[k % nx];
                let start = (y as isize + dy) as usize * wp + (px as isize + dx) as usize;
                bilinear_row(
                    warped,
                    &i1.data[start..][..ps + 1],
                    &i1.data[start + wp..][..ps + 1],
                    wt,
                );
                let u = patches.flow[k];
                let (seg, i0seg) = (&mut sums[px..px + ps], &i0row[px..px + ps]);
                for i in 0..ps {
                    let lambda = 1.0 / (warped[i] - i0seg[i]).abs().max(1.0);
                    let s = &mut seg[i];
                    s[0] += lambda * u[0];
                    s[1] += lambda * u[1];
                    s[2] += lambda;
                }
            }
            for (px, s) in line.iter_mut().zip(sums.iter()) {
                if s[2] > 0.0 {
                    *px = [s[0] / s[2], s[1] / s[2]];
                }
            }
        },
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patches_moved_past_their_padding_still_densify() {
        // Every patch displaced 60 px left and up, more than the 2 × 8 px padding: the reads
        // clamp to the padded image instead of wrapping, and the dense flow is the patches'.
        let (w, h, ps, border) = (40, 30, 8, 16);
        let mut i0 = Plane::new(w, h);
        i0.data
            .iter_mut()
            .enumerate()
            .for_each(|(i, v)| *v = (i % 7) as f32 * 10.0);
        let i1 = i0.padded(border);
        let xs = super::super::search::positions(w, ps, 4);
        let ys = super::super::search::positions(h, ps, 4);
        let patches = PatchFlow {
            size: ps,
            flow: vec![[-60.0, -60.0]; xs.len() * ys.len()],
            xs,
            ys,
        };
        let dense = densify(&patches, &i0, &i1, border);
        assert!(
            dense
                .iter()
                .all(|u| (u[0] + 60.0).abs() < 1e-3 && (u[1] + 60.0).abs() < 1e-3)
        );
    }

    #[test]
    fn every_pixel_is_covered_by_the_patches_that_contain_it() {
        let xs = super::super::search::positions(20, 8, 3);
        assert_eq!(xs, vec![0, 3, 6, 9, 12]);
        let cov = covering(&xs, 8, 20);
        for (x, (lo, hi)) in cov.iter().enumerate() {
            assert!(lo < hi, "pixel {x} uncovered");
            for p in &xs[*lo..*hi] {
                assert!(*p <= x && x < p + 8);
            }
            let all = xs.iter().filter(|p| **p <= x && x < **p + 8).count();
            assert_eq!(all, hi - lo);
        }
    }
}
