//! The trajectory error of a rigid item (`world_from_item` per frame) against its reference.
//!
//! The estimate lives in the estimated camera trajectory's world, so it first gets an alignment
//! `A` of the camera trajectories, never one fitted to the item: the item error then includes
//! what the camera error does to it, as a user of both would see. The ATE's alignment fits
//! positions only, whose rotation is poorly determined when the camera path is short or nearly
//! straight: on the synthetic `moving_box` it leaves the camera positions within 2 cm but
//! turns the world by several degrees, which moves an item 2.6 m away by 10 cm.
//! [`pose_alignment`] fits the camera poses instead (positions and axis tips), which the
//! item error uses by default. An item frame's origin and axes are arbitrary (pgslam puts them at
//! the centroid of the first view, with the world's axes; the reference at the object's
//! centre), so the constant item-frame offset `C` is fitted by least squares: the rotation as
//! the chordal mean of `R_ref⁻¹ R_A R_est`, the origin as the point of the estimated item frame
//! that best follows the reference origin. Errors per pair are then
//! `|A M_est c − t_ref|` (translation of the reference origin) and the angle of
//! `R_ref⁻¹ R_A R_est R_C` (rotation).

use glam::{DMat3, DQuat, DVec3};

use crate::{AteOptions, Error, Result, Similarity, Trajectory};

/// The SE(3) alignment of `estimate`'s camera poses onto `reference`'s: Umeyama over each
/// pose's position and the tips of its axes 1 m along x, y and z, so that orientations count
/// as well as positions.
///
/// # Errors
/// [`Error::Degenerate`] when no timestamps pair up.
pub fn pose_alignment(
    reference: &Trajectory,
    estimate: &Trajectory,
    opts: &AteOptions,
) -> Result<Similarity> {
    let pairs = crate::ate::pairs(reference, estimate, opts);
    if pairs.is_empty() {
        return Err(Error::Degenerate(format!(
            "no camera timestamps pair up within {} s",
            opts.max_difference_s
        )));
    }
    let tips = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z];
    let (mut est, mut refs) = (Vec::new(), Vec::new());
    for &(i, j) in &pairs {
        for tip in tips {
            refs.push(reference.poses[i].transform_point(tip));
            est.push(estimate.poses[j].transform_point(tip));
        }
    }
    crate::umeyama(&est, &refs, crate::AlignmentMode::Se3)
}

/// The error of one item trajectory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ItemError {
    /// Matched poses.
    pub pairs: usize,
    /// RMSE of the reference origin's position, metres.
    pub translation_rmse_m: f64,
    /// RMSE of the rotation, degrees.
    pub rotation_rmse_deg: f64,
}

/// The error of `estimate` against `reference` (both `world_from_item`), after the camera
/// alignment `camera` (the [`crate::Ate::alignment`] of the camera trajectories) and the
/// fitted item-frame offset (see the module docs). Only SE(3) camera alignments make sense
/// here: a scale would change the item's size.
///
/// # Errors
/// [`Error::Degenerate`] when fewer than 2 poses pair up.
pub fn item_error(
    reference: &Trajectory,
    estimate: &Trajectory,
    camera: &Similarity,
    opts: &AteOptions,
) -> Result<ItemError> {
    let pairs = crate::ate::pairs(reference, estimate, opts);
    if pairs.len() < 2 {
        return Err(Error::Degenerate(format!(
            "{} item poses pair up within {} s: at least 2 are needed",
            pairs.len(),
            opts.max_difference_s
        )));
    }
    let ra = camera.rotation;
    // Each pair: reference rotation and origin, aligned estimate rotation and origin.
    let aligned: Vec<(DMat3, DVec3, DMat3, DVec3)> = pairs
        .iter()
        .map(|&(i, j)| {
            let r = &reference.poses[i];
            let e = &estimate.poses[j];
            (
                r.rotation_matrix(),
                r.translation,
                ra * e.rotation_matrix(),
                camera.apply(e.translation),
            )
        })
        .collect();
    let n = aligned.len() as f64;
    // Chordal mean of the rotation offsets, projected back onto SO(3) through a quaternion.
    let sum = aligned.iter().fold(DMat3::ZERO, |acc, (rr, _, re, _)| {
        acc + re.transpose() * *rr
    });
    let offset = DQuat::from_mat3(&orthonormalize(sum * (1.0 / n)));
    let r_c = DMat3::from_quat(offset);
    // The point c of the estimated item frame with R_est·c + t_est ≈ t_ref.
    let c = aligned
        .iter()
        .map(|(_, tr, re, te)| re.transpose() * (*tr - *te))
        .sum::<DVec3>()
        / n;
    let (mut t2, mut r2) = (0.0, 0.0);
    for (rr, tr, re, te) in &aligned {
        t2 += (*re * c + *te - *tr).length_squared();
        let e = DQuat::from_mat3(&(rr.transpose() * *re * r_c));
        let angle = 2.0 * e.w.abs().min(1.0).acos();
        r2 += angle.to_degrees().powi(2);
    }
    Ok(ItemError {
        pairs: aligned.len(),
        translation_rmse_m: (t2 / n).sqrt(),
        rotation_rmse_deg: (r2 / n).sqrt(),
    })
}

