//! BlazePose's 33 body landmarks (MediaPipe Pose, world landmarks in metres) mapped to SMPL
//! joints, for [`crate::fit::fit`]. The table and its caveats are in `docs/smpl.md`.

use glam::DVec3;

use crate::fit::Keypoint;

/// Number of BlazePose body landmarks.
pub const BLAZEPOSE_LANDMARKS: usize = 33;

/// SMPL joint ← mean of BlazePose landmarks, with a weight: 1 where the landmark sits at the
/// joint centre, lower where it only approximates it (the pelvis is the hip midpoint, the neck
/// the shoulder midpoint, the head the ear midpoint, hands and feet their surface points).
pub const BLAZEPOSE_TO_SMPL: [(usize, &[usize], f64); 19] = [
    (0, &[23, 24], 0.5),
    (1, &[23], 1.0),
    (2, &[24], 1.0),
    (4, &[25], 1.0),
    (5, &[26], 1.0),
    (7, &[27], 1.0),
    (8, &[28], 1.0),
    (10, &[31], 0.3),
    (11, &[32], 0.3),
    (12, &[11, 12], 0.3),
    (15, &[7, 8], 0.3),
    (16, &[11], 1.0),
    (17, &[12], 1.0),
    (18, &[13], 1.0),
    (19, &[14], 1.0),
    (20, &[15], 1.0),
    (21, &[16], 1.0),
    (22, &[17, 19], 0.3),
    (23, &[18, 20], 0.3),
];

/// Keypoints for the SMPL joints from 33 BlazePose world landmarks (and their visibility in
/// [0, 1], which scales the weights; pass 1.0 for all when unknown).
pub fn keypoints_from_blazepose(
    landmarks: &[DVec3; BLAZEPOSE_LANDMARKS],
    visibility: &[f64; BLAZEPOSE_LANDMARKS],
) -> Vec<Keypoint> {
    BLAZEPOSE_TO_SMPL
        .iter()
        .filter_map(|(joint, ids, w)| {
            let vis = ids.iter().map(|i| visibility[*i]).fold(1.0, f64::min);
            let position = ids.iter().map(|i| landmarks[*i]).sum::<DVec3>() / ids.len() as f64;
            (vis > 0.0 && position.is_finite()).then_some(Keypoint {
                joint: *joint,
                position,
                weight: w * vis,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn landmarks_map_to_their_joints_and_invisible_ones_drop_out() {
        let lm: [DVec3; 33] = std::array::from_fn(|i| DVec3::new(i as f64, 0.0, 0.0));
        let mut vis = [1.0; 33];
        let k = keypoints_from_blazepose(&lm, &vis);
        assert_eq!(k.len(), 19);
        let pelvis = k.iter().find(|k| k.joint == 0).unwrap();
        assert_eq!(pelvis.position.x, 23.5);
        vis[13] = 0.0; // left elbow not visible
        let k = keypoints_from_blazepose(&lm, &vis);
        assert!(k.iter().all(|k| k.joint != 18));
    }
}
