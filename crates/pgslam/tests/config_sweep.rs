//! Generated configurations: every numeric key of the configuration set in turn to zero, one,
//! a negative, NaN, infinity, a tiny and a huge value. Each is either refused at load with an
//! error or runs a few frames; none may panic.

#![allow(clippy::unwrap_used)]

use std::panic::{AssertUnwindSafe, catch_unwind};

use datasets::FrameSource;
use pgslam::{Pipeline, PipelineConfig};
use synthetic::DemoRoom;

/// `(dotted key, is float)` of every number in the configuration.
fn numeric_keys(v: &toml::Value, prefix: &str, out: &mut Vec<(String, bool)>) {
    if let toml::Value::Table(t) = v {
        for (k, v) in t {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Float(_) => out.push((key, true)),
                toml::Value::Integer(_) => out.push((key, false)),
                toml::Value::Table(_) => numeric_keys(v, &key, out),
                _ => {}
            }
        }
    }
}

#[test]
fn no_generated_config_panics() {
    let mut base = toml::Value::try_from(PipelineConfig::default()).unwrap();
    // The detector needs ONNX Runtime; the sweep is about the numbers.
    base["perception"]["network"] = toml::Value::Boolean(false);
    let mut keys = Vec::new();
    numeric_keys(&base, "", &mut keys);
    assert!(keys.len() > 60, "{} numeric keys", keys.len());
    let demo = DemoRoom::new(3);
    let frames: Vec<_> = (0..demo.len()).map(|i| demo.frame(i).unwrap()).collect();
    let dir = std::env::temp_dir().join(format!("pgslam-sweep-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("config.toml");
    let (mut refused, mut ran, mut run_errors) = (0, 0, 0);
    let mut panics = Vec::new();
    for (key, float) in &keys {
        let values: Vec<toml::Value> = if *float {
            [0.0, 1.0, -1.0, f64::NAN, f64::INFINITY, 1e-12, 1e9]
                .into_iter()
                .map(toml::Value::Float)
                .collect()
        } else {
            [0, 1, -1, 2, 1_000_000_000]
                .into_iter()
                .map(toml::Value::Integer)
                .collect()
        };
        for value in values {
            let mut v = base.clone();
            let slot = key.split('.').fold(&mut v, |t, k| &mut t[k]);
            *slot = value.clone();
            std::fs::write(&path, toml::to_string(&v).unwrap()).unwrap();
            let outcome = catch_unwind(AssertUnwindSafe(|| {
                let Ok(cfg) = PipelineConfig::from_toml_file(&path) else {
                    return None;
                };
                let Ok(mut p) = Pipeline::new(cfg) else {
                    return None;
                };
                Some(frames.iter().all(|f| p.process(f.clone()).is_ok()))
            }));
            match outcome {
                Ok(None) => refused += 1,
                Ok(Some(true)) => ran += 1,
                Ok(Some(false)) => run_errors += 1,
                Err(_) => panics.push(format!("{key} = {value}")),
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
    eprintln!("{refused} refused, {ran} ran, {run_errors} ran into an error");
    assert!(panics.is_empty(), "panicked: {panics:?}");
    assert!(refused > 150 && ran > 100, "{refused} refused, {ran} ran");
}
