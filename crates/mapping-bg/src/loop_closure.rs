//! Loop closure between non-consecutive local maps (§V-B): a finished map that overlaps an
//! older, non-neighbouring one is aligned to it with the eq. 12 alignment, and the measured
//! correction is spread over the maps in between by a pose graph on the maps' anchors.

use faer::Mat;
use faer::linalg::solvers::Solve;
use splat_core::{Pose, Rasterizer, Twist};

use crate::align::{Grid, align_neighbours};
use crate::{LocalMap, MapAlignConfig};

/// Loop-closure options (TOML section `[mapping.loop_closure]`); only used when local maps
/// are split.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoopClosureConfig {
    /// Look for loops at all.
    pub enabled: bool,
    /// Overlap test: a candidate qualifies when at least this fraction of the new map's
    /// sampled centres lies within `overlap_distance_m` of the candidate's centres.
    pub min_overlap: f32,
    /// See `min_overlap` (m); generous, since the drift the loop corrects is unknown.
    pub overlap_distance_m: f32,
    /// Verification after alignment: of the new map's sampled centres near the candidate's
    /// surface, this fraction must lie within `fit_distance_m` of it (point-to-plane), else
    /// the loop is rejected.
    pub min_fit: f32,
    /// See `min_fit` (m).
    pub fit_distance_m: f32,
    /// Corrections larger than this are rejected as false loops (m).
    pub max_correction_m: f64,
    /// … or than this rotation (degrees).
    pub max_correction_deg: f64,
    /// Gauss–Newton iterations of the pose graph.
    pub graph_iterations: usize,
}

impl Default for LoopClosureConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            min_overlap: 0.3,
            overlap_distance_m: 0.1,
            min_fit: 0.5,
            fit_distance_m: 0.02,
            max_correction_m: 0.5,
            max_correction_deg: 20.0,
            graph_iterations: 10,
        }
    }
}

/// Sampled centres used by the overlap and fit tests.
const TEST_SAMPLES: usize = 2000;

/// Fraction of `moving`'s (sampled) centres, moved by `delta`, within `distance` of a centre
/// of `reference`.
pub fn local_map_overlap(
    reference: &LocalMap,
    moving: &LocalMap,
    delta: &Pose,
    distance: f32,
) -> f32 {
    let grid = Grid::new(&reference.cloud.means, distance);
    let means = &moving.cloud.means;
    let stride = (means.len() / TEST_SAMPLES).max(1);
    let (mut near, mut total) = (0usize, 0usize);
    for m in means.iter().step_by(stride) {
        total += 1;
        let p = delta.transform_point(m.as_dvec3()).as_vec3();
        near += usize::from(grid.nearest(p).is_some());
    }
    if total == 0 {
        0.0
    } else {
        near as f32 / total as f32
    }
}

/// Of `moving`'s (sampled) centres moved by `delta` that have a near `reference` centre
/// (within `near`) with a surface normal, the fraction within `distance` of that surface.
pub fn local_map_fit(
    reference: &LocalMap,
    moving: &LocalMap,
    delta: &Pose,
    near: f32,
    distance: f32,
) -> f32 {
    let grid = Grid::new(&reference.cloud.means, near);
    let means = &moving.cloud.means;
    let stride = (means.len() / TEST_SAMPLES).max(1);
    let (mut inliers, mut total) = (0usize, 0usize);
    for m in means.iter().step_by(stride) {
        let p = delta.transform_point(m.as_dvec3()).as_vec3();
        if let Some(d) = grid.plane_distance(p) {
            total += 1;
            inliers += usize::from(d <= distance);
        }
    }
    if total == 0 {
        0.0
    } else {
        inliers as f32 / total as f32
    }
}

/// A detected and verified loop.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LoopClosure {
    /// Index of the older map the newest one was aligned to.
    pub reference: usize,
    /// Overlap fraction that selected the candidate.
    pub overlap: f32,
    /// Fit fraction after the alignment.
    pub fit: f32,
    /// The correction of the newest map measured by the alignment (`world' = ΔT · world`).
    pub measured: Pose,
    /// Correction of every map after `reference`, oldest first (index `reference + 1 + i`).
    pub corrections: Vec<Pose>,
}

