//! The regressor contract with `models/tiny/tiny_smpl_regressor.onnx` (needs ORT_DYLIB_PATH).

#![cfg(feature = "onnx")]
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use smpl::regressor::SmplRegressor;
use splat_core::RgbImage;

fn tiny() -> SmplRegressor {
    let runtime = std::env::var_os("ORT_DYLIB_PATH")
        .expect("set ORT_DYLIB_PATH to libonnxruntime to run the ONNX tests");
    let model = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../models/tiny/tiny_smpl_regressor.onnx");
    SmplRegressor::load(&model, &PathBuf::from(runtime)).unwrap()
}

#[test]
#[ignore = "needs ORT_DYLIB_PATH (libonnxruntime)"]
fn a_crop_is_regressed_through_the_contract() {
    let r = tiny()
        .regress(&RgbImage::new(224, 224, [0.25, 0.5, 0.75]))
        .unwrap();
    assert_eq!(r.pose.body_pose.len(), 23);
    assert!((r.pose.body_pose[7].x - 0.07).abs() < 1e-6);
    // global_orient.x is the mean of the red channel: the crop reached the model as RGB.
    assert!((r.pose.global_orient.x - 0.25).abs() < 1e-6);
    assert_eq!(r.pose.betas.len(), 10);
    assert!((r.camera[0] - 0.9).abs() < 1e-6);
    let t = r.root_translation(500.0).unwrap();
    assert!((t.z - 2.0 * 500.0 / (224.0 * 0.9)).abs() < 1e-5);
}

#[test]
#[ignore = "needs ORT_DYLIB_PATH (libonnxruntime)"]
fn a_crop_of_the_wrong_size_is_an_error() {
    let e = tiny()
        .regress(&RgbImage::new(200, 224, [0.0; 3]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("224×224"), "{e}");
}
