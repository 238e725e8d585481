//! Options of the human maps (TOML `[humans]`).

use splat_core::loss::AppearanceWeights;
use splat_core::optim::GroupRates;

use super::mlp::MlpConfig;

/// Human-map options (TOML `[humans]`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct HumanConfig {
    /// Map the people that the person detector or the precomputed masks find. Off by
    /// default: it costs about 0.05–0.1 s per person and frame on 2 cores
    /// (docs/humans.md), and on the Bonn `crowd` slice stage 2 with the humans does not
    /// track the camera better than the people masked out (docs/tracking.md, "Ablations").
    pub enabled: bool,
    /// A person instance of fewer pixels with depth begins no human and updates none.
    pub min_pixels: usize,
    /// A person whose mask touches the image's left or right edge begins no human: a body
    /// fitted to part of itself is placed far off (measured 30 cm on the synthetic walker
    /// entering the view); it begins once in view. Updates take cut persons.
    pub birth_in_view: bool,
    /// Depth points of a person further than this from the median of the instance's depth are
    /// dropped before fitting (m): the masks' edges bleed onto what is behind.
    pub depth_band_m: f32,
    /// Cloud points the body fit uses (evenly strided).
    pub fit_points: usize,
    /// Levenberg–Marquardt iterations of a birth fit, per orientation hypothesis.
    pub birth_fit_iterations: usize,
    /// Orientations about the vertical a birth fit starts from (evenly spaced); of the fits
    /// that leave the pelvis behind the visible points, the one that fits the depth best is
    /// kept. Depth alone hardly tells a body's front from its back.
    pub birth_orientations: usize,
    /// Estimate the shape β at birth (OpenBody: height and girth). Off by default: from one
    /// side's depth the girth trades against the pose (on the synthetic walker it grew by
    /// 60–90 % with the fit no better).
    pub fit_shape: bool,
    /// Levenberg–Marquardt iterations of each later frame's fit.
    pub fit_iterations: usize,
    /// Weight of ‖Θ − Θ_previous‖² in the later fits.
    pub temporal: f64,
    /// Weight of the pose prior ‖Θ‖².
    pub pose_prior: f64,
    /// Gaussians per face along each edge (1: one per face).
    pub per_edge: usize,
    /// Iterations of the first frame's optimisation (eq. 4).
    pub init_iterations: usize,
    /// Iterations of the two-view update (eq. 8), alternating views t+1 and t (3: t+1, t,
    /// t+1). Against 6, 3 gave as good human trajectories and held-out PSNR on the synthetic
    /// people at about two thirds of the human stage's time (docs/humans.md).
    pub iterations: usize,
    /// Appearance is optimised on every `optimize_every`-th frame of a human; the others are
    /// only fitted (1: every frame). Larger values leave frames out for a held-out PSNR.
    pub optimize_every: usize,
    /// λ_P, λ_D of eq. 4 and 8.
    pub weights: AppearanceWeights,
    /// Rates of the shared attributes (colour, opacity, scale); centres and rotations are the
    /// body's and the network's.
    pub rates: GroupRates,
    /// Optimise the root rotation and translation photometrically too (the footnote of
    /// §IV-A2; the paper does).
    pub optimize_root: bool,
    /// Adam rate of the root translation (m per step) …
    pub root_translation_rate: f64,
    /// … and of its rotation (rad per step).
    pub root_rotation_rate: f64,
    /// Weight of the human scale regulariser ½·w·(s̄_t − ŝ)², s in mm (0: off).
    pub scale_weight: f64,
    /// The deformation network (`[humans.mlp]`).
    pub mlp: MlpConfig,
    /// A person missed this many frames in a row is lost: its map is kept, no longer updated.
    pub lost_after: usize,
    /// At most this many humans are mapped at once.
    pub max_humans: usize,
    /// Weight of the silhouette term beside L_P + L_D in eq. 4 and eq. 8: w · the mean of
    /// (α − m)² over the person's window, α the human's rendered alpha and m its mask (0: off).
    /// L_P and L_D see only the mask's pixels, so without it nothing stops the Gaussians from
    /// spreading past the person, where stage 2 then compares the background with a rendered
    /// person (docs/humans.md).
    pub silhouette_weight: f64,
}

impl Default for HumanConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            min_pixels: 400,
            birth_in_view: true,
            depth_band_m: 0.6,
            fit_points: 500,
            birth_fit_iterations: 25,
            birth_orientations: 4,
            fit_shape: false,
            fit_iterations: 10,
            temporal: 1e-2,
            pose_prior: 1e-3,
            per_edge: 1,
            init_iterations: 20,
            iterations: 3,
            optimize_every: 1,
            weights: AppearanceWeights::default(),
            rates: GroupRates {
                // Frozen: the body places them. A rate of 0 rather than `None`, which a TOML
                // file cannot state.
                means: Some(0.0),
                rotations: Some(0.0),
                ..GroupRates::default()
            },
            optimize_root: true,
            root_translation_rate: 5e-4,
            root_rotation_rate: 2e-3,
            scale_weight: 1.0,
            mlp: MlpConfig::default(),
            lost_after: 10,
            max_humans: 6,
            silhouette_weight: 5.0,
        }
    }
}
