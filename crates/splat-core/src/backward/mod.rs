//! Backward pass of the renderer: exact analytic gradients of a loss on the rendered colour,
//! depth and alpha with respect to every Gaussian parameter and the camera pose.

mod project;
mod rasterize;

use glam::{Vec3, Vec4};
use rayon::prelude::*;

use crate::bin::{GAUSSIAN_BLOCK, TILE};
use crate::project::project_gaussian;
use crate::rasterize::TILE_PIXELS;
use crate::render::{ForwardState, ViewState, per_tile, tile_major_index};
use crate::{DepthImage, Error, GaussianCloud, Image, Render, Result, RgbImage, Twist};
use project::{GaussianGrad, project_backward};
use rasterize::{SplatGrad, TileGradInput, backward_tile};

/// dL/d(rendered images), each the size of the rendered region; `None` = zero.
#[derive(Clone, Copy, Debug, Default)]
pub struct ImageGrads<'a> {
    /// dL/d colour.
    pub color: Option<&'a RgbImage>,
    /// dL/d depth (eq. 2, unnormalised).
    pub depth: Option<&'a DepthImage>,
    /// dL/d accumulated alpha.
    pub alpha: Option<&'a Image<f32>>,
}

impl ImageGrads<'_> {
    /// Checks that every gradient image is `width`×`height` (the rendered region).
    ///
    /// # Errors
    /// [`Error::SizeMismatch`] naming the first image of the wrong size.
    pub fn check_size(&self, width: u32, height: u32) -> Result<()> {
        if let Some(g) = self.color {
            g.check_size("colour gradient", width, height)?;
        }
        if let Some(g) = self.depth {
            g.check_size("depth gradient", width, height)?;
        }
        if let Some(g) = self.alpha {
            g.check_size("alpha gradient", width, height)?;
        }
        Ok(())
    }
}

/// Gradients of the loss, one entry per Gaussian in each array (same order as the cloud).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Gradients {
    /// dL/d means (world frame).
    pub means: Vec<Vec3>,
    /// dL/d log-scales.
    pub log_scales: Vec<Vec3>,
    /// dL/d rotation quaternions (x, y, z, w), through the normalisation.
    pub rotations: Vec<Vec4>,
    /// dL/d opacity logits.
    pub opacity_logits: Vec<f32>,
    /// dL/d degree-0 SH coefficients.
    pub sh_dc: Vec<Vec3>,
    /// dL/dξ for the left perturbation `camera_from_world ← exp(ξ)·camera_from_world`
    /// (see [`crate::pose`]).
    pub pose: Twist,
    /// |dL/d projected centre| in pixels, the screen-space signal 3DGS densifies on.
    pub mean2d_norm: Vec<f32>,
    /// Whether the Gaussian survived culling in this view.
    pub visible: Vec<bool>,
}

impl Render {
    /// Backpropagates image gradients to the Gaussians of `cloud` (the cloud this view was
    /// rendered from) and to the camera pose.
    ///
    /// # Errors
    /// [`Error::SizeMismatch`] when `cloud` is not the rendered cloud's size or a gradient image
    /// is not the rendered region's size.
    pub fn backward(&self, cloud: &GaussianCloud, grads: &ImageGrads) -> Result<Gradients> {
        let st = self.cpu_state()?;
        if cloud.len() != st.n_gaussians {
            return Err(Error::SizeMismatch {
                what: "cloud passed to backward".into(),
                expected: format!("{} Gaussians (as rendered)", st.n_gaussians),
                got: cloud.len().to_string(),
            });
        }
        grads.check_size(st.grid.region.width, st.grid.region.height)?;

        let splat_grads = self.splat_grads(st, grads);
        Ok(self.gaussian_grads(st, cloud, &splat_grads))
    }

    /// The forward state of a view splat-core rendered.
    fn cpu_state(&self) -> Result<&ForwardState> {
        match &self.state {
            ViewState::Cpu(st) => Ok(st),
            ViewState::Backend { .. } => Err(Error::Unsupported {
                reason: "backward of a view another backend rendered: call that backend's \
                         Rasterizer::backward"
                    .into(),
            }),
        }
    }

