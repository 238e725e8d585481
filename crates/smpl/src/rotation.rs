//! Rotation helpers in SMPL's conventions (axis-angle = unit axis × angle, right-handed), and
//! the pose variation ΔΘ_{t,t+1} of eq. 5.

use glam::{DMat3, DQuat, DVec3};

/// Rodrigues' formula: the rotation matrix of an axis-angle vector.
pub fn axis_angle_to_matrix(v: DVec3) -> DMat3 {
    DMat3::from_quat(axis_angle_to_quat(v))
}

/// The axis-angle vector of a rotation matrix (angle in [0, π]).
pub fn matrix_to_axis_angle(m: DMat3) -> DVec3 {
    quat_to_axis_angle(DQuat::from_mat3(&m))
}

/// The unit quaternion of an axis-angle vector.
pub fn axis_angle_to_quat(v: DVec3) -> DQuat {
    DQuat::from_scaled_axis(v)
}

/// The axis-angle vector of a unit quaternion (angle in [0, π]).
pub fn quat_to_axis_angle(q: DQuat) -> DVec3 {
    let q = if q.w < 0.0 { -q } else { q };
    q.normalize().to_scaled_axis()
}

/// Eq. 5: for every non-root joint i, Δθ^i = (Π_{j∈Ω_i} θ^j_{t+1}) (Π_{j∈Ω_i} θ^j_t)⁻¹,
/// where the product runs down the chain from the root's child to joint i itself (its local
/// rotations, root excluded: the root carries the SMPL-to-camera transform, not deformation).
/// `pose_t` and `pose_t1` hold the J − 1 non-root axis-angle rotations; `parents` is the tree.
/// Returns J − 1 rotation matrices.
pub fn pose_delta(parents: &[Option<usize>], pose_t: &[DVec3], pose_t1: &[DVec3]) -> Vec<DMat3> {
    let chain = |pose: &[DVec3]| {
        let mut c = vec![DMat3::IDENTITY; parents.len()];
        for k in 1..parents.len() {
            let parent =
                parents[k].map_or(
                    DMat3::IDENTITY,
                    |p| if p == 0 { DMat3::IDENTITY } else { c[p] },
                );
            c[k] = parent * axis_angle_to_matrix(pose[k - 1]);
        }
        c
    };
    let (a, b) = (chain(pose_t), chain(pose_t1));
    (1..parents.len())
        .map(|k| b[k] * a[k].transpose())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_invert_each_other() {
        for v in [
            DVec3::new(0.3, -1.2, 0.5),
            DVec3::new(0.0, 0.0, 3.0),
            DVec3::ZERO,
        ] {
            let m = axis_angle_to_matrix(v);
            assert!((matrix_to_axis_angle(m) - v).length() < 1e-9, "{v}");
            assert!((quat_to_axis_angle(axis_angle_to_quat(v)) - v).length() < 1e-9);
        }
        // Rodrigues by hand: 90° about z maps x to y.
        let m = axis_angle_to_matrix(DVec3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2));
        assert!((m * DVec3::X - DVec3::Y).length() < 1e-12);
    }

    #[test]
    fn pose_delta_is_the_identity_for_no_motion_and_composes_along_the_chain() {
        let parents = crate::SMPL_PARENTS.to_vec();
        let pose: Vec<DVec3> = (0..23)
            .map(|i| DVec3::new(0.01 * i as f64, -0.02, 0.03))
            .collect();
        for d in pose_delta(&parents, &pose, &pose) {
            assert!(
                (d - DMat3::IDENTITY)
                    .abs()
                    .to_cols_array()
                    .iter()
                    .all(|x| *x < 1e-12)
            );
        }
        // Rotating only the left hip (joint 1) by R changes joints 1, 4, 7, 10 (its chain)
        // by exactly R, and nothing else.
        let mut moved = vec![DVec3::ZERO; 23];
        moved[0] = DVec3::new(0.4, 0.0, 0.0);
        let d = pose_delta(&parents, &vec![DVec3::ZERO; 23], &moved);
        let r = axis_angle_to_matrix(moved[0]);
        for (k, dk) in d.iter().enumerate() {
            let joint = k + 1;
            let expected = if [1, 4, 7, 10].contains(&joint) {
                r
            } else {
                DMat3::IDENTITY
            };
            assert!(
                (*dk - expected)
                    .abs()
                    .to_cols_array()
                    .iter()
                    .all(|x| *x < 1e-12),
                "joint {joint}"
            );
        }
    }
}
