//! Seeded mutation fuzzing of every file parser a run meets: TUM lists and trajectories,
//! `camera.toml`, the pipeline config, PLY, NPZ, `.flo`, COLMAP text and 16-bit PNG depth.
//! Each starts from a valid file and reads `CASES` mutations of it (bytes flipped, cut,
//! inserted, repeated); any result but a panic is fine — an error or a value.

#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use datasets::{CameraModel, OpenOptions, Sequence, Trajectory};
use glam::{Quat, Vec3};
use pgslam::PipelineConfig;
use splat_core::{GaussianCloud, GaussianInit};

/// Mutations per parser (CI runs them all in a few seconds).
const CASES: usize = 400;

/// One mutation of `seed`: 1–4 edits, each a byte flip, a cut, an insertion of random or
/// structural bytes, or a repeated slice.
fn mutate(seed: &[u8], rng: &mut fastrand::Rng) -> Vec<u8> {
    const TOKENS: [&[u8]; 10] = [
        b"\n",
        b" ",
        b"#",
        b"-",
        b"nan",
        b"1e40",
        b"0",
        b"=",
        b"[",
        b"\xff\xff\xff\xff",
    ];
    let mut v = seed.to_vec();
    for _ in 0..rng.usize(1..=4) {
        let at = rng.usize(0..=v.len());
        match rng.u8(0..5) {
            0 if !v.is_empty() => {
                let i = rng.usize(0..v.len());
                v[i] ^= 1 << rng.u8(0..8);
            }
            1 => v.truncate(at),
            2 => {
                let t = TOKENS[rng.usize(0..TOKENS.len())];
                v.splice(at..at, t.iter().copied());
            }
            3 => {
                let bytes: Vec<u8> = (0..rng.usize(1..8)).map(|_| rng.u8(..)).collect();
                v.splice(at..at, bytes);
            }
            _ if at < v.len() => {
                let end = (at + rng.usize(1..32)).min(v.len());
                let slice = v[at..end].to_vec();
                v.splice(at..at, slice);
            }
            _ => {}
        }
    }
    v
}

/// Writes `CASES` mutations of `seed` to `file` and calls `parse` on each; returns how many
/// parsed (the rest were errors) and fails on the first panic.
fn fuzz(name: &str, seed: &[u8], file: &Path, parse: impl Fn(&Path) -> bool) -> usize {
    let mut rng = fastrand::Rng::with_seed(0x5eed ^ name.len() as u64);
    assert!(
        parse_seed(seed, file, &parse),
        "{name}: the seed itself must parse"
    );
    let mut parsed = 0;
    for case in 0..CASES {
        let input = mutate(seed, &mut rng);
        std::fs::write(file, &input).unwrap();
        match catch_unwind(AssertUnwindSafe(|| parse(file))) {
            Ok(ok) => parsed += usize::from(ok),
            Err(_) => panic!(
                "{name}: case {case} panicked on {:?}",
                String::from_utf8_lossy(&input)
            ),
        }
    }
    eprintln!("{name}: {CASES} mutations, {parsed} parsed, the rest refused, no panic");
    parsed
}

