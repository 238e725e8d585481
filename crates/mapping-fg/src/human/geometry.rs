//! A human's Gaussians in the world at one frame, G_{t+1}(D) of eq. 7–8: skinned onto the
//! fitted body, deformed by the network in the body (root) frame, moved by the photometric
//! root correction; and the chain rule from the renderer's gradients back to the network's
//! outputs and the root correction.

use faer::Mat;
use glam::{DMat3, DQuat, DVec3, Quat, Vec3, Vec4};
use smpl::{BodyModel, BodyPose, FacetBinding, follow_mesh};
use splat_core::{GaussianCloud, Pose, Twist};

use crate::Result;

/// The body-bound Gaussians of a human: their shared attributes at rest.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub(crate) struct Body {
    /// Gaussians on the shaped rest mesh (body frame): centres and rotations at rest, the
    /// shared colour, opacity and scale.
    pub(crate) canonical: GaussianCloud,
    pub(crate) bindings: Vec<FacetBinding>,
    /// The shaped rest mesh the bindings refer to.
    pub(crate) rest_vertices: Vec<DVec3>,
    /// β of this person (fixed after birth).
    pub(crate) betas: Vec<f64>,
}

/// The network's deformation of one frame: Δμ and ΔR (axis-angle) per Gaussian, body frame.
pub(crate) type Deformation = Mat<f64>;

/// How a posed cloud was built, for [`Trace::chain`].
pub(crate) struct Trace {
    /// Rotations after skinning, before the network.
    skinned_rotations: Vec<Quat>,
    /// Centres after the network, before the root correction.
    deformed_means: Vec<DVec3>,
    /// The root's rotation (body frame → world).
    root_rotation: DMat3,
    /// The correction's rotation, translation and centre (the pelvis).
    correction: (DQuat, DVec3, DVec3),
}

/// dL/d(network outputs) (N × 6) and dL/d(root correction twist).
pub(crate) struct Chain {
    pub(crate) outputs: Mat<f64>,
    pub(crate) root: Twist,
}

/// The pelvis in the world: SMPL rotates the body about it, so a correction about it leaves
/// the translation and rotation separable.
pub(crate) fn pelvis(model: &BodyModel, pose: &BodyPose) -> Result<DVec3> {
    Ok(model.pose(pose)?.joints[0])
}

/// `pose` with the rigid correction `(rotation, translation)` about its pelvis folded in.
pub(crate) fn corrected(pose: &BodyPose, correction: &Pose) -> BodyPose {
    let root = DQuat::from_scaled_axis(pose.global_orient);
    let mut out = pose.clone();
    out.global_orient = smpl::rotation::quat_to_axis_angle(correction.rotation * root);
    out.transl += correction.translation;
    out
}

impl Body {
    /// The Gaussians at `pose` (world), deformed by `deformation` when given, then moved by
    /// `correction` (a rotation and translation about the pelvis, identity for none), and
    /// how they were built.
    pub(crate) fn posed(
        &self,
        model: &BodyModel,
        pose: &BodyPose,
        deformation: Option<&Deformation>,
        correction: &Pose,
    ) -> Result<(GaussianCloud, Trace)> {
        let mut pose = pose.clone();
        pose.betas.clone_from(&self.betas);
        let body = model.pose(&pose)?;
        let mut cloud = self.canonical.clone();
        follow_mesh(
            &mut cloud,
            &self.bindings,
            &model.faces,
            &self.rest_vertices,
            &body.vertices,
        );
        let skinned_rotations = cloud.rotations.clone();
        let root_rotation = DMat3::from_quat(DQuat::from_scaled_axis(pose.global_orient));
        let mut deformed_means: Vec<DVec3> = cloud.means.iter().map(|m| m.as_dvec3()).collect();
        if let Some(d) = deformation {
            for (k, (m, q)) in deformed_means
                .iter_mut()
                .zip(&mut cloud.rotations)
                .enumerate()
            {
                let dm = DVec3::new(d[(k, 0)], d[(k, 1)], d[(k, 2)]);
                let w = root_rotation * DVec3::new(d[(k, 3)], d[(k, 4)], d[(k, 5)]);
                *m += root_rotation * dm;
                *q = small_rotation(w) * *q;
            }
        }
        let centre = body.joints[0];
        let (rq, rt) = (correction.rotation, correction.translation);
        for (out, (m, q)) in cloud
            .means
            .iter_mut()
            .zip(deformed_means.iter().zip(cloud.rotations.iter_mut()))
        {
            *out = (rq * (*m - centre) + centre + rt).as_vec3();
            *q = rq.as_quat() * *q;
        }
        let trace = Trace {
            skinned_rotations,
            deformed_means,
            root_rotation,
            correction: (rq, rt, centre),
        };
        Ok((cloud, trace))
    }
}

/// (ω/2, 1) as a quaternion, not normalised: linear in ω, so its derivative is exact, and the
/// renderer normalises (its rotation gradient is through the normalisation).
fn small_rotation(w: DVec3) -> Quat {
    Quat::from_xyzw(0.5 * w.x as f32, 0.5 * w.y as f32, 0.5 * w.z as f32, 1.0)
}

/// ⟨g, d(a ⊗ (½e_i, 0) ⊗ b)⟩ for i = x, y, z: how a rotation between a and b moves the loss.
fn between(g: Vec4, a: Quat, b: Quat) -> DVec3 {
    let e = |v: Vec3| {
        let p = a * Quat::from_xyzw(0.5 * v.x, 0.5 * v.y, 0.5 * v.z, 0.0) * b;
        f64::from(g.dot(Vec4::from(p)))
    };
    DVec3::new(e(Vec3::X), e(Vec3::Y), e(Vec3::Z))
}

