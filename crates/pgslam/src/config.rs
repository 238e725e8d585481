//! The one configuration of a run, with the paper's defaults; TOML files override fields.

use std::path::Path;

use mapping_bg::MappingConfig;
use perception::{GeometricConfig, InstanceTrackerConfig, PersonConfig};
use tracking::TrackingConfig;

use crate::{Backend, Error, RecoveryConfig, Result};

/// Processing resolution.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Resolution {
    /// The sensor's resolution.
    Full,
    /// Half in each dimension (4× fewer pixels): the CPU default.
    Half,
}

impl std::str::FromStr for Resolution {
    type Err = String;

    /// `full` or `half`, as in config files.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "full" => Ok(Self::Full),
            "half" => Ok(Self::Half),
            other => Err(format!("unknown resolution '{other}' (full or half)")),
        }
    }
}

/// Where the dynamic masks of a frame come from (TOML section `[perception]`). Dynamic pixels
/// are kept out of stage-1 tracking and out of the background map.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerceptionConfig {
    /// The person detector (`perception::PersonDetector`: MoveNet MultiPose boxes, masks from
    /// depth and selfie segmentation inside them), run on every frame before stage 1. Needs
    /// ONNX Runtime (`cargo xtask setup`); without it the run stops with an error.
    pub network: bool,
    /// Its thresholds (`[perception.persons]`).
    pub persons: PersonConfig,
    /// How detections keep their ids over time (`[perception.instances]`).
    pub instances: InstanceTrackerConfig,
    /// The detector runs on every `detect_every`-th frame; the frames between reuse its last
    /// masks, grown by the margin. 1 = every frame.
    pub detect_every: usize,
    /// The network-free check: what disagrees with the rendered background after stage 1
    /// (`perception::geometric`).
    pub geometric: bool,
    /// Its thresholds (`[perception.geometric_check]`).
    pub geometric_check: GeometricConfig,
    /// Margin (pixels at the processing resolution) added around precomputed masks, as the
    /// geometric check adds its own: edges of people are where depth and colour are worst.
    pub precomputed_margin_px: u32,
    /// Stage 1 runs again with the new mask when it marks more than this fraction of the frame
    /// that the previous frame's mask (which the first pass used) did not.
    pub retrack_fraction: f32,
}

impl Default for PerceptionConfig {
    fn default() -> Self {
        Self {
            network: true,
            persons: PersonConfig {
                // BlazePose's landmarks feed the body model (§IV-A), which the pipeline does not
                // build yet: they would cost ~15 ms per person for nothing.
                landmarks: false,
                ..PersonConfig::default()
            },
            instances: InstanceTrackerConfig::default(),
            detect_every: 1,
            geometric: true,
            geometric_check: GeometricConfig::default(),
            precomputed_margin_px: 6,
            retrack_fraction: 0.01,
        }
    }
}

/// Everything a run is configured by. Unknown keys in a TOML file are errors.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PipelineConfig {
    /// Rendering backend: `"cpu"` or `"wgpu"`.
    pub backend: Backend,
    /// Tracking and mapping resolution.
    pub resolution: Resolution,
    /// Time from the sensor's first image row to its last, seconds, for a rolling-shutter
    /// camera: each frame is rectified to its middle row's orientation by the motion model's
    /// rotation rate before it is tracked and mapped (`tracking::rectify_rolling_shutter`).
    /// 0 (the default): a global shutter, frames used as they are. The value is the
    /// sensor's, which no dataset here states; docs/tracking.md gives what fr1_rpy measured
    /// for a range of values.
    pub rolling_shutter_readout_s: f64,
    /// Every `keyframe_every`-th tracked frame becomes a keyframe of the local map.
    pub keyframe_every: usize,
    /// After this many consecutive tracking failures a new local map is started from the
    /// current frame at the predicted pose, so tracking can resume (0 = never).
    pub recover_after: usize,
    /// Dynamic masks.
    pub perception: PerceptionConfig,
    /// Camera localisation.
    pub tracking: TrackingConfig,
    /// Background mapping.
    pub mapping: MappingConfig,
    /// Sensor blackouts and relocalisation.
    pub recovery: RecoveryConfig,
    /// Rigid items: found by motion segmentation, mapped and moved (`[items]`, §IV-B).
    pub items: ItemsConfig,
    /// Humans: each person instance mapped on a fitted body (`[humans]`, §IV-A).
    pub humans: mapping_fg::HumanConfig,
    /// The observed optical flow (`[flow]`).
    pub flow: FlowConfig,
}

