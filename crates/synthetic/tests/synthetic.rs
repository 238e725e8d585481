//! The synthetic generator against its own geometry: depth + poses + flow reproject
//! consistently, masks agree with the objects, and a seed reproduces every byte.

#![allow(clippy::unwrap_used)]

use std::path::Path;

use glam::DVec3;
use splat_core::Intrinsics;
use synthetic::{Scene, ScenePreset, SynthConfig, write_sequence};

fn camera() -> Intrinsics {
    SynthConfig {
        width: 320,
        height: 240,
        ..SynthConfig::default()
    }
    .intrinsics()
    .unwrap()
}

/// Back-projects pixel `i` with its exact depth into the world frame of state `s`.
fn world_point(k: &Intrinsics, s: &synthetic::State, r: &synthetic::Raster, i: usize) -> DVec3 {
    let (x, y, z) = ((i % r.width) as f64, (i / r.width) as f64, r.depth[i]);
    let p = DVec3::new(
        (x - f64::from(k.cx)) / f64::from(k.fx) * z,
        (y - f64::from(k.cy)) / f64::from(k.fy) * z,
        z,
    );
    s.camera.transform_point(p)
}

fn project(k: &Intrinsics, s: &synthetic::State, w: DVec3) -> (f64, f64) {
    let p = s.camera.inverse().transform_point(w);
    (
        f64::from(k.fx) * p.x / p.z + f64::from(k.cx),
        f64::from(k.fy) * p.y / p.z + f64::from(k.cy),
    )
}

#[test]
fn depth_poses_and_flow_reproject_consistently() {
    let k = camera();
    let scene = Scene::preset(ScenePreset::MovingBox, 3);
    let (s0, s1) = (
        scene.state(1.0).unwrap(),
        scene.state(1.0 + 1.0 / 30.0).unwrap(),
    );
    let (r0, r1) = (scene.render(&k, &s0), scene.render(&k, &s1));
    let f = scene.flow(&k, &r0, &s1, &r1);
    let (mut checked, mut worst) = ([0usize; 2], 0.0f64);
    for i in (0..r0.depth.len()).step_by(7) {
        if f.occluded[i] || !r0.depth[i].is_finite() {
            continue;
        }
        let x = world_point(&k, &s0, &r0, i);
        // The room is static; item 1's points move with its pose (objects.txt's content).
        let moved = match r0.instance[i] {
            0 => x,
            id => {
                let (p0, p1) = (s0.items[id as usize - 1], s1.items[id as usize - 1]);
                p1.transform_point(p0.inverse().transform_point(x))
            }
        };
        let (u, v) = project(&k, &s1, moved);
        let (px, py) = ((i % r0.width) as f64, (i / r0.width) as f64);
        let e = ((u - px - f64::from(f.uv[i][0])).powi(2)
            + (v - py - f64::from(f.uv[i][1])).powi(2))
        .sqrt();
        worst = worst.max(e);
        checked[usize::from(r0.instance[i] != 0)] += 1;
    }
    assert!(checked[0] > 1000 && checked[1] > 50, "{checked:?}");
    assert!(worst < 1e-3, "largest flow disagreement {worst} px");
}

#[test]
fn masks_agree_with_the_geometry() {
    let k = camera();
    let scene = Scene::preset(ScenePreset::Crowd, 5);
    let s = scene.state(2.0).unwrap();
    let r = scene.render(&k, &s);
    let ids = scene.instances();
    let item_id = ids
        .iter()
        .find(|(_, c)| *c == synthetic::Class::Item)
        .unwrap()
        .0;
    let person_ids: Vec<u16> = ids
        .iter()
        .filter(|(_, c)| *c == synthetic::Class::Person)
        .map(|x| x.0)
        .collect();
    let half = DVec3::new(0.25, 0.2, 0.2);
    let (mut items, mut people) = (0, 0);
    for i in 0..r.depth.len() {
        let id = r.instance[i];
        if id == item_id {
            // In the box's frame the point lies on its surface.
            let p = s.items[0]
                .inverse()
                .transform_point(world_point(&k, &s, &r, i));
            let on = (p / half).abs().max_element();
            assert!((on - 1.0).abs() < 1e-6, "item pixel {i} at {p}");
            items += 1;
        } else if let Some(h) = person_ids.iter().position(|p| *p == id) {
            // On the person's skinned surface: within a capsule triangle of a vertex.
            let x = world_point(&k, &s, &r, i);
            let near = s.vertices[1 + scene.items.len() + h]
                .iter()
                .map(|v| v.distance(x))
                .fold(f64::INFINITY, f64::min);
            assert!(near < 0.06, "person pixel {i} {near} m from the mesh");
            people += 1;
        }
    }
    assert!(
        items > 100 && people > 500,
        "{items} item and {people} person pixels"
    );
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for e in walk(dir) {
        let rel = e.strip_prefix(dir).unwrap().display().to_string();
        out.push((rel, std::fs::read(&e).unwrap()));
    }
    out.sort();
    out
}

