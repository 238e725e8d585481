//! Range checks of a configuration, so that a bad value stops the run at load with the key,
//! the value and the allowed range, instead of panicking deep inside a stage or running to the
//! end with a meaningless result (a NaN weight, a negative learning rate, zero pyramid levels).

use crate::PipelineConfig;

/// Keys with a range narrower than "finite and ≥ 0" (inclusive bounds). Every other number
/// must be finite and ≥ 0: no option of the pipeline is meaningful below zero.
const RANGES: &[(&str, f64, f64)] = &[
    ("keyframe_every", 1.0, f64::MAX),
    // A frame at 30 Hz lasts 33 ms; a readout of a second is no camera's.
    ("rolling_shutter_readout_s", 0.0, 1.0),
    ("perception.detect_every", 1.0, f64::MAX),
    ("perception.retrack_fraction", 0.0, 1.0),
    ("perception.persons.min_score", 0.0, 1.0),
    ("perception.persons.low_score", 0.0, 1.0),
    ("perception.persons.centernet_min_score", 0.0, 1.0),
    ("perception.persons.centernet_overlap", 0.0, 1.0),
    // One backbone stride at least (`CenterNet::load` checks it is a multiple of 32).
    ("perception.persons.centernet_long_side", 32.0, 4096.0),
    ("perception.persons.min_area_fraction", 0.0, 1.0),
    ("perception.persons.masks.keypoint_score", 0.0, 1.0),
    ("perception.persons.masks.selfie_probability", 0.0, 1.0),
    ("perception.instances.min_iou", 0.0, 1.0),
    ("perception.geometric_check.min_model_alpha", 0.0, 1.0),
    ("perception.geometric_check.min_area_fraction", 0.0, 1.0),
    ("perception.geometric_check.surface_min_fraction", 0.0, 1.0),
    // Each level halves the image; beyond 6 a 640×480 frame is a few pixels.
    ("tracking.pyramid_levels", 1.0, 6.0),
    ("tracking.min_model_alpha", 0.0, 1.0),
    ("tracking.min_inlier_ratio", 0.0, 1.0),
    ("tracking.huber_intensity", f64::MIN_POSITIVE, f64::MAX),
    ("tracking.huber_depth_m", f64::MIN_POSITIVE, f64::MAX),
    ("tracking.flow.sigma_px", f64::MIN_POSITIVE, f64::MAX),
    ("tracking.flow.stride", 1.0, f64::MAX),
    (
        "tracking.flow.top_k",
        1.0,
        splat_core::render::MAX_TOP_K as f64,
    ),
    // σ = 0 fixes the foreground objects; a rotation beyond π means nothing.
    ("tracking.foreground_prior.sigma_m", 0.0, f64::MAX),
    (
        "tracking.foreground_prior.sigma_rad",
        0.0,
        std::f64::consts::PI,
    ),
    ("mapping.window", 1.0, 1e4),
    ("mapping.max_scale_m", f64::MIN_POSITIVE, f64::MAX),
    ("mapping.densify.stride", 1.0, f64::MAX),
    ("mapping.densify.new_observation_alpha", 0.0, 1.0),
    ("mapping.densify.prune_opacity", 0.0, 1.0),
    ("mapping.densify.prune_scale_m", f64::MIN_POSITIVE, f64::MAX),
    ("mapping.loop_closure.min_overlap", 0.0, 1.0),
    ("mapping.loop_closure.min_fit", 0.0, 1.0),
    // Counts of work per frame: far beyond any use, a value only makes the run never end.
    ("tracking.solver.max_iterations", 0.0, 1e4),
    ("mapping.iterations", 0.0, 1e4),
    ("mapping.align.alternations", 0.0, 100.0),
    ("mapping.align.icp_iterations", 0.0, 1e4),
    ("mapping.align.appearance_iterations", 0.0, 1e4),
    ("mapping.align.samples", 0.0, 1e7),
    ("mapping.loop_closure.graph_iterations", 0.0, 1e4),
    ("items.motion.min_confidence", 0.0, 1.0),
    ("items.motion.components.min_area_fraction", 0.0, 1.0),
    ("items.map.ransac.iterations", 1.0, 1e5),
    ("items.map.ransac.inlier_m", f64::MIN_POSITIVE, f64::MAX),
    ("items.map.icp.iterations", 0.0, 1e3),
    ("items.map.icp.max_depth_gap_m", f64::MIN_POSITIVE, f64::MAX),
    ("items.map.icp.huber_m", f64::MIN_POSITIVE, f64::MAX),
    ("items.map.icp.normal_radius_px", 1.0, 64.0),
    ("items.map.icp.min_constraint_ratio", 0.0, 1.0),
    ("items.map.icp.samples", 6.0, f64::MAX),
    ("items.map.min_matches", 3.0, f64::MAX),
    ("items.map.min_confidence", 0.0, 1.0),
    ("items.map.min_inlier_ratio", 0.0, 1.0),
    ("items.map.match_stride", 1.0, f64::MAX),
    ("items.map.mask_alpha", 0.0, 1.0),
    ("items.map.max_items", 0.0, 1e3),
    ("items.map.birth_frames", 1.0, 1e3),
    ("items.map.birth_straightness", 0.0, 1.0),
    ("items.map.max_speed_m_s", f64::MIN_POSITIVE, f64::MAX),
    ("humans.birth_orientations", 1.0, 64.0),
    ("humans.optimize_every", 1.0, f64::MAX),
    ("humans.per_edge", 1.0, 8.0),
    ("humans.max_humans", 0.0, 1e3),
    ("humans.fit_iterations", 0.0, 1e4),
    ("humans.birth_fit_iterations", 0.0, 1e4),
    ("humans.iterations", 0.0, 1e4),
    ("humans.init_iterations", 0.0, 1e4),
    ("humans.mlp.depth", 1.0, 64.0),
    ("humans.mlp.width", 1.0, 4096.0),
    ("humans.mlp.frequencies", 0.0, 16.0),
    ("recovery.min_depth_fraction", 0.0, 1.0),
    ("recovery.min_intensity_std", 0.0, 1.0),
];