    /// Per-splat screen-space gradients, summed over tiles in a fixed order.
    fn splat_grads(&self, st: &ForwardState, grads: &ImageGrads) -> Vec<SplatGrad> {
        let grid = &st.grid;
        let width = grid.region.width as usize;
        let mut slots = vec![[0.0f32; 10]; st.bins.ids.len()];
        per_tile(&st.bins, &mut slots)
            .into_par_iter()
            .enumerate()
            .for_each(|(t, slots)| {
                let (start, end) = st.bins.ranges[t];
                if start == end {
                    return;
                }
                let origin = grid.origin(t);
                let mut input = TileGradInput {
                    v_color: [[[0.0; TILE]; TILE]; 3],
                    v_depth: [[0.0; TILE]; TILE],
                    v_alpha: [[0.0; TILE]; TILE],
                    t_final: [[1.0; TILE]; TILE],
                    last: [[0; TILE]; TILE],
                };
                for p in 0..TILE_PIXELS {
                    let (r, c) = (p / TILE, p % TILE);
                    let j = t * TILE_PIXELS + p;
                    input.t_final[r][c] = st.t_final[j];
                    input.last[r][c] = st.last[j];
                    let x = origin.0 as usize + c - grid.region.x as usize;
                    let y = origin.1 as usize + r - grid.region.y as usize;
                    if input.last[r][c] == 0 || x >= width || y >= grid.region.height as usize {
                        continue;
                    }
                    debug_assert_eq!(tile_major_index(grid, y * width + x), Some(j));
                    let i = y * width + x;
                    if let Some(g) = grads.color {
                        let v = g.as_slice()[i];
                        for ch in 0..3 {
                            input.v_color[ch][r][c] = v[ch];
                        }
                    }
                    if let Some(g) = grads.depth {
                        input.v_depth[r][c] = g.as_slice()[i];
                    }
                    if let Some(g) = grads.alpha {
                        input.v_alpha[r][c] = g.as_slice()[i];
                    }
                }
                backward_tile(
                    &input,
                    origin,
                    &st.bins.ids[start..end],
                    &st.splats,
                    &st.footprints,
                    st.background,
                    st.cam.min_alpha,
                    slots,
                );
            });

        // Sum each Gaussian's tile slots in sorted-intersection order (deterministic).
        let mut per_gaussian = vec![[0.0f32; 10]; st.n_gaussians];
        for (slot, &id) in slots.iter().zip(&st.bins.ids) {
            let acc = &mut per_gaussian[id as usize];
            for k in 0..10 {
                acc[k] += slot[k];
            }
        }
        per_gaussian
    }

    /// Chains splat gradients through the projection, per Gaussian, and sums the pose part
    /// over fixed blocks so the total does not depend on the thread count.
    fn gaussian_grads(
        &self,
        st: &ForwardState,
        cloud: &GaussianCloud,
        splat_grads: &[SplatGrad],
    ) -> Gradients {
        let n = cloud.len();
        let per: Vec<(GaussianGrad, f32, bool)> = (0..n)
            .into_par_iter()
            .map(|i| {
                if st.footprints[i].is_empty() {
                    return (GaussianGrad::default(), 0.0, false);
                }
                let proj = project_gaussian(
                    &st.cam,
                    cloud.means[i],
                    cloud.log_scales[i],
                    cloud.rotations[i],
                    cloud.opacity_logits[i],
                    cloud.sh_dc[i],
                )
                .expect("a Gaussian with a footprint projects again");
                let v = &splat_grads[i];
                let norm = (v[0] * v[0] + v[1] * v[1]).sqrt();
                (project_backward(&st.cam, &proj, v), norm, true)
            })
            .collect();
        let pose_parts: Vec<[f64; 6]> = per
            .par_chunks(GAUSSIAN_BLOCK)
            .map(|chunk| {
                let mut acc = [0.0f64; 6];
                for (g, _, _) in chunk {
                    let v = [g.pose_rho, g.pose_phi];
                    for k in 0..6 {
                        acc[k] += f64::from(v[k / 3][k % 3]);
                    }
                }
                acc
            })
            .collect();
        let mut pose = [0.0f64; 6];
        for part in pose_parts {
            for k in 0..6 {
                pose[k] += part[k];
            }
        }
        Gradients {
            means: per.iter().map(|p| p.0.mean).collect(),
            log_scales: per.iter().map(|p| p.0.log_scale).collect(),
            rotations: per.iter().map(|p| p.0.rotation).collect(),
            opacity_logits: per.iter().map(|p| p.0.opacity_logit).collect(),
            sh_dc: per.iter().map(|p| p.0.sh_dc).collect(),
            pose: Twist::from_array(pose),
            mean2d_norm: per.iter().map(|p| p.1).collect(),
            visible: per.iter().map(|p| p.2).collect(),
        }
    }
}
