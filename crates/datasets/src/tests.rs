use std::path::{Path, PathBuf};

use super::*;

/// A tiny TUM-layout folder with `n` frames of 8×6 pixels.
fn make_folder(name: &str, n: usize) -> PathBuf {
    let dir = std::env::temp_dir()
        .join(format!("pgslam-ds-{}-{name}", std::process::id()))
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("rgb")).unwrap();
    std::fs::create_dir_all(dir.join("depth")).unwrap();
    let mut rgb_txt = String::from("# color images\n");
    let mut depth_txt = String::from("# depth maps\n");
    for i in 0..n {
        let t = 10.0 + i as f64 / 30.0;
        let rgb = image::RgbImage::from_fn(8, 6, |x, y| {
            image::Rgb([(x * 30) as u8, (y * 40) as u8, i as u8])
        });
        rgb.save(dir.join(format!("rgb/{i}.png"))).unwrap();
        let depth = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(8, 6, |x, _| {
            image::Luma([(x * 1000) as u16])
        });
        depth.save(dir.join(format!("depth/{i}.png"))).unwrap();
        rgb_txt += &format!("{t:.6} rgb/{i}.png\n");
        depth_txt += &format!("{:.6} depth/{i}.png\n", t + 0.004);
    }
    std::fs::write(dir.join("rgb.txt"), rgb_txt).unwrap();
    std::fs::write(dir.join("depth.txt"), depth_txt).unwrap();
    std::fs::write(
        dir.join("camera.toml"),
        "fx = 10.0\nfy = 10.0\ncx = 3.5\ncy = 2.5\nwidth = 8\nheight = 6\ndepth_scale = 1000.0\n",
    )
    .unwrap();
    dir
}

