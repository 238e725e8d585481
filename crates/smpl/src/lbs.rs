//! Linear blend skinning exactly as in SMPL (Loper et al. 2015): shape blend shapes, joint
//! regression, pose blend shapes from (R − I), forward kinematics along the tree, skinning.

use glam::{DAffine3, DMat3, DVec3};

use crate::rotation::axis_angle_to_matrix;
use crate::{BodyModel, Error, Result};

/// SMPL parameters in the smplx convention.
#[derive(Clone, Debug, PartialEq)]
pub struct BodyPose {
    /// Shape coefficients β (fewer than the model's are zero-padded).
    pub betas: Vec<f64>,
    /// Axis-angle rotations of the J − 1 non-root joints, relative to their parents.
    pub body_pose: Vec<DVec3>,
    /// Axis-angle rotation of the root (SMPL frame → output frame).
    pub global_orient: DVec3,
    /// Translation added to every vertex and joint.
    pub transl: DVec3,
}

impl BodyPose {
    /// The rest pose of a model with `joints` joints at mean shape.
    pub fn rest(joints: usize) -> Self {
        Self {
            betas: Vec::new(),
            body_pose: vec![DVec3::ZERO; joints.saturating_sub(1)],
            global_orient: DVec3::ZERO,
            transl: DVec3::ZERO,
        }
    }
}

/// A posed body.
#[derive(Clone, Debug, PartialEq)]
pub struct Posed {
    /// Skinned vertices.
    pub vertices: Vec<DVec3>,
    /// Posed joint positions.
    pub joints: Vec<DVec3>,
    /// World transform of each joint's frame (rotation of the chain, origin at the posed joint).
    pub joint_transforms: Vec<DAffine3>,
    /// Skinning transform of each joint: rest-pose point → posed point.
    pub skinning: Vec<DAffine3>,
    /// Shaped rest-pose joints (before posing).
    pub rest_joints: Vec<DVec3>,
    /// Shaped and pose-corrected rest vertices (before skinning).
    pub rest_vertices: Vec<DVec3>,
}

/// The articulated state of one pose: everything but the vertices.
pub(crate) struct Kinematics {
    /// Entries of R_j − I of the non-root joints (row-major), driving the pose blend shapes.
    features: Vec<f64>,
    rest_joints: Vec<DVec3>,
    joint_transforms: Vec<DAffine3>,
    /// A_k of each joint.
    pub(crate) skinning: Vec<DAffine3>,
}

impl Kinematics {
    /// World rotation Q_k of joint `k`'s frame.
    pub(crate) fn rotation(&self, k: usize) -> DMat3 {
        self.joint_transforms[k].matrix3
    }

    /// Posed position P_k of joint `k`.
    pub(crate) fn position(&self, k: usize) -> DVec3 {
        self.joint_transforms[k].translation
    }
}

impl BodyModel {
    /// Vertices of the shape β at rest: template + Σ β_b S_b.
    ///
    /// # Errors
    /// More coefficients than the model has, or non-finite ones.
    pub fn shaped(&self, betas: &[f64]) -> Result<Vec<DVec3>> {
        self.check_betas(betas)?;
        Ok((0..self.n_vertices())
            .map(|i| self.shaped_vertex(i, betas))
            .collect())
    }

    fn check_betas(&self, betas: &[f64]) -> Result<()> {
        if betas.len() > self.n_betas {
            return Err(Error::Invalid(format!(
                "{} shape coefficients for a model with {}",
                betas.len(),
                self.n_betas
            )));
        }
        if betas.iter().any(|b| !b.is_finite()) {
            return Err(Error::Invalid("non-finite shape coefficient".into()));
        }
        Ok(())
    }

    fn shaped_vertex(&self, i: usize, betas: &[f64]) -> DVec3 {
        let mut p = self.template[i];
        for (k, beta) in betas.iter().enumerate() {
            p += *beta * self.shape_direction(i, k);
        }
        p
    }

    /// Shape direction `b` of vertex `i` (∂ṽ_i/∂β_b).
    pub(crate) fn shape_direction(&self, i: usize, b: usize) -> DVec3 {
        let (n, o) = (self.n_betas, i * 3 * self.n_betas + b);
        DVec3::new(
            self.shape_dirs[o],
            self.shape_dirs[o + n],
            self.shape_dirs[o + 2 * n],
        )
    }

    /// Joint positions regressed from vertices.
    pub fn regress_joints(&self, vertices: &[DVec3]) -> Vec<DVec3> {
        self.joint_regressor
            .iter()
            .map(|row| row.iter().map(|(i, w)| *w * vertices[*i as usize]).sum())
            .collect()
    }

