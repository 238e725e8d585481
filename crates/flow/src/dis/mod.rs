//! Dense Inverse Search (Kroeger, Timofte, Dai, Van Gool, ECCV 2016): coarse to fine over an
//! image pyramid, each level runs the patch inverse search, densifies the patch flows and
//! refines them variationally; the finest computed level is upsampled to the input size.
//!
//! The presets carry OpenCV's `DISOpticalFlow` preset names so the two can be compared
//! side by side (`bench/flow_vs_opencv.py`).

mod densify;
mod search;
mod variational;

pub use variational::VariationalConfig;

use splat_core::RgbImage;

use crate::plane::Plane;
use crate::{Error, FlowField, OpticalFlow, Result};

/// Speed/accuracy presets, named after OpenCV's (see [`DisConfig::preset`] for the values).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "lowercase")
)]
pub enum Preset {
    /// Finest level ¼ resolution, 8 px patches every 4 px, 12 iterations, no refinement.
    UltraFast,
    /// ¼ resolution, 8 px patches every 4 px, 12 iterations, 3×4 refinement iterations.
    Fast,
    /// ½ resolution, 12 px patches every 4 px, 12 iterations, 4×4 refinement iterations.
    Medium,
    /// Full resolution, 12 px patches every 3 px, 25 iterations, 5×5 refinement iterations.
    Accurate,
}

impl std::str::FromStr for Preset {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "ultrafast" => Ok(Self::UltraFast),
            "fast" => Ok(Self::Fast),
            "medium" => Ok(Self::Medium),
            "accurate" => Ok(Self::Accurate),
            other => Err(Error::Invalid(format!(
                "unknown preset {other:?} (ultrafast, fast, medium, accurate)"
            ))),
        }
    }
}

/// DIS parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DisConfig {
    /// Finest pyramid level computed (0 = input resolution); the result is upsampled.
    pub finest_scale: usize,
    /// Coarsest level; `None` picks it from the image and patch sizes.
    pub coarsest_scale: Option<usize>,
    /// Patch edge (pixels).
    pub patch_size: usize,
    /// Distance between patch corners (pixels).
    pub patch_stride: usize,
    /// Gauss–Newton iterations per patch and level.
    pub iterations: usize,
    /// Variational refinement per level.
    pub variational: VariationalConfig,
}

impl DisConfig {
    /// The parameters of a preset.
    pub fn preset(p: Preset) -> Self {
        // Fast and Medium are tuned on `bench/flow_vs_opencv.py` for the least work that
        // still beats the endpoint error of OpenCV's preset of the same name (its MEDIUM
        // uses stride 3, 25 iterations and 5×5 refinement iterations; here the refinement
        // converges further per iteration, so stride 4 and 12 iterations suffice).
        let (finest_scale, patch_size, patch_stride, iterations, fixed_point, sor) = match p {
            Preset::UltraFast => (2, 8, 4, 12, 0, 0),
            Preset::Fast => (2, 8, 4, 12, 3, 4),
            Preset::Medium => (1, 12, 4, 12, 4, 4),
            Preset::Accurate => (0, 12, 3, 25, 5, 5),
        };
        Self {
            finest_scale,
            coarsest_scale: None,
            patch_size,
            patch_stride,
            iterations,
            variational: VariationalConfig {
                fixed_point_iterations: fixed_point,
                sor_iterations: sor,
                ..VariationalConfig::default()
            },
        }
    }

    fn validate(&self) -> Result<()> {
        if self.patch_size < 2 || self.patch_stride == 0 || self.patch_stride > self.patch_size {
            return Err(Error::Invalid(format!(
                "patch size {} and stride {} (need size ≥ 2 and 1 ≤ stride ≤ size)",
                self.patch_size, self.patch_stride
            )));
        }
        Ok(())
    }

    /// The coarsest level for a `w × h` input: the largest displacement the search can
    /// recover grows with it, but a level must still hold a few patches.
    fn coarsest_for(&self, w: usize, h: usize) -> usize {
        if let Some(c) = self.coarsest_scale {
            return c.max(self.finest_scale);
        }
        let ps = self.patch_size as f64;
        let by_long = ((w.max(h) as f64 / (4.0 * ps)).log2() + 0.5).floor();
        let by_short = (w.min(h) as f64 / ps).log2().floor();
        (by_long.min(by_short).max(0.0) as usize).max(self.finest_scale)
    }
}

impl Default for DisConfig {
    fn default() -> Self {
        Self::preset(Preset::Medium)
    }
}

/// The DIS flow method.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Dis {
    /// Parameters.
    pub config: DisConfig,
}

impl Dis {
    /// DIS with a preset's parameters.
    pub fn new(preset: Preset) -> Self {
        Self {
            config: DisConfig::preset(preset),
        }
    }

    /// Flow between two luminance planes (0–255) of equal size.
    pub(crate) fn flow_planes(&self, a: &Plane, b: &Plane) -> Result<FlowField> {
        let cfg = &self.config;
        cfg.validate()?;
        let coarsest = cfg.coarsest_for(a.w, a.h);
        let (mut p0, mut p1) = (vec![a.clone()], vec![b.clone()]);
        for _ in 0..coarsest {
            let (n0, n1) = (p0[p0.len() - 1].half(), p1[p1.len() - 1].half());
            p0.push(n0);
            p1.push(n1);
        }
        if p0[coarsest].w < cfg.patch_size || p0[coarsest].h < cfg.patch_size {
            return Err(Error::Invalid(format!(
                "{}×{} input is too small for {} px patches at level {coarsest}",
                a.w, a.h, cfg.patch_size
            )));
        }
        // Borders let patches move past the image edge without per-pixel clamping.
        let border = 2 * cfg.patch_size;
        let mut flow: Vec<[f32; 2]> = vec![[0.0; 2]; p0[coarsest].w * p0[coarsest].h];
        let mut size = (p0[coarsest].w, p0[coarsest].h);
        for s in (cfg.finest_scale..=coarsest).rev() {
            let (i0, i1) = (&p0[s], &p1[s]);
            if (i0.w, i0.h) != size {
                flow = upsample(&flow, size, (i0.w, i0.h));
                size = (i0.w, i0.h);
            }
            let (gx, gy) = i0.gradients();
            let i1p = i1.padded(border);
            let level = search::SearchLevel {
                i0,
                i1: &i1p,
                gx: &gx,
                gy: &gy,
                border,
            };
            let patches = search::inverse_search(
                &level,
                &flow,
                cfg.patch_size,
                cfg.patch_stride,
                cfg.iterations,
            );
            flow = densify::densify(&patches, i0, &i1p, border);
            variational::refine(i0, i1, &mut flow, &cfg.variational);
        }
        let field = FlowField::from_uv(size.0 as u32, size.1 as u32, flow)?;
        Ok(if size == (a.w, a.h) {
            field
        } else {
            field.resized(a.w as u32, a.h as u32)
        })
    }
}

/// Flow of a `from`-sized level resampled to `to` (displacements scaled with the size).
fn upsample(flow: &[[f32; 2]], from: (usize, usize), to: (usize, usize)) -> Vec<[f32; 2]> {
    let field =
        FlowField::from_uv(from.0 as u32, from.1 as u32, flow.to_vec()).expect("level-sized flow");
    field.resized(to.0 as u32, to.1 as u32).uv().to_vec()
}

impl OpticalFlow for Dis {
    fn flow(&self, a: &RgbImage, b: &RgbImage) -> Result<FlowField> {
        crate::same_size(a, b)?;
        self.flow_planes(&Plane::gray(a), &Plane::gray(b))
    }
}