fn parse_seed(seed: &[u8], file: &Path, parse: &impl Fn(&Path) -> bool) -> bool {
    std::fs::write(file, seed).unwrap();
    parse(file)
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pgslam-fuzz-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn text_formats_survive_mutation() {
    let dir = scratch("text");
    let trajectory = b"# timestamp tx ty tz qx qy qz qw\n1.0 0 0 0 0 0 0 1\n1.1 0.1 0 0.2 0 0 0.7071068 0.7071068\n";
    fuzz("TUM trajectory", trajectory, &dir.join("gt.txt"), |p| {
        Trajectory::read_tum(p).is_ok()
    });
    let camera = b"fx = 500.0\nfy = 500.0\ncx = 319.5\ncy = 239.5\nwidth = 640\nheight = 480\ndepth_scale = 1000.0\ndistortion = [0.1, -0.2, 0.0, 0.0, 0.01]\n";
    fuzz("camera.toml", camera, &dir.join("camera.toml"), |p| {
        CameraModel::read(p).is_ok()
    });
    let config = PipelineConfig::default().to_toml();
    fuzz("config", config.as_bytes(), &dir.join("config.toml"), |p| {
        PipelineConfig::from_toml_file(p).is_ok()
    });
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sequence_lists_and_colmap_text_survive_mutation() {
    // TUM layout: rgb.txt, depth.txt and groundtruth.txt are read at open.
    let tum = scratch("tum").join("rgbd_dataset_freiburg1_fuzz");
    std::fs::create_dir_all(&tum).unwrap();
    let list = |dir: &str| -> String {
        (0..4).fold(format!("# {dir}\n"), |s, i| {
            s + &format!("{:.6} {dir}/{i}.png\n", 1.0 + f64::from(i) / 30.0)
        })
    };
    std::fs::write(tum.join("depth.txt"), list("depth")).unwrap();
    std::fs::write(tum.join("groundtruth.txt"), "1.0 0 0 0 0 0 0 1\n").unwrap();
    let open = |_: &Path| Sequence::open(&tum, &OpenOptions::default()).is_ok();
    fuzz(
        "rgb.txt",
        list("rgb").as_bytes(),
        &tum.join("rgb.txt"),
        open,
    );

    // NeuMan layout: COLMAP's cameras.txt and images.txt.
    let neuman = scratch("neuman").join("bike");
    std::fs::create_dir_all(neuman.join("sparse")).unwrap();
    let images = b"# COLMAP\n1 1 0 0 0 0 0 0 1 00000.png\n\n2 0.7071068 0 0.7071068 0 -1 0 0 1 00001.png\n\n";
    std::fs::write(neuman.join("sparse/images.txt"), images).unwrap();
    let cameras = b"# COLMAP\n1 PINHOLE 640 480 500 500 319.5 239.5\n";
    let open = |_: &Path| Sequence::open(&neuman, &OpenOptions::default()).is_ok();
    fuzz(
        "cameras.txt",
        cameras,
        &neuman.join("sparse/cameras.txt"),
        open,
    );
    std::fs::write(neuman.join("sparse/cameras.txt"), cameras).unwrap();
    fuzz(
        "images.txt",
        images,
        &neuman.join("sparse/images.txt"),
        open,
    );
    std::fs::remove_dir_all(tum.parent().unwrap()).unwrap();
    std::fs::remove_dir_all(neuman.parent().unwrap()).unwrap();
}

#[test]
fn binary_formats_survive_mutation() {
    let dir = scratch("binary");
    // PLY (3DGS layout).
    let mut cloud = GaussianCloud::new();
    for i in 0..3 {
        cloud.push(GaussianInit {
            mean: Vec3::new(i as f32, 0.5, 2.0),
            scale: Vec3::splat(0.05),
            rotation: Quat::IDENTITY,
            opacity: 0.8,
            color: Vec3::new(0.2, 0.4, 0.6),
        });
    }
    let ply = dir.join("map.ply");
    splat_core::ply::write_ply(&ply, &cloud, splat_core::ply::PlyLayout::Standard).unwrap();
    fuzz("PLY", &std::fs::read(&ply).unwrap(), &ply, |p| {
        splat_core::ply::read_ply(p).is_ok()
    });
    // NPZ (the body-model format).
    let npz = dir.join("model.npz");
    let arrays = BTreeMap::from([
        (
            "v_template".to_string(),
            smpl::npy::Array::new(vec![2, 3], vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]).unwrap(),
        ),
        (
            "f".to_string(),
            smpl::npy::Array::new(vec![1, 3], vec![0.0, 1.0, 1.0]).unwrap(),
        ),
    ]);
    smpl::npy::write_npz(&npz, &arrays, &["f"]).unwrap();
    fuzz("NPZ", &std::fs::read(&npz).unwrap(), &npz, |p| {
        smpl::npy::read_npz(p).is_ok()
    });
    // Middlebury .flo.
    let flo = dir.join("flow.flo");
    let field =
        flow::FlowField::from_uv(4, 3, (0..12).map(|i| [i as f32, -0.5]).collect()).unwrap();
    flow::flo::write_flo(&flo, &field).unwrap();
    fuzz(".flo", &std::fs::read(&flo).unwrap(), &flo, |p| {
        flow::flo::read_flo(p).is_ok()
    });
    // 16-bit PNG depth.
    let png = dir.join("depth.png");
    image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(8, 6, |x, y| {
        image::Luma([(1000 + 37 * x + 101 * y) as u16])
    })
    .save(&png)
    .unwrap();
    fuzz("PNG depth", &std::fs::read(&png).unwrap(), &png, |p| {
        datasets::read_depth(p, 5000.0).is_ok()
    });
    std::fs::remove_dir_all(&dir).unwrap();
}
