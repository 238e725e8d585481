//! Ghosts: Gaussians of something that moved. A person who stood still for a while gets mapped
//! into the background; once they walk off, the pixels where they stood see the wall behind
//! them, the dynamic-mask sources mark those pixels (the rendered ghost disagrees with the
//! observed depth), and the ghost's Gaussians float in free space in front of the observed
//! surface. Such Gaussians are removed. Only dynamic pixels are tested: a Gaussian on a static
//! pixel in front of the observation is a tracking or mapping error that the optimisation
//! corrects, not a ghost, and a background Gaussian hidden behind a person is *behind* the
//! observed depth, so it stays.

use glam::Vec2;
use splat_core::{DepthImage, GaussianCloud, Intrinsics, Mask, Pose};

/// When a Gaussian is a ghost (TOML section `[mapping.ghosts]`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct GhostConfig {
    /// Remove ghosts at all.
    pub enabled: bool,
    /// A Gaussian is in free space when every valid observed depth in the 3×3 pixels around
    /// its centre's projection is farther than its own depth by at least this (m) …
    pub margin_m: f32,
    /// … and this fraction of its depth (depth noise grows with depth).
    pub margin_ratio: f32,
}

impl Default for GhostConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            margin_m: 0.15,
            margin_ratio: 0.1,
        }
    }
}

/// Which Gaussians of `cloud` are ghosts in a frame with raw `depth` (not zeroed on dynamic
/// pixels), `dynamic` pixels and `world_from_camera` pose `pose`: their centre projects onto a
/// dynamic pixel and lies in free space in front of what that pixel observes.
///
/// # Panics
/// When `depth`, `dynamic` and `intrinsics` differ in size.
pub fn ghosts(
    cloud: &GaussianCloud,
    pose: &Pose,
    intrinsics: &Intrinsics,
    depth: &DepthImage,
    dynamic: &Mask,
    cfg: &GhostConfig,
) -> Vec<bool> {
    let (w, h) = (intrinsics.width, intrinsics.height);
    assert!(
        depth.size() == (w, h) && dynamic.size() == (w, h),
        "depth, mask and intrinsics of one size"
    );
    let camera_from_world = pose.inverse();
    cloud
        .means
        .iter()
        .map(|m| {
            let p = camera_from_world.transform_point(m.as_dvec3()).as_vec3();
            if !(p.z > 0.05) {
                return false;
            }
            let uv: Vec2 = intrinsics.project(p);
            let (x, y) = (uv.x.round(), uv.y.round());
            if x < 1.0 || y < 1.0 || x >= (w - 1) as f32 || y >= (h - 1) as f32 {
                return false;
            }
            let (x, y) = (x as u32, y as u32);
            if !*dynamic.get(x, y) {
                return false;
            }
            let margin = cfg.margin_m.max(cfg.margin_ratio * p.z);
            let mut valid = 0;
            for yy in y - 1..=y + 1 {
                for xx in x - 1..=x + 1 {
                    let d = *depth.get(xx, yy);
                    if d > 0.0 {
                        if d < p.z + margin {
                            return false;
                        }
                        valid += 1;
                    }
                }
            }
            valid > 0
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Quat, Vec3};
    use splat_core::{GaussianInit, Image};

    fn cloud_at(points: &[Vec3]) -> GaussianCloud {
        let mut c = GaussianCloud::new();
        for p in points {
            c.push(GaussianInit {
                mean: *p,
                scale: Vec3::splat(0.01),
                rotation: Quat::IDENTITY,
                opacity: 0.9,
                color: Vec3::splat(0.5),
            });
        }
        c
    }

    #[test]
    fn only_gaussians_in_front_of_a_dynamic_pixels_depth_are_ghosts() {
        let k = Intrinsics::try_new(50.0, 50.0, 19.5, 14.5, 40, 30).unwrap();
        // The wall is 3 m away everywhere; the left half of the frame is dynamic.
        let depth = Image::new(40, 30, 3.0f32);
        let mut dynamic = Image::new(40, 30, false);
        for y in 0..30 {
            for x in 0..20 {
                *dynamic.get_mut(x, y) = true;
            }
        }
        let left = k.unproject(Vec2::new(8.0, 15.0), 1.0);
        let right = k.unproject(Vec2::new(30.0, 15.0), 1.0);
        let cloud = cloud_at(&[
            left * 1.5,  // where a person stood: free space on a dynamic pixel
            right * 1.5, // in front of a static pixel: not tested
            left * 3.0,  // the wall itself
            left * 2.8,  // within the margin of the wall
            left * 4.0,  // behind the wall (hidden): stays
        ]);
        let g = ghosts(
            &cloud,
            &Pose::IDENTITY,
            &k,
            &depth,
            &dynamic,
            &GhostConfig::default(),
        );
        assert_eq!(g, vec![true, false, false, false, false]);
    }
}
