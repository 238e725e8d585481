//! Point-to-plane ICP of an item's Gaussians against the observed depth of a frame
//! (projective association, as KinectFusion's frame-to-model tracking).
//!
//! The anchors' pixels carry the flow's error from frame to frame, and DIS flow, smoothed
//! over the item and what lies around it, turns a rotating box too little: the pose the
//! anchors give lags further behind with every frame. The item's Gaussians are fixed in its
//! own frame (their centres are frozen, eq. 10), so aligning them to each frame's depth pins
//! the pose to the item's shape without a random walk. Only the directions the item's
//! surfaces constrain move: a sphere's spin, or sliding along the one face of a box seen
//! alone, stays as the anchors gave it.

use std::collections::HashMap;

use faer::Mat;
use glam::{DVec3, Vec2, Vec3};
use mapping_bg::Directions;
use splat_core::{DepthImage, Intrinsics, Pose, Twist};

/// ICP options (TOML `[items.map.icp]`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct IcpConfig {
    /// Gauss–Newton iterations (0: off, the pose is the anchors' alone).
    pub iterations: usize,
    /// A Gaussian centre is paired with the observed point at its pixel when their depths
    /// differ by less than this (m): what stands in front of the item, what lies behind it,
    /// and the item's own back faces are left out.
    pub max_depth_gap_m: f32,
    /// Huber scale of the point-to-plane distance (m): the synthetic Kinect's depth noise
    /// at 2.6 m is about 1 cm, with disparity steps of about 2 cm.
    pub huber_m: f64,
    /// The observed surface's normal at a pixel is the least-variance direction of the
    /// points of its surface within this many pixels (every second one). Kinect depth is too
    /// noisy for normals from neighbouring pixels.
    pub normal_radius_px: u32,
    /// Directions of the pose whose information is below this fraction of the best
    /// constrained one are left as the anchors gave them: a sphere's spin, a box's slide
    /// along its one face in view. Noisy normals give those a little false information; on
    /// the synthetic `moving_box` at 0.01 the ball followed the noise, and at 0.05 the box's
    /// weakly seen turns were cut too (docs/items.md).
    pub min_constraint_ratio: f64,
    /// Gaussian centres used (evenly strided).
    pub samples: usize,
}

impl Default for IcpConfig {
    fn default() -> Self {
        Self {
            iterations: 10,
            max_depth_gap_m: 0.03,
            huber_m: 0.01,
            normal_radius_px: 4,
            min_constraint_ratio: 0.02,
            samples: 4000,
        }
    }
}

/// Points within the normal window farther in depth than this from the centre pixel's lie on
/// another surface.
const SAME_SURFACE_M: f32 = 0.05;

/// A normal needs this many points of its surface in the window.
const MIN_NORMAL_POINTS: usize = 10;

/// A Gaussian centre in the camera frame, the point observed at its pixel, and the observed
/// surface's normal there.
struct PlanePair {
    model: DVec3,
    observed: DVec3,
    normal: DVec3,
}

/// `camera_from_item` refined so that the item-frame `points` lie on the surface `depth`
/// sees (point-to-plane Gauss–Newton on the left twist, Huber-weighted, in the directions
/// the pairs constrain). Returns the start when fewer than 6 pairs are found.
pub(crate) fn align_to_depth(
    points: &[Vec3],
    depth: &DepthImage,
    k: &Intrinsics,
    mut camera_from_item: Pose,
    cfg: &IcpConfig,
) -> Pose {
    let mut normals: HashMap<(u32, u32), Option<DVec3>> = HashMap::new();
    let stride = (points.len() / cfg.samples.max(1)).max(1);
    for _ in 0..cfg.iterations {
        let pairs: Vec<PlanePair> = points
            .iter()
            .step_by(stride)
            .filter_map(|p| {
                let c = camera_from_item.transform_point(p.as_dvec3());
                let (pixel, observed) = observed_at(depth, k, c, cfg.max_depth_gap_m)?;
                let n = (*normals
                    .entry(pixel)
                    .or_insert_with(|| normal_at(depth, k, pixel, cfg.normal_radius_px)))?;
                Some(PlanePair {
                    model: c,
                    observed,
                    normal: n,
                })
            })
            .collect();
        if pairs.len() < 6 {
            break;
        }
        // The rotation turns about the pairs' centroid, in units of their spread: about the
        // camera's origin, metres 2–3 m away, translation and rotation would mix, and the
        // degeneracy test would compare metres with radians.
        let centre = pairs.iter().map(|p| p.model).sum::<DVec3>() / pairs.len() as f64;
        let spread = rms_distance(&pairs, centre).max(1e-3);
        let mut h = Mat::<f64>::zeros(6, 6);
        let mut g = Mat::<f64>::zeros(6, 1);
        for PlanePair {
            model: c,
            observed,
            normal: n,
        } in &pairs
        {
            let r = n.dot(*c - *observed);
            // ∂(n·c)/∂[ρ, φ·spread] for c ← exp(φ)(c − centre) + centre + ρ.
            let cn = (*c - centre).cross(*n) / spread;
            let jac = [n.x, n.y, n.z, cn.x, cn.y, cn.z];
            let w = if r.abs() <= cfg.huber_m {
                1.0
            } else {
                cfg.huber_m / r.abs()
            };
            for a in 0..6 {
                g[(a, 0)] += w * jac[a] * r;
                for b in 0..6 {
                    h[(a, b)] += w * jac[a] * jac[b];
                }
            }
        }
        let Some(directions) = Directions::of(&h, cfg.min_constraint_ratio) else {
            break;
        };
        let step = directions.step(&g);
        let (rho, phi) = (
            DVec3::new(step[0], step[1], step[2]),
            DVec3::new(step[3], step[4], step[5]) / spread,
        );
        let turn = Pose::exp(Twist {
            rho: DVec3::ZERO,
            phi,
        });
        let step_pose = Pose {
            translation: centre + rho - turn.rotation * centre,
            ..turn
        };
        camera_from_item = step_pose * camera_from_item;
        if rho.length() < 1e-6 && phi.length() < 1e-6 {
            break;
        }
    }
    camera_from_item
}