impl Trace {
    /// The chain rule from the renderer's gradients on the world centres and rotations of
    /// `cloud` (the cloud this trace built) to the network's outputs (body frame) and the
    /// root correction (a left twist about the pelvis: translation ρ, rotation φ).
    pub(crate) fn chain(
        &self,
        cloud: &GaussianCloud,
        d_means: &[Vec3],
        d_rotations: &[Vec4],
    ) -> Chain {
        let (rq, _, centre) = self.correction;
        let rm = DMat3::from_quat(rq);
        let to_body = self.root_rotation.transpose() * rm.transpose();
        let to_root = self.root_rotation.transpose();
        let mut outputs = Mat::zeros(cloud.len(), 6);
        let (mut rho, mut phi) = (DVec3::ZERO, DVec3::ZERO);
        for k in 0..cloud.len() {
            let gm = d_means[k].as_dvec3();
            let gq = d_rotations[k];
            rho += gm;
            phi += (rm * (self.deformed_means[k] - centre)).cross(gm);
            phi += between(gq, Quat::IDENTITY, cloud.rotations[k]);
            let dm = to_body * gm;
            let dw = to_root * between(gq, rq.as_quat(), self.skinned_rotations[k]);
            for (j, v) in dm.to_array().into_iter().chain(dw.to_array()).enumerate() {
                outputs[(k, j)] = v;
            }
        }
        Chain {
            outputs,
            root: Twist { rho, phi },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use smpl::{FacetOptions, gaussians_on_facets, open_body};

    fn body(model: &BodyModel) -> Body {
        let rest = model.pose(&BodyPose::rest(model.n_joints())).unwrap();
        let (canonical, bindings) =
            gaussians_on_facets(&rest.rest_vertices, &model.faces, &FacetOptions::default());
        Body {
            canonical,
            bindings,
            rest_vertices: rest.rest_vertices,
            betas: Vec::new(),
        }
    }

    fn pose(model: &BodyModel) -> BodyPose {
        let mut p = BodyPose::rest(model.n_joints());
        p.global_orient = DVec3::new(0.1, 0.7, -0.05);
        p.transl = DVec3::new(0.3, 0.9, 3.0);
        p.body_pose[0] = DVec3::new(0.4, 0.0, 0.1);
        p
    }

    /// L = Σ a_k·μ_k + b_k·q_k over a subset of Gaussians, for fixed random a, b.
    fn loss(posed: &(GaussianCloud, Trace), a: &[Vec3], b: &[Vec4]) -> f64 {
        let c = &posed.0;
        (0..a.len())
            .map(|k| {
                f64::from(a[k].dot(c.means[k * 37]))
                    + f64::from(b[k].dot(Vec4::from(c.rotations[k * 37])))
            })
            .sum()
    }

    #[test]
    fn the_chain_rule_matches_finite_differences() {
        let model = open_body();
        let b = body(&model);
        let p = pose(&model);
        let n = b.canonical.len();
        let mut rng = fastrand::Rng::with_seed(4);
        let mut r = || rng.f32() - 0.5;
        let picked = n / 37;
        let a: Vec<Vec3> = (0..picked).map(|_| Vec3::new(r(), r(), r())).collect();
        let bq: Vec<Vec4> = (0..picked).map(|_| Vec4::new(r(), r(), r(), r())).collect();
        let d = Mat::from_fn(n, 6, |i, j| 0.01 * ((i * 7 + j * 3) % 11) as f64 / 11.0);
        let correction = Pose::exp(Twist {
            rho: DVec3::new(0.01, -0.02, 0.005),
            phi: DVec3::new(0.02, 0.01, -0.03),
        });
        let posed = b.posed(&model, &p, Some(&d), &correction).unwrap();
        let mut dm = vec![Vec3::ZERO; n];
        let mut dq = vec![Vec4::ZERO; n];
        for k in 0..picked {
            dm[k * 37] = a[k];
            dq[k * 37] = bq[k];
        }
        let chain = posed.1.chain(&posed.0, &dm, &dq);
        let h = 1e-3;
        // The network's outputs of a few Gaussians.
        for k in [0usize, 5, 40] {
            for j in 0..6 {
                let mut up = d.clone();
                up[(k * 37, j)] += h;
                let mut down = d.clone();
                down[(k * 37, j)] -= h;
                let fu = loss(
                    &b.posed(&model, &p, Some(&up), &correction).unwrap(),
                    &a,
                    &bq,
                );
                let fd = loss(
                    &b.posed(&model, &p, Some(&down), &correction).unwrap(),
                    &a,
                    &bq,
                );
                let numeric = (fu - fd) / (2.0 * h);
                let analytic = chain.outputs[(k * 37, j)];
                assert!(
                    (numeric - analytic).abs() < 2e-3 * (1.0 + numeric.abs()),
                    "output ({k}, {j}): {analytic} vs {numeric}"
                );
            }
        }
        // The root correction, as a left twist about the pelvis.
        let about = |xi: Twist| {
            let e = Pose::exp(Twist {
                rho: DVec3::ZERO,
                phi: xi.phi,
            });
            let c = Pose {
                rotation: e.rotation * correction.rotation,
                translation: correction.translation + xi.rho,
            };
            loss(&b.posed(&model, &p, Some(&d), &c).unwrap(), &a, &bq)
        };
        let g = chain.root;
        for i in 0..6 {
            let mut v = [0.0; 6];
            v[i] = h;
            let up = about(Twist::from_array(v));
            v[i] = -h;
            let down = about(Twist::from_array(v));
            let numeric = (up - down) / (2.0 * h);
            let analytic = g.to_array()[i];
            assert!(
                (numeric - analytic).abs() < 2e-3 * (1.0 + numeric.abs()),
                "root {i}: {analytic} vs {numeric}"
            );
        }
    }
}