/// The observed optical flow between consecutive tracked frames (TOML section `[flow]`): DIS
/// both ways with the forward–backward check, computed once per frame when the items or the
/// flow constraint need it, and not at all otherwise. `pgslam run --flow DIR` replaces it.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlowConfig {
    /// DIS preset, by OpenCV's names: `"ultrafast"`, `"fast"`, `"medium"` or `"accurate"`.
    /// `medium` stops its search at half the processing resolution; `accurate` goes down to
    /// the processing resolution itself, at about four times the time (docs/flow.md).
    pub preset: flow::Preset,
}

impl Default for FlowConfig {
    fn default() -> Self {
        Self {
            preset: flow::Preset::Medium,
        }
    }
}

/// Rigid items (TOML section `[items]`, §IV-B): moving pixels are found by motion
/// segmentation (observed flow against the flow the stage-1 pose induces), grouped into
/// instances, and each item gets its own Gaussians and `world_from_item` trajectory. Item
/// pixels are dynamic: out of stage 1 and the background map, also when the item stops.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ItemsConfig {
    /// Map rigid items. Off by default: on the real Bonn `crowd` slice the motion test still
    /// takes parts of the background for items (docs/items.md), and it costs two DIS flows
    /// (forward and backward) and each item's map work per frame.
    pub enabled: bool,
    /// The motion test (`[items.motion]`).
    pub motion: perception::motion::MotionConfig,
    /// The items' maps and motion estimates (`[items.map]`).
    pub map: mapping_fg::ItemConfig,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self {
            backend: Backend::Cpu,
            resolution: Resolution::Half,
            rolling_shutter_readout_s: 0.0,
            keyframe_every: 5,
            recover_after: 5,
            perception: PerceptionConfig::default(),
            tracking: TrackingConfig::default(),
            mapping: MappingConfig::default(),
            recovery: RecoveryConfig::default(),
            items: ItemsConfig::default(),
            humans: mapping_fg::HumanConfig::default(),
            flow: FlowConfig::default(),
        }
    }
}

impl PipelineConfig {
    /// Reads a TOML file over the defaults.
    ///
    /// # Errors
    /// [`Error::Config`] naming the file when it cannot be read, is not TOML, or has unknown
    /// keys or values out of range ([`PipelineConfig::validate`]).
    pub fn from_toml_file(path: &Path) -> Result<Self> {
        let bad = |reason: String| Error::Config {
            path: path.to_path_buf(),
            reason,
        };
        let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
        // Parsed as it stands first, for errors that give their line and column (unknown keys,
        // wrong types).
        let _: Self = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
        // Then laid over the pipeline's defaults key by key: deserialised alone, a section the
        // file names would start from the defaults of the section's own type, which are not
        // always the pipeline's (`[perception.persons]` would switch BlazePose's landmarks on,
        // `[mapping.rates]` would change the rates it does not name).
        let file: toml::Table = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
        let mut merged = toml::Table::try_from(Self::default()).expect("the defaults serialise");
        overlay(&mut merged, file);
        let cfg: Self = toml::Value::Table(merged)
            .try_into()
            .map_err(|e: toml::de::Error| bad(e.to_string()))?;
        crate::config_check::check(&cfg).map_err(bad)?;
        Ok(cfg)
    }

