//! `.flo` files and the colour coding.

#![allow(clippy::unwrap_used)]

use flow::{FlowField, flo, viz};

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("pgslam-flow-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn flo_round_trips_bit_exactly() {
    let uv: Vec<[f32; 2]> = (0..12)
        .map(|i| [i as f32 * 0.25 - 1.0, -(i as f32) * 1e-3])
        .collect();
    let f = FlowField::from_uv(4, 3, uv).unwrap();
    let p = tmp("a.flo");
    flo::write_flo(&p, &f).unwrap();
    assert_eq!(std::fs::metadata(&p).unwrap().len(), 12 + 12 * 8);
    let g = flo::read_flo(&p).unwrap();
    assert_eq!(f, g);
}

#[test]
fn unknown_middlebury_values_get_confidence_zero() {
    let mut uv = vec![[0.5, 0.5]; 4];
    uv[2] = [1e10, 0.0];
    let p = tmp("unknown.flo");
    flo::write_flo(&p, &FlowField::from_uv(2, 2, uv).unwrap()).unwrap();
    let g = flo::read_flo(&p).unwrap();
    assert_eq!(g.confidences(), &[1.0, 1.0, 0.0, 1.0]);
}

#[test]
fn corrupt_flo_files_are_named_errors() {
    let p = tmp("bad.flo");
    let cases: [(&[u8], &str); 3] = [
        (b"PIEH", "header"),
        (&[0u8; 20], "tag"),
        (b"PIEH\x02\0\0\0\x02\0\0\0\0\0", "expected 44"),
    ];
    for (bytes, what) in cases {
        std::fs::write(&p, bytes).unwrap();
        let e = flo::read_flo(&p).unwrap_err().to_string();
        assert!(e.contains("bad.flo") && e.contains(what), "{e}");
    }
    let e = flo::read_flo(&tmp("missing.flo")).unwrap_err().to_string();
    assert!(e.contains("missing.flo"), "{e}");
}

#[test]
fn the_colour_wheel_follows_middlebury() {
    // Zero motion is white; at full magnitude, motion to the right (+u) is red, down (+v,
    // image rows) orange-yellow, left cyan-green, up blue-violet (Baker et al.'s wheel).
    assert_eq!(viz::color(0.0, 0.0, 1.0), [255, 255, 255]);
    assert_eq!(viz::color(1.0, 0.0, 1.0), [255, 0, 0]);
    let down = viz::color(0.0, 1.0, 1.0);
    assert!(down[0] == 255 && down[1] > 180 && down[2] == 0, "{down:?}");
    let left = viz::color(-1.0, 0.0, 1.0);
    assert!(left[0] == 0 && left[1] > 150 && left[2] > 150, "{left:?}");
    let up = viz::color(0.0, -1.0, 1.0);
    assert!(up[2] == 255 && up[1] == 0, "{up:?}");
    let f = FlowField::from_uv(2, 1, vec![[1.0, 0.0], [0.0, 0.0]]).unwrap();
    let png = tmp("viz.png");
    viz::write_png(&png, &f).unwrap();
    let img = image::open(&png).unwrap().to_rgb8();
    assert_eq!(img.get_pixel(1, 0).0, [255, 255, 255]);
}