fn walk(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            v.extend(walk(&p));
        } else {
            v.push(p);
        }
    }
    v
}

#[test]
fn a_seed_reproduces_every_byte_and_the_folder_opens_as_a_sequence() {
    let base = std::env::temp_dir().join(format!("pgslam-synth-{}", std::process::id()));
    let cfg = SynthConfig {
        preset: ScenePreset::WalkingHuman,
        frames: 3,
        seed: 11,
        width: 160,
        height: 120,
        ..SynthConfig::default()
    };
    let (a, b, c) = (base.join("a"), base.join("b"), base.join("c"));
    let mut written = 0;
    write_sequence(&cfg, &a, &mut |n| written = n).unwrap();
    assert_eq!(written, 3);
    write_sequence(&cfg, &b, &mut |_| {}).unwrap();
    write_sequence(&SynthConfig { seed: 12, ..cfg }, &c, &mut |_| {}).unwrap();
    let (fa, fb, fc) = (files(&a), files(&b), files(&c));
    assert!(fa.len() > 15, "{} files", fa.len());
    assert!(fa == fb, "same seed, different bytes");
    assert!(fa != fc, "a different seed changed nothing");
    for name in [
        "groundtruth.txt",
        "objects.txt",
        "humans.txt",
        "classes.json",
        "camera.json",
        "human_poses.jsonl",
    ] {
        assert!(a.join(name).is_file(), "{name} missing");
    }
    // `camera.toml` makes it a TUM-layout folder that the dataset reader opens.
    let seq = datasets::Sequence::open(&a, &datasets::OpenOptions::default()).unwrap();
    let frames: Vec<_> = seq.frames().collect::<Result<_, _>>().unwrap();
    assert_eq!(frames.len(), 3);
    let d = &frames[0].depth;
    let valid: Vec<f32> = d.as_slice().iter().copied().filter(|v| *v > 0.0).collect();
    assert!(valid.len() > d.as_slice().len() / 2);
    assert!(valid.iter().all(|v| (0.5..=4.5).contains(v)));
    let flo = flow::flo::read_flo(
        &walk(&a.join("flow"))
            .into_iter()
            .find(|p| p.extension().is_some_and(|e| e == "flo"))
            .unwrap(),
    )
    .unwrap();
    assert_eq!((flo.width(), flo.height()), (160, 120));
    std::fs::remove_dir_all(&base).unwrap();
}

#[test]
fn walkers_turn_smoothly_and_every_preset_renders() {
    let scene = Scene::preset(ScenePreset::Crowd, 1);
    for h in &scene.humans {
        let yaw = |t: f64| glam::DQuat::from_scaled_axis(h.walk.pose(t).global_orient);
        // Over two round trips at 30 Hz, no frame turns the body by more than 0.15 rad.
        let worst = (0..600)
            .map(|i| yaw(i as f64 / 30.0).angle_between(yaw((i + 1) as f64 / 30.0)))
            .fold(0.0, f64::max);
        assert!(worst < 0.15, "{worst} rad in one frame");
    }
    let k = SynthConfig {
        width: 80,
        height: 60,
        ..SynthConfig::default()
    }
    .intrinsics()
    .unwrap();
    for p in [
        "static_room",
        "moving_box",
        "walking_human",
        "crowd",
        "walking_halfsphere",
        "person_tracking",
    ] {
        let scene = Scene::preset(p.parse().unwrap(), 2);
        let r = scene.render(&k, &scene.state(1.5).unwrap());
        let seen = r
            .depth
            .iter()
            .filter(|d| d.is_finite() && **d < 4.5)
            .count();
        assert!(
            seen > r.depth.len() * 9 / 10,
            "{p}: {seen} of {} pixels in range",
            r.depth.len()
        );
        let dynamic = r.instance.iter().filter(|i| **i != 0).count();
        assert_eq!(
            dynamic > 0,
            p != "static_room",
            "{p}: {dynamic} dynamic pixels"
        );
    }
    assert!("nonsense".parse::<ScenePreset>().is_err());
}