/// Looks for a loop between the newest map `maps[newest]` and a map before its neighbour;
/// when one is found and verified, returns the corrections that close it.
///
/// The candidate is the one with the largest overlap; the newest map is aligned to it
/// (eq. 12); the loop is kept only if the correction is plausible and the fit after it is
/// good. The correction is then distributed by [`distribute_correction`].
///
/// # Errors
/// A render error of the alignment.
pub fn detect_loop(
    raster: &mut dyn Rasterizer,
    maps: &[LocalMap],
    newest: usize,
    cfg: &LoopClosureConfig,
    align: &MapAlignConfig,
) -> splat_core::Result<Option<LoopClosure>> {
    if !cfg.enabled || newest < 2 || newest >= maps.len() {
        return Ok(None);
    }
    let moving = &maps[newest];
    let best = (0..newest - 1)
        .map(|i| {
            let o = local_map_overlap(&maps[i], moving, &Pose::IDENTITY, cfg.overlap_distance_m);
            (i, o)
        })
        .filter(|(_, o)| *o >= cfg.min_overlap)
        .max_by(|a, b| a.1.total_cmp(&b.1));
    let Some((reference, overlap_fraction)) = best else {
        return Ok(None);
    };
    let measured = align_neighbours(raster, &maps[reference], moving, align)?;
    if measured.translation.length() > cfg.max_correction_m
        || measured.angle_rad().to_degrees() > cfg.max_correction_deg
    {
        return Ok(None);
    }
    let fit = local_map_fit(
        &maps[reference],
        moving,
        &measured,
        align.max_distance_m,
        cfg.fit_distance_m,
    );
    if fit < cfg.min_fit {
        return Ok(None);
    }
    let anchors: Vec<Pose> = maps[reference..=newest]
        .iter()
        .map(|m| m.keyframes[0].pose)
        .collect();
    let corrections = distribute_correction(&anchors, &measured, cfg.graph_iterations);
    Ok(Some(LoopClosure {
        reference,
        overlap: overlap_fraction,
        fit,
        measured,
        corrections,
    }))
}

/// Spreads a loop correction over a chain of maps.
///
/// `anchors[0]` is the reference map's anchor (first keyframe pose, held fixed), the last is
/// the newest map's, and `measured` is the correction the newest map needs. A pose graph with
/// one edge per consecutive pair (their current relative pose) and the loop edge (the
/// relative pose after the correction) is solved by Gauss–Newton; the result is the
/// correction `world' = C · world` of every anchor after the first.
pub fn distribute_correction(anchors: &[Pose], measured: &Pose, iterations: usize) -> Vec<Pose> {
    let n = anchors.len();
    if n < 2 {
        return Vec::new();
    }
    let mut edges: Vec<Edge> = (0..n - 1)
        .map(|i| Edge {
            from: i,
            to: i + 1,
            relative: anchors[i].inverse() * anchors[i + 1],
            weight: 1.0,
        })
        .collect();
    edges.push(Edge {
        from: 0,
        to: n - 1,
        relative: anchors[0].inverse() * *measured * anchors[n - 1],
        weight: LOOP_WEIGHT,
    });
    let mut nodes = anchors.to_vec();
    optimize_graph(&mut nodes, &edges, iterations);
    nodes[1..]
        .iter()
        .zip(&anchors[1..])
        .map(|(new, old)| *new * old.inverse())
        .collect()
}

/// Information of the loop edge relative to a chain edge. The loop is a registration of two
/// overlapping maps, while a chain edge carries all the tracking drift over a local map, so
/// the loop is (nearly) enforced and the chain absorbs the error — as ORB-SLAM corrects the
/// loop keyframe's neighbourhood by the loop transform before its essential-graph pass.
const LOOP_WEIGHT: f64 = 100.0;

/// A relative-pose constraint `nodes[from]⁻¹ · nodes[to] = relative`, with its weight.
struct Edge {
    from: usize,
    to: usize,
    relative: Pose,
    weight: f64,
}

impl Edge {
    /// The residual scaled by √weight, so that Σ‖r‖² is the weighted cost.
    fn residual(&self, nodes: &[Pose]) -> [f64; 6] {
        let s = self.weight.sqrt();
        (self.relative.inverse() * nodes[self.from].inverse() * nodes[self.to])
            .log()
            .to_array()
            .map(|v| v * s)
    }
}

