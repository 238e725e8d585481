//! The mapping options (TOML section `[mapping]`).

use splat_core::loss::AppearanceWeights;
use splat_core::optim::GroupRates;

use crate::{DensifyConfig, GhostConfig, LoopClosureConfig, MapAlignConfig};

/// Mapping options (TOML section `[mapping]`). Measured choices are in `docs/tuning.md`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MappingConfig {
    /// Where Gaussians are added and which are pruned (`[mapping.densify]`).
    pub densify: DensifyConfig,
    /// Optimisation iterations after each keyframe.
    pub iterations: usize,
    /// Keyframes of the local map optimised together (the latest ones).
    pub window: usize,
    /// λ_P, λ_D and the L1 weight inside L_P of eq. 11 (`[mapping.weights]`).
    pub weights: AppearanceWeights,
    /// Adam learning rate of each Gaussian parameter group (`[mapping.rates]`).
    pub rates: GroupRates,
    /// Scale regulariser: log-scales above ln(this, metres) are pulled back.
    pub max_scale_m: f32,
    /// Weight of the scale regulariser.
    pub scale_weight: f32,
    /// Weight of the free-space term: the mean rendered alpha over a keyframe's
    /// [`crate::Keyframe::free_space`] pixels. Only keyframes that carry such a mask (a rigid
    /// item's views) feel it; the background's carry none.
    pub free_space_weight: f32,
    /// Start new local maps at all. Off by default: one map tracks the short benchmark
    /// sequences best; splits (and with them loop closure) pay off on long sequences, where
    /// one map grows without bound.
    pub split_local_maps: bool,
    /// A new local map starts beyond this distance from the map's first keyframe (m).
    pub new_map_translation_m: f64,
    /// … or beyond this rotation (degrees); Gaussian-SLAM uses 0.5 m / 50°.
    pub new_map_rotation_deg: f64,
    /// Alignment of a finished local map to its predecessor (eq. 12), also used to align
    /// a loop.
    pub align: MapAlignConfig,
    /// Loop closure between non-consecutive local maps.
    pub loop_closure: LoopClosureConfig,
    /// Removal of Gaussians that something moving left behind (`[mapping.ghosts]`).
    pub ghosts: GhostConfig,
}

impl Default for MappingConfig {
    fn default() -> Self {
        Self {
            densify: DensifyConfig::default(),
            iterations: 10,
            window: 4,
            weights: AppearanceWeights::default(),
            rates: GroupRates {
                means: Some(2e-4),
                log_scales: Some(5e-3),
                rotations: Some(1e-3),
                opacity_logits: Some(5e-2),
                sh_dc: Some(5e-3),
            },
            max_scale_m: 0.1,
            scale_weight: 0.01,
            free_space_weight: 1.0,
            split_local_maps: false,
            new_map_translation_m: 0.5,
            new_map_rotation_deg: 50.0,
            align: MapAlignConfig::default(),
            loop_closure: LoopClosureConfig::default(),
            ghosts: GhostConfig::default(),
        }
    }
}