    /// Checks every numeric option: finite, ≥ 0, and within its key's range.
    ///
    /// # Errors
    /// [`Error::ConfigValue`] naming the key, the value and the allowed range.
    pub fn validate(&self) -> Result<()> {
        crate::config_check::check(self).map_err(Error::ConfigValue)
    }

    /// The resolved configuration as TOML (written next to the results).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("the config serialises")
    }
}

/// `over`'s keys set in `base`, tables merged key by key, every other value replaced.
fn overlay(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(inner)), toml::Value::Table(value)) => overlay(inner, value),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every leaf of `t` as its path of keys and value.
    fn leaves(t: &toml::Table, path: &mut Vec<String>, out: &mut Vec<(Vec<String>, toml::Value)>) {
        for (k, v) in t {
            path.push(k.clone());
            match v {
                toml::Value::Table(inner) => leaves(inner, path, out),
                _ => out.push((path.clone(), v.clone())),
            }
            path.pop();
        }
    }

    /// `text` read as a config file, from a folder of its own.
    fn load(text: &str) -> PipelineConfig {
        static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("pgslam-cfg-{}-{n}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("config.toml");
        std::fs::write(&file, text).unwrap();
        let cfg = PipelineConfig::from_toml_file(&file).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        cfg
    }

    /// A file holding one key, at `path`, with `value`.
    fn one_key_file(path: &[String], value: toml::Value) -> String {
        let mut v = value;
        for k in path.iter().rev() {
            let mut t = toml::Table::new();
            t.insert(k.clone(), v);
            v = toml::Value::Table(t);
        }
        toml::to_string(&v).unwrap()
    }

    #[test]
    fn a_file_setting_one_key_leaves_every_other_at_the_pipelines_default() {
        // A section in a file must not reset its other keys to the defaults of the section's
        // own type where the pipeline's differ (e.g. `[perception.persons] landmarks`).
        let default = PipelineConfig::default();
        let table = toml::Table::try_from(default).unwrap();
        let mut all = Vec::new();
        leaves(&table, &mut Vec::new(), &mut all);
        assert!(all.len() > 100, "{} keys", all.len());
        let changed: Vec<String> = all
            .into_iter()
            .filter(|(path, value)| load(&one_key_file(path, value.clone())) != default)
            .map(|(path, _)| path.join("."))
            .collect();
        assert!(
            changed.is_empty(),
            "setting these to their defaults changed others: {changed:?}"
        );
    }

    #[test]
    fn a_sections_named_key_is_set_and_its_others_keep_the_pipelines_defaults() {
        let got = load("[perception.persons]\ncenternet_min_score = 0.5\n");
        let want = PipelineConfig::default();
        assert_eq!(got.perception.persons.centernet_min_score, 0.5);
        assert!(
            !got.perception.persons.landmarks,
            "the pipeline's default, not the section's"
        );
        assert_eq!(
            got.perception.persons.min_score,
            want.perception.persons.min_score
        );
        assert_eq!(got.tracking, want.tracking);
    }

    #[test]
    fn the_flow_preset_is_read_by_its_opencv_name_and_an_unknown_one_is_named() {
        assert_eq!(PipelineConfig::default().flow.preset, flow::Preset::Medium);
        for (name, preset) in [
            ("ultrafast", flow::Preset::UltraFast),
            ("accurate", flow::Preset::Accurate),
        ] {
            let got = load(&format!("[flow]\npreset = \"{name}\"\n"));
            assert_eq!(got.flow.preset, preset);
            assert!(got.to_toml().contains(&format!("preset = \"{name}\"")));
        }
        let dir = std::env::temp_dir().join(format!("pgslam-cfg-preset-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("config.toml");
        std::fs::write(&file, "[flow]\npreset = \"slow\"\n").unwrap();
        let err = PipelineConfig::from_toml_file(&file)
            .unwrap_err()
            .to_string();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(err.contains("config.toml") && err.contains("slow"), "{err}");
        assert!(
            err.contains("accurate"),
            "the valid names are listed: {err}"
        );
    }
}
