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

/// Where a patch's displacement puts it in the padded I1: the top-left integer corner and
/// the bilinear weights every pixel of the patch shares (clamped like the search's warp).
struct Placement {
    x0: usize,
    y0: usize,
    w: [f32; 4],
}

/// The dense flow of the level: per pixel, Σ λ_i u_i / Σ λ_i over covering patches with
/// λ_i = 1 / max(1, |I1(x + u_i) − I0(x)|).
pub(crate) fn densify(patches: &PatchFlow, i0: &Plane, i1: &Plane, border: usize) -> Vec<[f32; 2]> {
    let (w, h) = (i0.w, i0.h);
    let ps = patches.size;
    let cols = covering(&patches.xs, ps, w);
    let rows = covering(&patches.ys, ps, h);
    let nx = patches.xs.len();
    let b = border as f32;
    let (max_x, max_y) = ((i1.w - ps - 1) as f32, (i1.h - ps - 1) as f32);
    let placements: Vec<Placement> = patches
        .flow
        .iter()
        .enumerate()
        .map(|(k, u)| {
            let (px, py) = (patches.xs[k % nx], patches.ys[k / nx]);
            let fx = (px as f32 + b + u[0]).clamp(0.0, max_x);
            let fy = (py as f32 + b + u[1]).clamp(0.0, max_y);
            let (ax, ay) = (fx.fract(), fy.fract());
            Placement {
                // Corner of the patch origin's sample, shifted back to the patch origin so
                // pixel (x, y) of the level reads at (x0 + x, y0 + y).
                x0: fx as usize - px,
                y0: fy as usize - py,
                w: [
                    (1.0 - ax) * (1.0 - ay),
                    ax * (1.0 - ay),
                    (1.0 - ax) * ay,
                    ax * ay,
                ],
            }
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
                    let p = &placements[k];
                    let j = (p.y0 + y) * wp + p.x0 + x;
                    let d = &i1.data;
                    let v = p.w[0] * d[j]
                        + p.w[1] * d[j + 1]
                        + p.w[2] * d[j + wp]
                        + p.w[3] * d[j + wp + 1];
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