/// The RMS distance of the pairs' model points from `about`.
fn rms_distance(pairs: &[PlanePair], about: DVec3) -> f64 {
    let sum: f64 = pairs
        .iter()
        .map(|p| (p.model - about).length_squared())
        .sum();
    (sum / pairs.len() as f64).sqrt()
}

/// The pixel camera point `c` projects to and the point observed there, when its depth is
/// within `max_gap` of `c`'s.
fn observed_at(
    depth: &DepthImage,
    k: &Intrinsics,
    c: DVec3,
    max_gap: f32,
) -> Option<((u32, u32), DVec3)> {
    if !(c.z > 0.0) {
        return None;
    }
    let q = k.project(c.as_vec3()).round();
    if !(q.x >= 0.0 && q.y >= 0.0 && q.x < k.width as f32 && q.y < k.height as f32) {
        return None;
    }
    let (x, y) = (q.x as u32, q.y as u32);
    let d = *depth.get(x, y);
    if !(d > 0.0 && (d - c.z as f32).abs() < max_gap) {
        return None;
    }
    Some(((x, y), k.unproject(q, d).as_dvec3()))
}

/// The observed surface's normal at `pixel`, from the points of its surface within `radius`
/// pixels; `None` where they are too few or not planar. Either sign does: the point-to-plane
/// residual and its Jacobian flip together.
fn normal_at(depth: &DepthImage, k: &Intrinsics, (x, y): (u32, u32), radius: u32) -> Option<DVec3> {
    let d0 = *depth.get(x, y);
    let r = i64::from(radius);
    let mut near = Vec::new();
    for dy in (-r..=r).step_by(2) {
        for dx in (-r..=r).step_by(2) {
            let (u, v) = (x as i64 + dx, y as i64 + dy);
            if u < 0 || v < 0 || u >= i64::from(k.width) || v >= i64::from(k.height) {
                continue;
            }
            let d = *depth.get(u as u32, v as u32);
            if d > 0.0 && (d - d0).abs() < SAME_SURFACE_M {
                near.push(k.unproject(Vec2::new(u as f32, v as f32), d).as_dvec3());
            }
        }
    }
    if near.len() < MIN_NORMAL_POINTS {
        return None;
    }
    mapping_bg::plane_normal(&near)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rigid::test_scene::pair;

    /// The box's surface points of frame t+1 (exact depth) in an item frame at their
    /// centroid, and the camera_from_item that sees them there.
    fn box_points(p: &crate::rigid::test_scene::Pair) -> (Vec<Vec3>, Pose) {
        let (f, k) = (&p.frames[1], p.frames[1].intrinsics);
        let mut points = Vec::new();
        for y in 0..k.height {
            for x in 0..k.width {
                let d = *f.depth.get(x, y);
                if *p.masks[1].get(x, y) && d > 0.0 {
                    points.push(k.unproject(Vec2::new(x as f32, y as f32), d));
                }
            }
        }
        let centre = points.iter().sum::<Vec3>() / points.len() as f32;
        let truth = Pose {
            translation: centre.as_dvec3(),
            ..Pose::IDENTITY
        };
        (points.iter().map(|p| *p - centre).collect(), truth)
    }

    /// ICP from 1.5° and 1 cm off, about the lag DIS flow leaves after a second of turning:
    /// the errors (degrees, metres) before and after.
    fn realign(p: &crate::rigid::test_scene::Pair, depth: &DepthImage) -> [(f64, f64); 2] {
        let (points, truth) = box_points(p);
        let off = Pose::exp(Twist::from_array([
            0.006, -0.004, 0.007, 0.015, 0.02, -0.01,
        ]));
        let start = truth * off;
        let k = p.frames[1].intrinsics;
        let refined = align_to_depth(&points, depth, &k, start, &IcpConfig::default());
        [start, refined].map(|e| {
            (
                (e * truth.inverse()).angle_rad().to_degrees(),
                (e.translation - truth.translation).length(),
            )
        })
    }

    #[test]
    fn icp_takes_a_perturbed_box_back_onto_its_depth() {
        // At 1.3 s three faces of the box are in view, so depth constrains every direction.
        let p = pair(1.3, 1.0 / 30.0);
        let [before, after] = realign(&p, &p.frames[1].depth);
        assert!(before.0 > 1.4 && before.1 > 0.009, "{before:?}");
        assert!(after.0 < 0.1 && after.1 < 0.001, "{before:?} → {after:?}");
    }

    #[test]
    fn icp_on_kinect_depth_stays_near_the_true_pose() {
        // The model is exact, the depth is the synthetic Kinect's (≈1 cm noise and 2 cm
        // disparity steps at 2.6 m): thousands of pairs average the noise out.
        let p = pair(1.3, 1.0 / 30.0);
        let f = &p.frames[1];
        let exact: Vec<f64> = f.depth.as_slice().iter().map(|&d| f64::from(d)).collect();
        let mut rng = fastrand::Rng::with_seed(3);
        let noisy = synthetic::SensorModel::default().depth(
            &exact,
            f.rgb.as_slice(),
            f.intrinsics.width as usize,
            &mut rng,
        );
        let (w, h) = f.depth.size();
        let noisy = DepthImage::from_vec(w, h, noisy.iter().map(|&d| d as f32).collect()).unwrap();
        let [before, after] = realign(&p, &noisy);
        assert!(after.0 < 0.1 && after.1 < 0.001, "{before:?} → {after:?}");
    }

    #[test]
    fn icp_leaves_a_balls_spin_to_the_anchors() {
        // The ball of `moving_box`, model and depth both from the synthetic Kinect (noise
        // drawn twice): depth says nothing about a sphere's spin, so a start turned about its
        // centre must keep its turn, not follow the noise.
        let scene = synthetic::Scene::preset(synthetic::ScenePreset::MovingBox, 7);
        let k = Intrinsics::try_new(260.0, 260.0, 159.5, 119.5, 320, 240).unwrap();
        let state = scene.state(1.0).unwrap();
        let r = scene.render(&k, &state);
        let kinect = |seed: u64| {
            let mut rng = fastrand::Rng::with_seed(seed);
            let d = synthetic::SensorModel::default().depth(&r.depth, &r.color, 320, &mut rng);
            DepthImage::from_vec(320, 240, d.iter().map(|&d| d as f32).collect()).unwrap()
        };
        let (model_depth, depth) = (kinect(1), kinect(2));
        let centre = (state.camera.inverse() * state.items[1]).translation;
        let truth = Pose {
            translation: centre,
            ..Pose::IDENTITY
        };
        let points: Vec<Vec3> = (0..240u32)
            .flat_map(|y| (0..320u32).map(move |x| (x, y)))
            .filter(|&(x, y)| r.instance[(y * 320 + x) as usize] == 2)
            .filter_map(|(x, y)| {
                let d = *model_depth.get(x, y);
                (d > 0.0).then(|| k.unproject(Vec2::new(x as f32, y as f32), d) - centre.as_vec3())
            })
            .collect();
        assert!(points.len() > 1000, "{} ball points", points.len());
        let spin = Pose::exp(Twist::from_array([0.0, 0.0, 0.0, 0.03, -0.04, 0.02]));
        let start = truth * spin;
        let refined = align_to_depth(&points, &depth, &k, start, &IcpConfig::default());
        let turn = |e: &Pose| (*e * truth.inverse()).angle_rad().to_degrees();
        let offset = |e: &Pose| (e.translation - truth.translation).length();
        assert!(turn(&start) > 2.9, "{}", turn(&start));
        assert!(offset(&refined) < 0.002, "{} m", offset(&refined));
        assert!(
            (turn(&refined) - turn(&start)).abs() < 0.2,
            "{}° → {}°",
            turn(&start),
            turn(&refined)
        );
    }

    #[test]
    fn icp_leaves_directions_no_surface_constrains() {
        // A fronto-parallel plane seen alone: sliding along it and turning about its normal
        // are free, and ICP must not move them.
        let k = Intrinsics::try_new(200.0, 200.0, 79.5, 59.5, 160, 120).unwrap();
        let depth = DepthImage::new(160, 120, 2.0);
        let points: Vec<Vec3> = (0..40)
            .flat_map(|i| {
                (0..30).map(move |j| Vec3::new(-0.4 + 0.02 * i as f32, -0.3 + 0.02 * j as f32, 2.0))
            })
            .collect();
        let slide = Pose::exp(Twist::from_array([0.01, 0.02, 0.015, 0.0, 0.0, 0.0]));
        let refined = align_to_depth(&points, &depth, &k, slide, &IcpConfig::default());
        // Depth comes back to the plane; the slide along it stays.
        assert!(
            (refined.translation.z).abs() < 1e-4,
            "{:?}",
            refined.translation
        );
        assert!((refined.translation.x - slide.translation.x).abs() < 1e-4);
        assert!((refined.translation.y - slide.translation.y).abs() < 1e-4);
    }
}
