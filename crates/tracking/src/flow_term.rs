//! The optical-flow geometric constraint (eq. 15–17).
//!
//! A pixel `p` of frame `t` is explained by the Gaussians the renderer blended there (the
//! top-K `Contributors`, weights `α_k T_k`). Moving the camera to the pose sought for frame
//! `t + 1` moves their projected centres `q_k`; blended with the same weights, that motion is
//! the *projected* flow f̃, which should equal the *observed* flow `f` of `p` (DIS or RAFT).
//!
//! Eq. 15 blends `q_k(T_{t+1}) − p`. The centres of a pixel's Gaussians do not project exactly
//! onto `p`, so that form is not zero when the camera does not move; here the weights are
//! normalised and each centre's own displacement `q_k(T_{t+1}) − q_k(T_t)` is blended, which
//! is zero at rest and equals eq. 15 where the centres project onto `p`.
//!
//! A dynamic Gaussian (eq. 17) moves between the frames by its own motion too: its centre at
//! `t + 1` is the foreground map's, given per Gaussian in [`PreviousView::next_means`]; a
//! static one (eq. 16) stays where it was.
//!
//! The residual `(f̃ − f) / σ` per component enters the same Gauss–Newton normal equations as
//! the photometric/depth term ([`crate::ResidualTerm`]), with the same Huber kernel.

use glam::{DVec2, DVec3};
use splat_core::gaussians::NO_TAG;
use splat_core::{Contributors, GaussianCloud, Intrinsics, Pose};

use rayon::prelude::*;

use crate::align::{HUBER_K, LevelPair, NormalEquations, ResidualTerm, huber, merge_split};

/// One pixel's constraint: its Gaussians (entries of [`FlowTerm::centres`] with normalised
/// weights, `members[start..end]` of the term), where their blend projected in frame `t`, and
/// the observed flow.
#[derive(Clone, Debug, PartialEq)]
struct Sample {
    pixel: [u32; 2],
    members: std::ops::Range<usize>,
    base: DVec2,
    observed: DVec2,
    /// The object tag of the Gaussian with the largest weight (`NO_TAG`: background): the
    /// foreground object whose correction the sample sees in a stage-2 solve.
    object: u32,
}

/// A Gaussian's centre as the samples of one object tag see it: in the model camera frame,
/// moved by the pose of that tag's samples. Why shared: a Gaussian covers many pixels, so
/// projecting each centre once per evaluation, rather than once per pixel it blends into,
/// does a fraction of the work (docs/tracking.md, "The flow term's cost").
#[derive(Clone, Copy, Debug, PartialEq)]
struct Centre {
    point: DVec3,
    object: u32,
}

/// A centre projected at the sought pose, with the Jacobian of its image point (u, v) in the
/// pose's left perturbation; `None` behind the camera.
type Projected = Option<(DVec2, [f64; 6], [f64; 6])>;

/// The flow constraint of one frame pair, as a residual term of the stage-1 alignment.
#[derive(Clone, Debug, PartialEq)]
pub struct FlowTerm {
    samples: Vec<Sample>,
    centres: Vec<Centre>,
    /// (index into `centres`, normalised weight) of every sample, sample after sample.
    members: Vec<(usize, f64)>,
    intrinsics: Intrinsics,
    /// Weight of the flow residuals against λ_P/λ_D's.
    pub weight: f64,
    /// Noise scale σ of the observed flow, pixels.
    pub sigma_px: f64,
}

/// What [`FlowTerm::new`] needs of frame `t`.
pub struct PreviousView<'a> {
    /// The background cloud the contributors index.
    pub cloud: &'a GaussianCloud,
    /// Top-K contributors of the render of frame `t` at its pose (full image).
    pub contributors: &'a Contributors,
    /// `world_from_camera` of frame `t`.
    pub pose: Pose,
    /// Intrinsics of frames `t` and `t + 1` (the same camera).
    pub intrinsics: Intrinsics,
    /// Each Gaussian's centre at `t + 1` (world), index-aligned with `cloud`: the dynamic
    /// ones moved by the foreground's motion (eq. 17). `None`: every Gaussian is static
    /// (eq. 16). A `None` entry: its motion is unknown, and the pixels it contributes to are
    /// not constrained.
    pub next_means: Option<&'a [Option<glam::Vec3>]>,
}