/// The item estimate as the estimated camera saw it, placed with the reference camera:
/// `ref_world_from_camera(t) · est_camera_from_world(t) · est_world_from_item(t)` at each
/// item pose whose time pairs up with both camera trajectories.
///
/// Its [`item_error`] against the reference item with [`Similarity::IDENTITY`] is the item's
/// own error, relative to the camera: the camera's error, which the world-frame error
/// includes, is left out. Put beside the world-frame error, the two tell whether an item is
/// wrong or only the camera it was seen from.
///
/// # Errors
/// [`Error::Degenerate`] when no item pose pairs up with both camera trajectories.
pub fn via_reference_camera(
    item: &Trajectory,
    camera: &Trajectory,
    reference_camera: &Trajectory,
    opts: &AteOptions,
) -> Result<Trajectory> {
    let seen: std::collections::HashMap<usize, usize> = crate::ate::pairs(camera, item, opts)
        .into_iter()
        .map(|(c, j)| (j, c))
        .collect();
    let mut out = Trajectory::default();
    for (r, j) in crate::ate::pairs(reference_camera, item, opts) {
        if let Some(&c) = seen.get(&j) {
            let camera_from_item = camera.poses[c].inverse() * item.poses[j];
            out.push(
                item.timestamps[j],
                reference_camera.poses[r] * camera_from_item,
            );
        }
    }
    if out.poses.is_empty() {
        return Err(Error::Degenerate(format!(
            "no item pose pairs up with both camera trajectories within {} s",
            opts.max_difference_s
        )));
    }
    Ok(out)
}

