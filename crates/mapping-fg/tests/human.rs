//! A human map follows the synthetic walking body (OpenBody, exact depth, its instance mask,
//! the true camera): the fitted pelvis stays within a bound of the true root, and the
//! silhouette term keeps the map's rendered alpha inside the mask.

#![allow(clippy::unwrap_used)]

use mapping_fg::{HumanConfig, Humans};
use splat_core::{CpuRasterizer, Frame, Image, Intrinsics, Mask, Rasterizer};
use synthetic::{Scene, ScenePreset};

fn frame(scene: &Scene, k: &Intrinsics, t: f64) -> (Frame, Mask, splat_core::Pose, glam::DVec3) {
    let s = scene.state(t).unwrap();
    let r = scene.render(k, &s);
    let (w, h) = (k.width, k.height);
    let rgb = Image::from_vec(w, h, r.color.clone()).unwrap();
    let depth = r
        .depth
        .iter()
        .map(|&d| if d.is_finite() { d as f32 } else { 0.0 })
        .collect();
    let depth = Image::from_vec(w, h, depth).unwrap();
    let human_id = 1 + scene.items.len() as u16;
    let mask = Image::from_vec(w, h, r.instance.iter().map(|&i| i == human_id).collect()).unwrap();
    let root = scene.body.pose(&s.humans[0]).unwrap().joints[0];
    (
        Frame::try_new(t, rgb, depth, *k).unwrap(),
        mask,
        s.camera,
        root,
    )
}

#[test]
fn a_human_map_follows_a_walking_body() {
    let scene = Scene::preset(ScenePreset::WalkingHuman, 7);
    let k = Intrinsics::try_new(260.0, 260.0, 159.5, 119.5, 320, 240).unwrap();
    // At 320×240 the walker touches the image's side from t = 2 s on; the test is about
    // following a body once born, so it is born there (from the depth it has).
    let cfg = HumanConfig {
        birth_in_view: false,
        ..HumanConfig::default()
    };
    let mut humans = Humans::default();
    let mut raster = CpuRasterizer;
    let mut errors = Vec::new();
    for i in 0..20 {
        let t = 2.0 + i as f64 / 30.0;
        let (f, mask, camera, root) = frame(&scene, &k, t);
        let report = humans
            .update(&mut raster, &f, camera, &[(5, &mask)], &cfg)
            .unwrap();
        assert_eq!(report.born + report.updated, 1, "frame {i}: {report:?}");
        let h = &humans.humans()[0];
        let e = (h.states.last().unwrap().pelvis - root).length();
        errors.push(e);
    }
    let rmse = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    let worst = errors.iter().copied().fold(0.0, f64::max);
    println!(
        "pelvis error over 20 frames: RMSE {:.1} mm, worst {:.1} mm",
        1e3 * rmse,
        1e3 * worst
    );
    let h = &humans.humans()[0];
    println!(
        "loss first {:?} last {:?}, {} Gaussians",
        h.states[0].loss,
        h.states.last().unwrap().loss,
        h.gaussian_count()
    );
    assert!(rmse < 0.02, "pelvis RMSE {rmse:.3} m");
    assert_eq!(h.id, 5);
    assert_eq!(h.states.len(), 20);
}

/// A human map keeps the network's encoding of its rest positions between updates. A map
/// restored without it (as from a checkpoint, which does not save it) must pose every state
/// bit for bit as the map that kept it, also where the centres move (a nonzero `[humans.rates]
/// means`), which leaves an encoding made before the move stale.
#[test]
fn a_human_map_poses_its_states_as_a_copy_without_its_cached_encoding_does() {
    let scene = Scene::preset(ScenePreset::WalkingHuman, 7);
    let k = Intrinsics::try_new(260.0, 260.0, 159.5, 119.5, 320, 240).unwrap();
    for means in [0.0, 1e-3] {
        let cfg = HumanConfig {
            birth_in_view: false,
            rates: splat_core::optim::GroupRates {
                means: Some(means),
                ..HumanConfig::default().rates
            },
            ..HumanConfig::default()
        };
        let mut humans = Humans::default();
        let mut raster = CpuRasterizer;
        for i in 0..4 {
            let (f, mask, camera, _) = frame(&scene, &k, 2.0 + i as f64 / 30.0);
            humans
                .update(&mut raster, &f, camera, &[(5, &mask)], &cfg)
                .unwrap();
        }
        let h = &humans.humans()[0];
        let copy: mapping_fg::HumanMap =
            bincode::deserialize(&bincode::serialize(h).unwrap()).unwrap();
        assert_eq!(h.states.len(), 4);
        for s in 0..h.states.len() {
            let kept = h.cloud_at_state(humans.body(), s).unwrap();
            let fresh = copy.cloud_at_state(humans.body(), s).unwrap();
            assert_eq!(kept.means, fresh.means, "means rate {means}, state {s}");
            assert_eq!(
                kept.rotations, fresh.rotations,
                "means rate {means}, state {s}"
            );
        }
    }
}

