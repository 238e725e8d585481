//! Densification (§2.2 of Kroeger et al.): each pixel's flow is the average of the patches
//! covering it, weighted by how well each patch's displacement explains that pixel.

use rayon::prelude::*;

use super::search::{PatchFlow, Placement};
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
    let cols = covering(&patches.xs, ps, w);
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
    out.par_chunks_mut(w).enumerate().for_each(|(y, line)| {
        let (r0, r1) = rows[y];
        for (x, px) in line.iter_mut().enumerate() {
            let (c0, c1) = cols[x];
            let i0v = i0.at(x, y);
            let (mut su, mut sv, mut sw) = (0.0f32, 0.0f32, 0.0f32);
            for r in r0..r1 {
                for c in c0..c1 {
                    let k = r * nx + c;
                    let (dx, dy, w) = placements[k];
                    let j = (y as isize + dy) as usize * wp + (x as isize + dx) as usize;
                    let d = &i1.data;
                    let v = w[0] * d[j] + w[1] * d[j + 1] + w[2] * d[j + wp] + w[3] * d[j + wp + 1];
                    let lambda = 1.0 / (v - i0v).abs().max(1.0);
                    let u = patches.flow[k];
                    su += lambda * u[0];
                    sv += lambda * u[1];
                    sw += lambda;
                }
            }
            if sw > 0.0 {
                *px = [su / sw, sv / sw];
            }
        }
    });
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