/// Sections that embed another section's type, with the key prefix whose ranges they share.
const NESTED: &[(&str, &str)] = &[
    ("items.map.tracking.", "tracking."),
    ("items.map.mapping.", "mapping."),
];

/// The first value of `cfg` out of range, as a message naming key, value and range.
pub(crate) fn check(cfg: &PipelineConfig) -> Result<(), String> {
    let value = toml::Value::try_from(cfg).map_err(|e| e.to_string())?;
    let mut leaves = Vec::new();
    numbers(&value, String::new(), &mut leaves);
    for (key, v) in &leaves {
        if !(v.is_finite() && *v >= 0.0) {
            return Err(format!("`{key}` = {v}: must be a finite number ≥ 0"));
        }
    }
    for (key, v) in &leaves {
        // The items' own tracking and mapping options have the ranges of the main ones.
        let main = NESTED.iter().find_map(|(prefix, main)| {
            key.strip_prefix(prefix).map(|rest| format!("{main}{rest}"))
        });
        let Some((_, lo, hi)) = RANGES
            .iter()
            .find(|(k, _, _)| *k == key.as_str() || main.as_deref() == Some(*k))
        else {
            continue;
        };
        if !(*lo..=*hi).contains(v) {
            let range = match (*lo, *hi) {
                (lo, f64::MAX) if lo == f64::MIN_POSITIVE => "> 0".to_string(),
                (lo, f64::MAX) => format!("≥ {lo}"),
                (lo, hi) => format!("in [{lo}, {hi}]"),
            };
            return Err(format!("`{key}` = {v}: must be {range}"));
        }
    }
    Ok(())
}

/// Every number under `value`, with its dotted key.
fn numbers(value: &toml::Value, key: String, out: &mut Vec<(String, f64)>) {
    match value {
        toml::Value::Float(f) => out.push((key, *f)),
        toml::Value::Integer(i) => out.push((key, *i as f64)),
        toml::Value::Table(t) => {
            for (k, v) in t {
                let sub = if key.is_empty() {
                    k.clone()
                } else {
                    format!("{key}.{k}")
                };
                numbers(v, sub, out);
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_pass() {
        check(&PipelineConfig::default()).unwrap();
    }

    #[test]
    fn every_number_is_checked_for_nan_infinity_and_sign() {
        let defaults = toml::Value::try_from(PipelineConfig::default()).unwrap();
        let mut keys = Vec::new();
        numbers(&defaults, String::new(), &mut keys);
        assert!(keys.len() > 50, "{} numeric keys", keys.len());
        let mut floats = 0;
        for (key, _) in &keys {
            for bad in [f64::NAN, f64::INFINITY, -1.0] {
                let mut v = defaults.clone();
                let slot = key.split('.').fold(&mut v, |t, k| &mut t[k]);
                // Integers are unsigned in the config types: serde refuses negatives already.
                if !matches!(slot, toml::Value::Float(_)) {
                    continue;
                }
                *slot = toml::Value::Float(bad);
                floats += 1;
                let cfg: PipelineConfig = v.try_into().unwrap();
                let e = check(&cfg).unwrap_err();
                assert!(e.contains(key.as_str()), "{key} = {bad}: {e}");
            }
        }
        assert!(floats > 100, "{floats} cases");
    }

    #[test]
    fn ranges_name_the_key_the_value_and_the_range() {
        let mut cfg = PipelineConfig::default();
        cfg.tracking.pyramid_levels = 40;
        assert_eq!(
            check(&cfg).unwrap_err(),
            "`tracking.pyramid_levels` = 40: must be in [1, 6]"
        );
        let cfg = PipelineConfig {
            keyframe_every: 0,
            ..PipelineConfig::default()
        };
        assert_eq!(
            check(&cfg).unwrap_err(),
            "`keyframe_every` = 0: must be ≥ 1"
        );
        let mut cfg = PipelineConfig::default();
        cfg.tracking.huber_depth_m = 0.0;
        assert_eq!(
            check(&cfg).unwrap_err(),
            "`tracking.huber_depth_m` = 0: must be > 0"
        );
    }
}