impl FlowTerm {
    /// The constraint for the pixels of frame `t` (every `stride`-th in x and y) where
    /// `observed(x, y)` gives a flow (`None`: unreliable, dynamic or occluded) and the render
    /// has contributors. `model` is the camera at which stage 1 renders frame `t + 1`'s model
    /// view (the predicted pose), the reference of the relative motion it solves for.
    pub fn new(
        previous: &PreviousView<'_>,
        model: Pose,
        observed: impl Fn(u32, u32) -> Option<[f32; 2]>,
        stride: u32,
        weight: f64,
        sigma_px: f64,
    ) -> Self {
        let k = previous.intrinsics;
        let prev_from_world = previous.pose.inverse();
        let model_from_world = model.inverse();
        let mut samples = Vec::new();
        let mut centres = Vec::new();
        let mut members = Vec::new();
        let mut entry: std::collections::HashMap<(u32, u32), usize> = Default::default();
        for y in (0..k.height).step_by(stride.max(1) as usize) {
            for x in (0..k.width).step_by(stride.max(1) as usize) {
                let Some(f) = observed(x, y) else { continue };
                let weights: Vec<(u32, f32)> = previous.contributors.pixel(x, y).collect();
                let total: f64 = weights.iter().map(|&(_, w)| f64::from(w)).sum();
                if !(total > 1e-3) {
                    continue;
                }
                let object = weights
                    .iter()
                    .max_by(|a, b| a.1.total_cmp(&b.1))
                    .map_or(NO_TAG, |&(id, _)| previous.cloud.object_ids[id as usize]);
                let mut base = DVec2::ZERO;
                let start = members.len();
                let mut known = true;
                for &(id, w) in &weights {
                    let mu = previous.cloud.means[id as usize].as_dvec3();
                    let next = match previous.next_means {
                        None => Some(mu),
                        Some(n) => n.get(id as usize).copied().flatten().map(|m| m.as_dvec3()),
                    };
                    let Some(next) = next else {
                        known = false;
                        break;
                    };
                    let w = f64::from(w) / total;
                    let c_prev = prev_from_world.transform_point(mu);
                    if c_prev.z <= 1e-3 {
                        continue;
                    }
                    base += w * project(&k, c_prev);
                    let index = *entry.entry((id, object)).or_insert_with(|| {
                        centres.push(Centre {
                            point: model_from_world.transform_point(next),
                            object,
                        });
                        centres.len() - 1
                    });
                    members.push((index, w));
                }
                if !known {
                    // Its entries stay: another sample may share them, and unused ones cost
                    // one projection each.
                    members.truncate(start);
                    continue;
                }
                samples.push(Sample {
                    pixel: [x, y],
                    members: start..members.len(),
                    base,
                    observed: DVec2::new(f64::from(f[0]), f64::from(f[1])),
                    object,
                });
            }
        }
        Self {
            samples,
            centres,
            members,
            intrinsics: k,
            weight,
            sigma_px,
        }
    }

    /// Pixels constrained.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether no pixel is constrained.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The projected flow f̃ of every constrained pixel when frame `t + 1`'s camera is the model
    /// camera moved by `model_from_obs` (eq. 15).
    pub fn projected_flow(&self, model_from_obs: &Pose) -> Vec<DVec2> {
        let obs_from_model = model_from_obs.inverse();
        self.samples
            .iter()
            .map(|s| {
                let q: DVec2 = self.members[s.members.clone()]
                    .iter()
                    .map(|&(i, w)| {
                        let c = self.centres[i].point;
                        w * project(&self.intrinsics, obs_from_model.transform_point(c))
                    })
                    .sum();
                q - s.base
            })
            .collect()
    }
}