/// Gauss–Newton over `nodes[1..]` (node 0 fixed) with right perturbations
/// `X ← X·exp(δ)`; Jacobians by central differences (the graph is a few dozen nodes).
fn optimize_graph(nodes: &mut [Pose], edges: &[Edge], iterations: usize) {
    let free = nodes.len() - 1;
    let dim = 6 * free;
    let eps = 1e-6;
    for _ in 0..iterations {
        let mut h = Mat::<f64>::zeros(dim, dim);
        let mut g = Mat::<f64>::zeros(dim, 1);
        for e in edges {
            let r = e.residual(nodes);
            // Columns of the Jacobian for each free end of the edge.
            let mut cols: Vec<(usize, [f64; 6])> = Vec::with_capacity(12);
            for node in [e.from, e.to] {
                if node == 0 {
                    continue;
                }
                for k in 0..6 {
                    let mut d = [0.0; 6];
                    d[k] = eps;
                    let base = nodes[node];
                    nodes[node] = base * Pose::exp(Twist::from_array(d));
                    let plus = e.residual(nodes);
                    d[k] = -eps;
                    nodes[node] = base * Pose::exp(Twist::from_array(d));
                    let minus = e.residual(nodes);
                    nodes[node] = base;
                    let col = std::array::from_fn(|a| (plus[a] - minus[a]) / (2.0 * eps));
                    cols.push((6 * (node - 1) + k, col));
                }
            }
            for (a, ja) in &cols {
                g[(*a, 0)] += (0..6).map(|i| ja[i] * r[i]).sum::<f64>();
                for (b, jb) in &cols {
                    h[(*a, *b)] += (0..6).map(|i| ja[i] * jb[i]).sum::<f64>();
                }
            }
        }
        let Ok(llt) = h.llt(faer::Side::Lower) else {
            return;
        };
        let step = llt.solve(&g);
        let mut largest = 0.0f64;
        for (j, node) in nodes[1..].iter_mut().enumerate() {
            let d: [f64; 6] = std::array::from_fn(|k| -step[(6 * j + k, 0)]);
            largest = d.iter().fold(largest, |m, v| m.max(v.abs()));
            *node = *node * Pose::exp(Twist::from_array(d));
        }
        if largest < 1e-9 {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DQuat, DVec3};

    /// Anchors on a circle, as a camera walking around a room would leave them.
    fn circle(n: usize) -> Vec<Pose> {
        (0..n)
            .map(|i| {
                let a = i as f64 / n as f64 * std::f64::consts::TAU;
                Pose {
                    rotation: DQuat::from_rotation_y(a),
                    translation: DVec3::new(2.0 * a.sin(), 0.0, 2.0 - 2.0 * a.cos()),
                }
            })
            .collect()
    }

    fn error(a: &Pose, b: &Pose) -> f64 {
        (a.inverse() * *b).translation.length()
    }

    #[test]
    fn a_drifting_chain_is_pulled_onto_its_loop() {
        let truth = circle(8);
        // Odometry with the same small error on every step: drift grows along the chain.
        let step_err = Pose::exp(Twist::from_array([0.02, 0.0, -0.01, 0.0, 0.01, 0.0]));
        let mut drifted = vec![truth[0]];
        for i in 1..truth.len() {
            let rel = truth[i - 1].inverse() * truth[i];
            let prev = *drifted.last().unwrap();
            drifted.push(prev * rel * step_err);
        }
        // The loop measurement: the correction that puts the last anchor where it belongs.
        let last = truth.len() - 1;
        let measured = truth[last] * drifted[last].inverse();
        let corrections = distribute_correction(&drifted, &measured, 10);
        assert_eq!(corrections.len(), last);
        let corrected: Vec<Pose> = corrections
            .iter()
            .zip(&drifted[1..])
            .map(|(c, p)| *c * *p)
            .collect();
        // The loop edge is satisfied …
        assert!(error(&corrected[last - 1], &truth[last]) < 0.02);
        // … and the worst anchor is much closer to the truth than before (17.6 → 5.6 cm).
        // Correcting the newest anchor alone would leave 9.0 cm at the one before it.
        let worst = |err: &dyn Fn(usize) -> f64| (1..truth.len()).map(err).fold(0.0, f64::max);
        let before = worst(&|i| error(&drifted[i], &truth[i]));
        let after = worst(&|i| error(&corrected[i - 1], &truth[i]));
        assert!(
            after < 0.35 * before,
            "worst anchor error {before} → {after}"
        );
    }

    #[test]
    fn a_consistent_chain_is_left_alone() {
        let anchors = circle(5);
        let corrections = distribute_correction(&anchors, &Pose::IDENTITY, 10);
        for c in corrections {
            assert!(c.translation.length() < 1e-9 && c.angle_rad() < 1e-9);
        }
    }
}