fn err(root: &Path) -> String {
    match Sequence::open(root, &OpenOptions::default())
        .and_then(|s| s.frames().collect::<Result<Vec<_>>>())
    {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_folder_with_a_camera_file_streams_frames() {
    let dir = make_folder("mine", 3);
    let seq = Sequence::open(&dir, &OpenOptions::default()).unwrap();
    assert_eq!(seq.kind, DatasetKind::Folder);
    assert_eq!(seq.len(), 3);
    let f = seq.frame(2).unwrap();
    assert!((f.timestamp_s - (10.0 + 2.0 / 30.0)).abs() < 1e-6);
    assert_eq!(*f.depth.get(3, 0), 3.0); // 3000 units at 1000 per metre
    assert!((f.rgb.get(1, 1)[0] - 30.0 / 255.0).abs() < 1e-6);
}

#[test]
fn a_camera_files_depth_distortion_and_vignetting_correct_each_raw_image() {
    let dir = make_folder("bowl", 1);
    let camera = std::fs::read_to_string(dir.join("camera.toml")).unwrap();
    std::fs::write(
        dir.join("camera.toml"),
        format!(
            "{camera}distortion = [0.0, 0.0, 0.0, 0.0, 0.0]\ndepth_distortion = [0.1, -0.2]\nvignetting = [-1.0, 0.0]\n"
        ),
    )
    .unwrap();
    for undistort in [false, true] {
        let opts = OpenOptions {
            undistort,
            ..OpenOptions::default()
        };
        let f = Sequence::open(&dir, &opts).unwrap().frame(0).unwrap();
        // Pixel (7, 5): x = 0.35, y = 0.25 (fx = fy = 10, cx = 3.5, cy = 2.5), so r² = 0.185.
        // Depth: factor 1 + 0.1·0.185 − 0.2·0.185² = 1.0116545 on the stored 7000 units = 7 m.
        assert!(
            (f.depth.get(7, 5) - 7.0 * 1.011_654_5).abs() < 1e-5,
            "{}",
            f.depth.get(7, 5)
        );
        // Pixel (3, 2) lies 0.05 from the centre in x and y: r² = 0.005, factor 1.000495.
        assert!(
            (f.depth.get(3, 2) - 3.0 * 1.000_495).abs() < 1e-6,
            "{}",
            f.depth.get(3, 2)
        );
        assert_eq!(*f.depth.get(0, 0), 0.0, "no depth stays no depth");
        // Colour at (6, 4), r² = 0.25² + 0.15² = 0.085, is (180, 160, 0) / 255 divided by
        // V = 1 − 0.085.
        let c = f.rgb.get(6, 4);
        assert!((c[0] - 180.0 / 255.0 / 0.915).abs() < 1e-5, "{c:?}");
        assert!((c[1] - 160.0 / 255.0 / 0.915).abs() < 1e-5, "{c:?}");
        assert_eq!(c[2], 0.0);
    }
}

#[test]
fn bad_inputs_are_errors_naming_the_file() {
    let dir = make_folder("corrupt", 2);
    std::fs::write(dir.join("rgb/1.png"), b"not a png").unwrap();
    let e = err(&dir);
    assert!(e.contains("1.png") && e.contains("decode"), "{e}");

    let dir = make_folder("missing", 2);
    std::fs::remove_file(dir.join("depth/0.png")).unwrap();
    let e = err(&dir);
    assert!(e.contains("0.png"), "{e}");

    let dir = make_folder("eightbit", 1);
    image::GrayImage::new(8, 6)
        .save(dir.join("depth/0.png"))
        .unwrap();
    let e = err(&dir);
    assert!(e.contains("16-bit"), "{e}");

    let dir = make_folder("size", 1);
    image::RgbImage::new(9, 6)
        .save(dir.join("rgb/0.png"))
        .unwrap();
    let e = err(&dir);
    assert!(e.contains("9×6") && e.contains("8×6"), "{e}");

    let dir = make_folder("timestamps", 2);
    std::fs::write(dir.join("depth.txt"), "99.0 depth/0.png\n").unwrap();
    let e = err(&dir);
    assert!(
        e.contains("depth.txt") && e.contains("no depth timestamp"),
        "{e}"
    );

    let dir = make_folder("intrinsics", 1);
    std::fs::write(
        dir.join("camera.toml"),
        "fx = 0.0\nfy = 1.0\ncx = 0.0\ncy = 0.0\nwidth = 8\nheight = 6\ndepth_scale = 1.0\n",
    )
    .unwrap();
    let e = err(&dir);
    assert!(e.contains("camera.toml") && e.contains("focal"), "{e}");

    let dir = make_folder("nameless", 1);
    std::fs::remove_file(dir.join("camera.toml")).unwrap();
    let e = err(&dir);
    assert!(
        e.contains("camera.toml") && e.contains("--camera") && !e.contains(":0:"),
        "{e}"
    );

    assert!(err(Path::new("/nonexistent/seq")).contains("not found"));
    let e = err(&dir.join("rgb.txt"));
    assert!(e.contains("rgb.txt") && e.contains("is a file"), "{e}");
}

#[test]
#[ignore = "needs PGSLAM_DATA"]
fn reads_the_real_tum_frames() {
    let root = PathBuf::from(std::env::var("PGSLAM_DATA").expect("PGSLAM_DATA"))
        .join("tum/rgbd_dataset_freiburg1_rpy_head240");
    let seq = Sequence::open(&root, &OpenOptions::default()).unwrap();
    assert_eq!(seq.kind, DatasetKind::Tum);
    assert!((f64::from(seq.camera.intrinsics.fx) - 517.306408).abs() < 1e-4);
    assert!(seq.len() >= 230, "{} frames", seq.len());
    let gt = seq.groundtruth.as_ref().unwrap();
    assert!(gt.len() > 700);
    let f = seq.frame(0).unwrap();
    let valid: Vec<f32> = f
        .depth
        .as_slice()
        .iter()
        .copied()
        .filter(|&d| d > 0.0)
        .collect();
    assert!(valid.len() > 100_000);
    let mean = valid.iter().sum::<f32>() / valid.len() as f32;
    assert!((0.5..5.0).contains(&mean), "mean depth {mean} m");
    let undist = Sequence::open(
        &root,
        &OpenOptions {
            undistort: true,
            ..OpenOptions::default()
        },
    )
    .unwrap();
    let g = undist.frame(0).unwrap();
    assert_ne!(g.rgb, f.rgb);
    // The principal point barely moves under fr1's distortion.
    let c = (318, 255);
    let d = (f.rgb.get(c.0, c.1)[0] - g.rgb.get(c.0, c.1)[0]).abs();
    assert!(d < 0.1, "{d}");
}

#[test]
fn a_neuman_folder_gives_colmap_poses_and_depth() {
    let dir = std::env::temp_dir()
        .join(format!("pgslam-neuman-{}", std::process::id()))
        .join("bike");
    let _ = std::fs::remove_dir_all(&dir);
    for sub in ["sparse", "images", "depth_maps", "segmentations"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
    }
    std::fs::write(
        dir.join("sparse/cameras.txt"),
        "1 PINHOLE 8 6 10 10 3.5 2.5\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("sparse/images.txt"),
        "1 1 0 0 0 0 0 0 1 00000.png\n\n2 1 0 0 0 -1 0 0 1 00001.png\n\n",
    )
    .unwrap();
    for i in 0..2 {
        image::RgbImage::new(8, 6)
            .save(dir.join(format!("images/0000{i}.png")))
            .unwrap();
        let mut bin = b"8&6&1&".to_vec();
        for _ in 0..48 {
            bin.extend_from_slice(&2.5f32.to_le_bytes());
        }
        std::fs::write(
            dir.join(format!("depth_maps/0000{i}.png.geometric.bin")),
            bin,
        )
        .unwrap();
    }
    image::GrayImage::new(8, 6)
        .save(dir.join("segmentations/00001.png"))
        .unwrap();
    let seq = Sequence::open(&dir, &OpenOptions::default()).unwrap();
    assert_eq!(seq.kind, DatasetKind::NeuMan);
    assert_eq!(seq.len(), 2);
    let gt = seq.groundtruth.as_ref().unwrap();
    // camera_from_world t = (−1, 0, 0): the camera sits at x = +1.
    assert_eq!(gt.poses[1].translation.x, 1.0);
    assert!(seq.entries[0].mask.is_none() && seq.entries[1].mask.is_some());
    assert_eq!(*seq.frame(1).unwrap().depth.get(4, 3), 2.5);
}