/// The rendered alpha a human map puts outside its person's mask, summed over the frame, at
/// the last of `frames` frames of the walker, fitted with `silhouette_weight`.
fn alpha_outside_mask(silhouette_weight: f64, frames: usize) -> (f64, f64) {
    let scene = Scene::preset(ScenePreset::WalkingHuman, 7);
    let k = Intrinsics::try_new(260.0, 260.0, 159.5, 119.5, 320, 240).unwrap();
    let cfg = HumanConfig {
        birth_in_view: false,
        silhouette_weight,
        ..HumanConfig::default()
    };
    let mut humans = Humans::default();
    let mut raster = CpuRasterizer;
    let mut last = None;
    for i in 0..frames {
        let t = 2.0 + i as f64 / 30.0;
        let (f, mask, camera, root) = frame(&scene, &k, t);
        humans
            .update(&mut raster, &f, camera, &[(5, &mask)], &cfg)
            .unwrap();
        last = Some((mask, camera, root));
    }
    let (mask, camera, root) = last.unwrap();
    let h = &humans.humans()[0];
    let cloud = h.cloud_at_state(humans.body(), h.states.len() - 1).unwrap();
    let out = raster
        .render(
            &cloud,
            &splat_core::Camera::from_world_pose(k, camera),
            &splat_core::RenderOptions::default(),
        )
        .unwrap();
    let outside: f64 = out
        .alpha
        .as_slice()
        .iter()
        .zip(mask.as_slice())
        .filter(|(_, m)| !**m)
        .map(|(a, _)| f64::from(*a))
        .sum();
    let pelvis = (h.states.last().unwrap().pelvis - root).length();
    (outside, pelvis)
}

#[test]
fn the_silhouette_term_keeps_a_human_inside_its_mask() {
    let (without, pelvis_without) = alpha_outside_mask(0.0, 10);
    let (with, pelvis_with) = alpha_outside_mask(5.0, 10);
    println!(
        "alpha outside the mask: {without:.1} px without the term, {with:.1} px with it; \
         pelvis error {:.1} / {:.1} mm",
        1e3 * pelvis_without,
        1e3 * pelvis_with
    );
    assert!(with < 0.5 * without, "{with:.1} against {without:.1}");
    assert!(pelvis_with < 0.02, "pelvis {pelvis_with:.3} m");
}

/// Depth alone hardly tells a body's heading, and the birth fits several. In a pipeline run
/// on the synthetic walker a fit facing the camera won, with the pelvis in front of the
/// visible surface: born 19 cm too near, the human stayed 24 cm off. The camera sees the
/// body's near side, so a fit that leaves the pelvis in front of the points is never born;
/// here the walker, seen from its side, makes the fit facing the camera such a fit.
#[test]
fn a_human_is_never_born_with_its_pelvis_in_front_of_what_the_camera_sees() {
    let scene = Scene::preset(ScenePreset::WalkingHuman, 7);
    let k = Intrinsics::try_new(260.0, 260.0, 159.5, 119.5, 320, 240).unwrap();
    let body = smpl::open_body();
    let (f, mask, camera, root) = frame(&scene, &k, 69.0 / 30.0);
    let view = mapping_fg::PersonView {
        frame: &f,
        world_from_camera: camera,
        mask: &mask,
    };
    // The points' centroid and the ray to it, as the birth sees them.
    let mut centroid = glam::DVec3::ZERO;
    let mut n = 0.0;
    for y in 0..k.height {
        for x in 0..k.width {
            let d = *f.depth.get(x, y);
            if *mask.get(x, y) && d > 0.0 {
                let c = k.unproject(glam::Vec2::new(x as f32, y as f32), d);
                centroid += camera.transform_point(c.as_dvec3());
                n += 1.0;
            }
        }
    }
    centroid /= n;
    let ray = (centroid - camera.translation).normalize();
    let born = |orientations: usize| {
        let cfg = HumanConfig {
            birth_orientations: orientations,
            ..HumanConfig::default()
        };
        mapping_fg::HumanMap::birth(5, &body, &mut CpuRasterizer, &view, &cfg).unwrap()
    };
    // Facing the camera only: that fit's pelvis lies in front of the points.
    assert!(born(1).is_none());
    let h = born(4).unwrap();
    let pelvis = h.states[0].pelvis;
    assert!((pelvis - centroid).dot(ray) > 0.0);
    let error =
        (camera.inverse().transform_point(pelvis) - camera.inverse().transform_point(root)).z;
    assert!(error.abs() < 0.03, "born {error} m off in depth");
}