fn project(k: &Intrinsics, c: DVec3) -> DVec2 {
    DVec2::new(
        f64::from(k.fx) * c.x / c.z + f64::from(k.cx),
        f64::from(k.fy) * c.y / c.z + f64::from(k.cy),
    )
}

impl ResidualTerm for FlowTerm {
    fn linearize_split(
        &self,
        _data: &LevelPair<'_>,
        model_from_obs: &Pose,
        objects: &[Pose],
    ) -> Vec<NormalEquations> {
        self.accumulate::<true>(model_from_obs, objects)
    }

    fn cost_split(
        &self,
        _data: &LevelPair<'_>,
        model_from_obs: &Pose,
        objects: &[Pose],
    ) -> Vec<NormalEquations> {
        self.accumulate::<false>(model_from_obs, objects)
    }
}

impl FlowTerm {
    /// The residuals' normal equations, or with `JACOBIANS = false` their cost and counts
    /// alone, summed in the same order so that both give the same cost bit for bit.
    fn accumulate<const JACOBIANS: bool>(
        &self,
        model_from_obs: &Pose,
        objects: &[Pose],
    ) -> Vec<NormalEquations> {
        // The pose each kind of sample sees (the camera's, or an object's corrected one),
        // inverted, with the rotation of the pose itself (Rᵀ of the inverse).
        let seen: Vec<(Pose, glam::DMat3)> = std::iter::once(*model_from_obs)
            .chain(objects.iter().map(|a| *a * *model_from_obs))
            .map(|m| (m.inverse(), m.rotation_matrix()))
            .collect();
        let (fx, fy) = (f64::from(self.intrinsics.fx), f64::from(self.intrinsics.fy));
        let index_of = |object: u32| {
            (object as usize)
                .checked_add(1)
                .filter(|&i| i < seen.len())
                .unwrap_or(0)
        };
        let projected: Vec<Projected> = self
            .centres
            .par_iter()
            .map(|centre| {
                let (obs_from_model, r) = seen[index_of(centre.object)];
                let c = centre.point;
                let p = obs_from_model.transform_point(c);
                if p.z <= 1e-3 {
                    return None;
                }
                let q = project(&self.intrinsics, p);
                if !JACOBIANS {
                    return Some((q, [0.0; 6], [0.0; 6]));
                }
                // Left perturbation δ of model_from_obs: p = (exp(δ)·M)⁻¹ c
                // ≈ M⁻¹ (c − δ_ρ − δ_φ × c), so ∂p/∂δ_ρ = −Rᵀ and ∂p/∂δ_φ = Rᵀ [c]×.
                let iz = 1.0 / p.z;
                let du = DVec3::new(fx * iz, 0.0, -fx * p.x * iz * iz);
                let dv = DVec3::new(0.0, fy * iz, -fy * p.y * iz * iz);
                let row = |grad: DVec3| {
                    // grad·Rᵀ = (R grad)ᵀ; grad·Rᵀ[c]× v = ((R grad) × c)·v.
                    let g = r * grad;
                    let rot = g.cross(c);
                    [-g.x, -g.y, -g.z, rot.x, rot.y, rot.z]
                };
                Some((q, row(du), row(dv)))
            })
            .collect();
        let empty = vec![NormalEquations::default(); seen.len()];
        let parts: Vec<Vec<NormalEquations>> = self
            .samples
            .par_chunks(256)
            .map(|chunk| {
                let mut eqs = empty.clone();
                'sample: for s in chunk {
                    let eq = &mut eqs[index_of(s.object)];
                    let (mut q, mut ju, mut jv) = (DVec2::ZERO, [0.0; 6], [0.0; 6]);
                    for &(i, w) in &self.members[s.members.clone()] {
                        let Some((qc, du, dv)) = &projected[i] else {
                            continue 'sample;
                        };
                        q += w * *qc;
                        if JACOBIANS {
                            for (row, d) in [(&mut ju, du), (&mut jv, dv)] {
                                for (a, b) in row.iter_mut().zip(d) {
                                    *a += w * b;
                                }
                            }
                        }
                    }
                    let r = (q - s.base - s.observed) / self.sigma_px;
                    for (j, r) in [(ju, r.x), (jv, r.y)] {
                        let (w, cost) = huber(r, HUBER_K);
                        if JACOBIANS {
                            eq.add(&j.map(|v| v / self.sigma_px), r, self.weight * w);
                        } else {
                            eq.count(r);
                        }
                        eq.cost += self.weight * cost;
                    }
                }
                eqs
            })
            .collect();
        parts.iter().fold(empty, |a, b| merge_split(a, b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pyramid;
    use glam::{Quat, Vec3};
    use splat_core::{
        Camera, CpuRasterizer, GaussianInit, Image, Rasterizer, RenderOptions, Twist,
    };

    /// A textured, dented wall of small Gaussians 2 m in front of the camera at the origin.
    fn scene() -> GaussianCloud {
        let mut cloud = GaussianCloud::new();
        for i in 0..60 {
            for j in 0..45 {
                let (x, y) = (-1.5 + 0.05 * i as f32, -1.1 + 0.05 * j as f32);
                cloud.push(GaussianInit {
                    mean: Vec3::new(x, y, 2.0 + 0.3 * (x * 2.0).sin() * (y * 1.5).cos()),
                    scale: Vec3::splat(0.02),
                    rotation: Quat::IDENTITY,
                    opacity: 0.95,
                    color: Vec3::new(0.5 + 0.4 * (i % 3) as f32 / 2.0, 0.5, 0.5),
                });
            }
        }
        cloud
    }

    fn intrinsics() -> Intrinsics {
        Intrinsics::try_new(80.0, 80.0, 39.5, 29.5, 80, 60).unwrap()
    }

    fn contributors(cloud: &GaussianCloud, pose: Pose) -> Contributors {
        let opts = RenderOptions {
            top_k: 8,
            ..RenderOptions::default()
        };
        CpuRasterizer
            .render(cloud, &Camera::from_world_pose(intrinsics(), pose), &opts)
            .unwrap()
            .contributors
            .unwrap()
    }

    /// The scene and its contributors seen from the origin.
    fn at_rest() -> (GaussianCloud, Contributors) {
        let cloud = scene();
        let c = contributors(&cloud, Pose::IDENTITY);
        (cloud, c)
    }

    fn view<'a>(cloud: &'a GaussianCloud, c: &'a Contributors, pose: Pose) -> PreviousView<'a> {
        PreviousView {
            cloud,
            contributors: c,
            pose,
            intrinsics: intrinsics(),
            next_means: None,
        }
    }

    /// A small rigid camera motion (a few pixels of flow).
    fn motion() -> Pose {
        Pose::exp(Twist {
            rho: glam::DVec3::new(0.03, -0.02, 0.04),
            phi: glam::DVec3::new(0.01, 0.02, -0.015),
        })
    }

    #[test]
    fn projected_flow_is_the_analytic_flow_of_a_rigid_motion() {
        let (cloud, c) = at_rest();
        let (prev, next) = (Pose::IDENTITY, motion());
        let view = view(&cloud, &c, prev);
        // Model camera at the true pose: the relative motion is the identity.
        let term = FlowTerm::new(&view, next, |_, _| Some([0.0; 2]), 1, 1.0, 1.0);
        assert!(term.len() > 3000, "{} pixels", term.len());
        let flow = term.projected_flow(&Pose::IDENTITY);
        // Analytic: the surface point each pixel sees (rendered depth), moved rigidly.
        let k = intrinsics();
        let depth = CpuRasterizer
            .render(
                &cloud,
                &Camera::from_world_pose(k, prev),
                &RenderOptions::default(),
            )
            .unwrap()
            .normalized_depth(0.5);
        let next_from_prev = next.inverse() * prev;
        let mut errors = Vec::new();
        for (s, f) in term.samples.iter().zip(&flow) {
            let [x, y] = s.pixel;
            let d = *depth.get(x, y);
            if d <= 0.0 {
                continue;
            }
            let p = glam::Vec2::new(x as f32, y as f32);
            let point = next_from_prev.transform_point(k.unproject(p, d).as_dvec3());
            let expected = project(&k, point) - p.as_dvec2();
            assert!(expected.length() > 1.0, "the motion moves every pixel");
            errors.push((expected - *f).length());
        }
        errors.sort_by(f64::total_cmp);
        let median = errors[errors.len() / 2];
        let p95 = errors[errors.len() * 95 / 100];
        // The blended centres lie around the surface point, not on it: a fraction of a pixel.
        assert!(
            median < 0.05 && p95 < 0.3,
            "median {median} px, 95th {p95} px"
        );
        // And at rest the projected flow vanishes.
        let still = FlowTerm::new(&view, prev, |_, _| Some([0.0; 2]), 1, 1.0, 1.0);
        let rest = still.projected_flow(&Pose::IDENTITY);
        assert!(rest.iter().all(|f| f.length() < 1e-9));
    }

    #[test]
    fn projected_flow_of_moving_gaussians_is_the_analytic_flow_of_both_motions() {
        let (cloud, c) = at_rest();
        let (prev, next) = (Pose::IDENTITY, motion());
        // The whole wall moves too (eq. 17): a turn and a shift in the world.
        let object = Pose::exp(Twist {
            rho: glam::DVec3::new(-0.05, 0.03, 0.02),
            phi: glam::DVec3::new(0.0, -0.02, 0.01),
        });
        let moved: Vec<Option<Vec3>> = cloud
            .means
            .iter()
            .map(|m| Some(object.transform_point(m.as_dvec3()).as_vec3()))
            .collect();
        let mut view = view(&cloud, &c, prev);
        view.next_means = Some(&moved);
        let term = FlowTerm::new(&view, next, |_, _| Some([0.0; 2]), 1, 1.0, 1.0);
        let flow = term.projected_flow(&Pose::IDENTITY);
        let k = intrinsics();
        let depth = CpuRasterizer
            .render(
                &cloud,
                &Camera::from_world_pose(k, prev),
                &RenderOptions::default(),
            )
            .unwrap()
            .normalized_depth(0.5);
        let next_from_prev = next.inverse() * object * prev;
        let mut errors = Vec::new();
        for (s, f) in term.samples.iter().zip(&flow) {
            let [x, y] = s.pixel;
            let d = *depth.get(x, y);
            if d <= 0.0 {
                continue;
            }
            let p = glam::Vec2::new(x as f32, y as f32);
            let point = next_from_prev.transform_point(k.unproject(p, d).as_dvec3());
            let expected = project(&k, point) - p.as_dvec2();
            errors.push((expected - *f).length());
        }
        assert!(errors.len() > 3000, "{} pixels", errors.len());
        errors.sort_by(f64::total_cmp);
        let median = errors[errors.len() / 2];
        let p95 = errors[errors.len() * 95 / 100];
        assert!(
            median < 0.05 && p95 < 0.3,
            "median {median} px, 95th {p95} px"
        );
        // A Gaussian of unknown motion takes its pixels out of the constraint.
        let mut unknown = moved.clone();
        for m in unknown.iter_mut().step_by(2) {
            *m = None;
        }
        let mut partial = view;
        partial.next_means = Some(&unknown);
        let fewer = FlowTerm::new(&partial, next, |_, _| Some([0.0; 2]), 1, 1.0, 1.0);
        assert!(
            fewer.len() < term.len() / 4,
            "{} of {}",
            fewer.len(),
            term.len()
        );
    }

    fn dummy_level() -> Vec<pyramid::Level> {
        pyramid::build(
            Image::new(8, 6, 0.0),
            Image::new(8, 6, 0.0),
            Intrinsics::try_new(8.0, 8.0, 3.5, 2.5, 8, 6).unwrap(),
            1,
        )
    }

    #[test]
    fn the_gradient_matches_finite_differences() {
        let (cloud, c) = at_rest();
        let still = view(&cloud, &c, Pose::IDENTITY);
        gradient_matches_finite_differences(&still);
        // Eq. 17: the Gaussians move by their own motion as well.
        let moved: Vec<Option<Vec3>> = cloud
            .means
            .iter()
            .map(|m| Some(*m + Vec3::new(0.02, -0.01, 0.03)))
            .collect();
        let mut dynamic = view(&cloud, &c, Pose::IDENTITY);
        dynamic.next_means = Some(&moved);
        gradient_matches_finite_differences(&dynamic);
    }

    /// The term of `view` (every 2nd pixel, σ 2 px) with observed flow a little off the
    /// projected one, so every residual stays inside the Huber threshold (cost ½ Σ w r²,
    /// gradient Jᵀ W r).
    fn near_term(view: &PreviousView<'_>) -> FlowTerm {
        FlowTerm::new(
            view,
            Pose::IDENTITY,
            |x, y| Some([0.3 + 0.001 * x as f32, -0.2 + 0.001 * y as f32]),
            2,
            1.0,
            2.0,
        )
    }

    /// The flow term ignores the pyramid level; any will do.
    fn pair(level: &[pyramid::Level]) -> LevelPair<'_> {
        LevelPair {
            observed: &level[0],
            model: &level[0],
            objects: None,
        }
    }

    /// A camera a little off the identity, to linearise at.
    fn near_identity() -> Pose {
        Pose::exp(Twist {
            rho: glam::DVec3::new(0.002, 0.001, -0.001),
            phi: glam::DVec3::new(-0.001, 0.0005, 0.001),
        })
    }

    fn gradient_matches_finite_differences(view: &PreviousView<'_>) {
        let term = near_term(view);
        let level = dummy_level();
        let pair = pair(&level);
        let at = near_identity();
        let eq = term.linearize(&pair, &at);
        assert_eq!(eq.inliers, eq.count, "all residuals quadratic");
        let h = 1e-6;
        for a in 0..6 {
            let mut d = [0.0; 6];
            d[a] = h;
            let plus = term
                .linearize(&pair, &at.perturbed(Twist::from_array(d)))
                .cost;
            d[a] = -h;
            let minus = term
                .linearize(&pair, &at.perturbed(Twist::from_array(d)))
                .cost;
            let numeric = (plus - minus) / (2.0 * h);
            let rel = (numeric - eq.g[a]).abs() / eq.g[a].abs().max(1e-3);
            assert!(
                rel < 1e-4,
                "component {a}: analytic {} numeric {numeric}",
                eq.g[a]
            );
        }
    }

    #[test]
    fn the_gradients_in_the_camera_and_an_objects_motion_match_finite_differences() {
        // The left half of the wall is a foreground object (eq. 17) moving by its own
        // motion; stage 2 solves for its correction A beside the camera.
        let (mut cloud, c) = at_rest();
        for (tag, m) in cloud.object_ids.iter_mut().zip(&cloud.means) {
            *tag = if m.x < 0.0 { 0 } else { NO_TAG };
        }
        let moved: Vec<Option<Vec3>> = cloud
            .means
            .iter()
            .map(|m| {
                Some(if m.x < 0.0 {
                    *m + Vec3::new(0.03, 0.01, -0.02)
                } else {
                    *m
                })
            })
            .collect();
        let mut dynamic = view(&cloud, &c, Pose::IDENTITY);
        dynamic.next_means = Some(&moved);
        let term = near_term(&dynamic);
        let level = dummy_level();
        let pair = pair(&level);
        let camera = near_identity();
        let object = Pose::exp(Twist {
            rho: glam::DVec3::new(-0.003, 0.002, 0.001),
            phi: glam::DVec3::new(0.002, -0.001, 0.0015),
        });
        let eqs = term.linearize_split(&pair, &camera, &[object]);
        assert!(
            eqs[0].count > 100 && eqs[1].count > 100,
            "both kinds sampled"
        );
        assert!(
            eqs.iter().all(|e| e.inliers == e.count),
            "all residuals quadratic"
        );
        let cost = |m: &Pose, a: &Pose| {
            term.linearize_split(&pair, m, &[*a])
                .iter()
                .map(|e| e.cost)
                .sum::<f64>()
        };
        // The camera moves the object's pose by Ad(A) ξ; the correction by α.
        let ad = crate::objects::adjoint(&object);
        let h = 1e-6;
        for a in 0..6 {
            let mut d = [0.0; 6];
            d[a] = h;
            let plus = Twist::from_array(d);
            d[a] = -h;
            let minus = Twist::from_array(d);
            let numeric_camera = (cost(&camera.perturbed(plus), &object)
                - cost(&camera.perturbed(minus), &object))
                / (2.0 * h);
            let analytic_camera = eqs[0].g[a] + (0..6).map(|i| ad[i][a] * eqs[1].g[i]).sum::<f64>();
            let numeric_object = (cost(&camera, &object.perturbed(plus))
                - cost(&camera, &object.perturbed(minus)))
                / (2.0 * h);
            for (what, n, an) in [
                ("camera", numeric_camera, analytic_camera),
                ("object", numeric_object, eqs[1].g[a]),
            ] {
                let rel = (n - an).abs() / an.abs().max(1e-3);
                assert!(
                    rel < 1e-4,
                    "{what} component {a}: analytic {an} numeric {n}"
                );
            }
        }
    }

    /// The solver judges a trial step after a rejected one by `cost_split`; it must give the
    /// linearisation's cost, count and inliers bit for bit, an object's split included.
    #[test]
    fn the_cost_alone_is_the_linearisations_cost_bit_for_bit() {
        let (mut cloud, c) = at_rest();
        for (tag, m) in cloud.object_ids.iter_mut().zip(&cloud.means) {
            *tag = if m.x < 0.0 { 0 } else { NO_TAG };
        }
        let view = view(&cloud, &c, Pose::IDENTITY);
        // Observed flows ever further off the projected one across the image: residuals on
        // both sides of the Huber threshold.
        let term = FlowTerm::new(
            &view,
            Pose::IDENTITY,
            |x, y| Some([0.3 + 0.06 * x as f32, -0.2 - 0.03 * y as f32]),
            2,
            1.0,
            1.0,
        );
        let level = dummy_level();
        let pair = pair(&level);
        let object = Pose::exp(Twist {
            rho: glam::DVec3::new(-0.003, 0.002, 0.001),
            phi: glam::DVec3::new(0.002, -0.001, 0.0015),
        });
        let full = term.linearize_split(&pair, &near_identity(), &[object]);
        let cost = term.cost_split(&pair, &near_identity(), &[object]);
        assert_eq!((full.len(), cost.len()), (2, 2));
        for (f, c) in full.iter().zip(&cost) {
            assert!(f.count > 100, "{} residuals", f.count);
            assert!(f.inliers < f.count, "some residuals in the Huber tail");
            assert_eq!(f.cost.to_bits(), c.cost.to_bits());
            assert_eq!((f.count, f.inliers), (c.count, c.inliers));
        }
    }

    #[test]
    fn flow_alone_recovers_the_camera_motion() {
        let (cloud, c) = at_rest();
        let view = view(&cloud, &c, Pose::IDENTITY);
        let truth = motion();
        // The observed flow: the exact projected flow at the true pose.
        let exact = FlowTerm::new(&view, truth, |_, _| Some([0.0; 2]), 1, 1.0, 1.0);
        let flows: std::collections::HashMap<[u32; 2], DVec2> = exact
            .samples
            .iter()
            .map(|s| s.pixel)
            .zip(exact.projected_flow(&Pose::IDENTITY))
            .collect();
        // Stage 1 predicts no motion: the model camera is frame t's.
        let term = FlowTerm::new(
            &view,
            Pose::IDENTITY,
            |x, y| flows.get(&[x, y]).map(|f| [f.x as f32, f.y as f32]),
            1,
            1.0,
            1.0,
        );
        let level = dummy_level();
        let a = crate::align(&level, &level, &[&term], &crate::SolverConfig::default());
        let err = (a.model_from_obs.translation - truth.translation).length();
        let angle = (a.model_from_obs.inverse() * truth).angle_rad();
        assert!(err < 1e-4 && angle < 1e-4, "off by {err} m, {angle} rad");
    }
}