/// The rotation nearest `m` (Gram–Schmidt on its columns; `m` is a mean of rotations, close to
/// one).
fn orthonormalize(m: DMat3) -> DMat3 {
    let x = m.x_axis.normalize();
    let y = (m.y_axis - x * x.dot(m.y_axis)).normalize();
    DMat3::from_cols(x, y, x.cross(y))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{AlignmentMode, Association};
    use splat_core::{Pose, Twist};

    fn opts() -> AteOptions {
        AteOptions {
            alignment: AlignmentMode::Se3,
            association: Association::Nearest,
            max_difference_s: 0.01,
            offset_s: 0.0,
        }
    }

    /// A trajectory of one pose, at time `t_s`.
    fn one_pose_at(t_s: f64) -> Trajectory {
        Trajectory {
            timestamps: vec![t_s],
            poses: vec![Pose::IDENTITY],
        }
    }

    fn reference() -> Trajectory {
        let mut t = Trajectory::default();
        for i in 0..30 {
            let s = i as f64 * 0.1;
            let p = Pose::exp(Twist::from_array([
                s,
                0.2 * s.sin(),
                2.0,
                0.1 * s,
                0.3 * s,
                0.0,
            ]));
            t.push(s, p);
        }
        t
    }

    #[test]
    fn another_item_frame_and_world_give_no_error() {
        let reference = reference();
        // The estimate: another world (the camera alignment maps it back) and another item
        // frame (origin and axes elsewhere on the item).
        let world = Pose::exp(Twist::from_array([0.5, -1.0, 0.2, 0.1, -0.4, 0.3]));
        let frame = Pose::exp(Twist::from_array([0.1, 0.05, -0.02, 0.0, 0.2, 0.1]));
        let mut estimate = Trajectory::default();
        for (t, p) in reference.timestamps.iter().zip(&reference.poses) {
            estimate.push(*t, world.inverse() * *p * frame);
        }
        let camera = Similarity {
            rotation: world.rotation_matrix(),
            translation: world.translation,
            scale: 1.0,
        };
        let e = item_error(&reference, &estimate, &camera, &opts()).unwrap();
        assert_eq!(e.pairs, 30);
        assert!(e.translation_rmse_m < 1e-9, "{e:?}");
        assert!(e.rotation_rmse_deg < 1e-6, "{e:?}");
    }

    #[test]
    fn pose_alignment_recovers_the_world_from_a_straight_camera_path() {
        // A straight camera path: positions alone leave the rotation about it open.
        let world = Pose::exp(Twist::from_array([0.5, -1.0, 0.2, 0.1, -0.4, 0.3]));
        let (mut reference, mut estimate) = (Trajectory::default(), Trajectory::default());
        for i in 0..20 {
            let p = Pose::exp(Twist::from_array([
                0.05 * i as f64,
                0.0,
                0.0,
                0.0,
                0.1,
                0.0,
            ]));
            reference.push(i as f64, p);
            estimate.push(i as f64, world.inverse() * p);
        }
        let a = pose_alignment(&reference, &estimate, &opts()).unwrap();
        assert!(a.rotation.abs_diff_eq(world.rotation_matrix(), 1e-9));
        assert!((a.translation - world.translation).length() < 1e-9);
    }

    #[test]
    fn an_item_seen_from_a_wrong_camera_is_right_relative_to_it() {
        let reference_item = reference();
        // The reference camera circles the item, 2 m away.
        let mut reference_camera = Trajectory::default();
        for i in 0..30 {
            let s = i as f64 * 0.1;
            let p = Pose::exp(Twist::from_array([
                s.cos(),
                0.1 * s,
                s.sin(),
                0.0,
                0.2 * s,
                0.0,
            ]));
            reference_camera.push(s, p);
        }
        // The estimate: another world, a camera off by a few centimetres and degrees each
        // frame, and an item exactly where that camera saw it, in another item frame.
        let world = Pose::exp(Twist::from_array([0.5, -1.0, 0.2, 0.1, -0.4, 0.3]));
        let frame = Pose::exp(Twist::from_array([0.1, 0.05, -0.02, 0.0, 0.2, 0.1]));
        let (mut camera, mut item) = (Trajectory::default(), Trajectory::default());
        for (i, (t, c)) in reference_camera
            .timestamps
            .iter()
            .zip(&reference_camera.poses)
            .enumerate()
        {
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            let wrong = Pose::exp(Twist::from_array([
                0.03 * sign,
                0.02,
                0.0,
                0.0,
                0.04 * sign,
                0.0,
            ]));
            let c_est = world.inverse() * *c * wrong;
            let camera_from_item = c.inverse() * reference_item.poses[i];
            camera.push(*t, c_est);
            item.push(*t, c_est * camera_from_item * frame);
        }
        let aligned = pose_alignment(&reference_camera, &camera, &opts()).unwrap();
        let world_error = item_error(&reference_item, &item, &aligned, &opts()).unwrap();
        assert!(world_error.translation_rmse_m > 0.02, "{world_error:?}");
        let relative = via_reference_camera(&item, &camera, &reference_camera, &opts()).unwrap();
        let e = item_error(&reference_item, &relative, &Similarity::IDENTITY, &opts()).unwrap();
        assert_eq!(e.pairs, 30);
        assert!(e.translation_rmse_m < 1e-9, "{e:?}");
        assert!(e.rotation_rmse_deg < 1e-6, "{e:?}");
        // No common time: an error, not an empty trajectory.
        let late = one_pose_at(100.0);
        assert!(via_reference_camera(&late, &camera, &reference_camera, &opts()).is_err());
    }

    #[test]
    fn a_known_error_is_measured() {
        let reference = reference();
        let mut estimate = Trajectory::default();
        for (i, (t, p)) in reference
            .timestamps
            .iter()
            .zip(&reference.poses)
            .enumerate()
        {
            // ±1 cm along x, alternating: RMSE 1 cm (the fitted origin absorbs no mean).
            let dx = if i % 2 == 0 { 0.01 } else { -0.01 };
            let moved = Pose {
                translation: p.translation + DVec3::new(dx, 0.0, 0.0),
                ..*p
            };
            estimate.push(*t, moved);
        }
        let e = item_error(&reference, &estimate, &Similarity::IDENTITY, &opts()).unwrap();
        assert!((e.translation_rmse_m - 0.01).abs() < 1e-3, "{e:?}");
        assert!(e.rotation_rmse_deg < 1e-6);
        let one = one_pose_at(0.0);
        assert!(item_error(&reference, &one, &Similarity::IDENTITY, &opts()).is_err());
    }
}
