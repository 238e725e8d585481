//! Densification (§2.2 of Kroeger et al.): each pixel's flow is the average of the patches
//! covering it, weighted by how well each patch's displacement explains that pixel.

use rayon::prelude::*;

use super::search::PatchFlow;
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
    let cols = covering(&patches.xs, patches.size, w);
    let rows = covering(&patches.ys, patches.size, h);
    let nx = patches.xs.len();
    let b = border as f32;
    let mut out = vec![[0.0f32; 2]; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(y, line)| {
        let (r0, r1) = rows[y];
        for (x, px) in line.iter_mut().enumerate() {
            let (c0, c1) = cols[x];
            let i0v = i0.at(x, y);
            let (mut su, mut sv, mut sw) = (0.0f32, 0.0f32, 0.0f32);
            for r in r0..r1 {
                for c in c0..c1 {
                    let u = patches.flow[r * nx + c];
                    let d = i1.sample(x as f32 + b + u[0], y as f32 + b + u[1]) - i0v;
                    let lambda = 1.0 / d.abs().max(1.0);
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