    /// Forward kinematics of a pose (validated).
    pub(crate) fn kinematics(&self, pose: &BodyPose) -> Result<Kinematics> {
        let j = self.n_joints();
        if pose.body_pose.len() != j - 1 {
            return Err(Error::Invalid(format!(
                "{} body-pose rotations for a model with {} non-root joints",
                pose.body_pose.len(),
                j - 1
            )));
        }
        let finite = pose.body_pose.iter().all(|v| v.is_finite())
            && pose.global_orient.is_finite()
            && pose.transl.is_finite();
        if !finite {
            return Err(Error::Invalid("non-finite pose".into()));
        }
        self.check_betas(&pose.betas)?;
        // Only the regressor's vertices need shaping to place the joints.
        let rest_joints: Vec<DVec3> = self
            .joint_regressor
            .iter()
            .map(|row| {
                row.iter()
                    .map(|(i, w)| *w * self.shaped_vertex(*i as usize, &pose.betas))
                    .sum()
            })
            .collect();
        let rotations: Vec<DMat3> = std::iter::once(pose.global_orient)
            .chain(pose.body_pose.iter().copied())
            .map(axis_angle_to_matrix)
            .collect();
        // Row-major entries of R − I, as SMPL flattens its rotation matrices.
        let features: Vec<f64> = rotations[1..]
            .iter()
            .flat_map(|r| (*r - DMat3::IDENTITY).transpose().to_cols_array())
            .collect();
        // Forward kinematics: G_k = G_parent · [R_k | J_k − J_parent].
        let shift = DAffine3::from_translation(pose.transl);
        let mut joint_transforms: Vec<DAffine3> = Vec::with_capacity(j);
        for k in 0..j {
            let g = match self.parents[k] {
                None => shift * DAffine3::from_mat3_translation(rotations[k], rest_joints[k]),
                Some(p) => {
                    joint_transforms[p]
                        * DAffine3::from_mat3_translation(
                            rotations[k],
                            rest_joints[k] - rest_joints[p],
                        )
                }
            };
            joint_transforms.push(g);
        }
        // A_k = G_k · [I | −J_k]: rest-pose point → posed point.
        let skinning = joint_transforms
            .iter()
            .zip(&rest_joints)
            .map(|(g, r)| *g * DAffine3::from_translation(-*r))
            .collect();
        Ok(Kinematics {
            features,
            rest_joints,
            joint_transforms,
            skinning,
        })
    }

    /// Vertex `i` before skinning: shaped, plus the pose blend shapes.
    pub(crate) fn rest_vertex(&self, i: usize, betas: &[f64], kin: &Kinematics) -> DVec3 {
        let p = kin.features.len();
        let mut v = self.shaped_vertex(i, betas);
        if self.pose_dirs.is_empty() {
            return v;
        }
        for (k, f) in kin.features.iter().enumerate() {
            if *f != 0.0 {
                let o = i * 3 * p + k;
                v += *f
                    * DVec3::new(
                        self.pose_dirs[o],
                        self.pose_dirs[o + p],
                        self.pose_dirs[o + 2 * p],
                    );
            }
        }
        v
    }

    /// Vertex `i` posed: Σ_k w_ik A_k v_rest.
    pub(crate) fn skin(&self, i: usize, rest: DVec3, kin: &Kinematics) -> DVec3 {
        self.weights[i]
            .iter()
            .map(|(k, w)| *w * kin.skinning[*k as usize].transform_point3(rest))
            .sum()
    }

    /// Vertex `i` of the posed body.
    pub(crate) fn posed_vertex(&self, i: usize, betas: &[f64], kin: &Kinematics) -> DVec3 {
        self.skin(i, self.rest_vertex(i, betas, kin), kin)
    }

    /// Posed joint positions.
    pub(crate) fn posed_joints(kin: &Kinematics) -> Vec<DVec3> {
        kin.joint_transforms.iter().map(|g| g.translation).collect()
    }

    /// Poses the model (SMPL's forward pass).
    ///
    /// # Errors
    /// A pose with the wrong number of joints or non-finite values.
    pub fn pose(&self, pose: &BodyPose) -> Result<Posed> {
        let kin = self.kinematics(pose)?;
        let rest_vertices: Vec<DVec3> = (0..self.n_vertices())
            .map(|i| self.rest_vertex(i, &pose.betas, &kin))
            .collect();
        let vertices = rest_vertices
            .iter()
            .enumerate()
            .map(|(i, v)| self.skin(i, *v, &kin))
            .collect();
        Ok(Posed {
            vertices,
            joints: Self::posed_joints(&kin),
            joint_transforms: kin.joint_transforms,
            skinning: kin.skinning,
            rest_joints: kin.rest_joints,
            rest_vertices,
        })
    }
}
