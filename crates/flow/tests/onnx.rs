//! The ONNX contract, exercised with the tiny models of `models/make_tiny_flow_onnx.py`
//! (u = (R1 − R2)/255 + 1.5, v = −2). Needs ONNX Runtime: `ORT_DYLIB_PATH` = absolute path of
//! libonnxruntime (e.g. from `pip download --no-deps onnxruntime==1.31.1`); `.ci/run` sets it.

#![cfg(feature = "onnx")]
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use flow::OpticalFlow;
use flow::raft::OnnxFlow;
use splat_core::RgbImage;

fn model(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../models/tiny")
        .join(name)
}

fn load(name: &str) -> flow::Result<OnnxFlow> {
    assert!(
        std::env::var_os("ORT_DYLIB_PATH").is_some(),
        "set ORT_DYLIB_PATH to libonnxruntime to run the ONNX tests"
    );
    OnnxFlow::load_with_env_runtime(&model(name))
}

#[test]
#[ignore = "needs ORT_DYLIB_PATH (libonnxruntime)"]
fn inputs_reach_the_model_in_order_and_scale_and_the_output_is_cropped() {
    let net = load("tiny_flow.onnx").unwrap();
    // 37 × 21 is padded to 40 × 24 and cropped back.
    let (w, h) = (37u32, 21u32);
    let a = RgbImage::from_vec(
        w,
        h,
        (0..w * h)
            .map(|i| [0.6, (i % 7) as f32 / 7.0, 0.1])
            .collect(),
    )
    .unwrap();
    let b = RgbImage::new(w, h, [0.2, 0.9, 0.3]);
    let f = net.flow(&a, &b).unwrap();
    assert_eq!((f.width(), f.height()), (w, h));
    let u = (0.6 * 255.0 - 0.2 * 255.0) / 255.0 + 1.5;
    for [fu, fv] in f.uv() {
        assert!(
            (fu - u).abs() < 1e-4 && (fv + 2.0).abs() < 1e-6,
            "({fu}, {fv})"
        );
    }
    assert!(f.confidences().iter().all(|c| *c == 1.0));
}

#[test]
#[ignore = "needs ORT_DYLIB_PATH (libonnxruntime)"]
fn a_model_breaking_the_contract_is_refused_by_name() {
    let err = load("bad_flow.onnx").err().unwrap().to_string();
    assert!(
        err.contains("bad_flow.onnx") && err.contains("contract"),
        "{err}"
    );
    let missing = load("no_such_model.onnx").err().unwrap().to_string();
    assert!(missing.contains("no_such_model.onnx"), "{missing}");
}

#[test]
#[ignore = "needs ORT_DYLIB_PATH (libonnxruntime)"]
fn mismatched_image_sizes_are_errors() {
    let net = load("tiny_flow.onnx").unwrap();
    let err = net
        .flow(
            &RgbImage::new(16, 8, [0.0; 3]),
            &RgbImage::new(8, 16, [0.0; 3]),
        )
        .unwrap_err();
    assert!(err.to_string().contains("images"), "{err}");
}
