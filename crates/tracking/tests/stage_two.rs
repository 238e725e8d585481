//! Stage 2 (eq. 14): with the foreground in the model view, the camera pose is recovered
//! where the background the dynamic mask leaves is too little for stage 1.

#![allow(clippy::unwrap_used)]

use glam::DVec3;
use splat_core::{
    Camera, CpuRasterizer, Frame, GaussianCloud, Intrinsics, Pose, Rasterizer, RenderOptions,
    Twist, render,
};
use tracking::{CameraTracker, Exposure, ObjectPrior, StageTwoOutcome, TrackingConfig};

mod common;

/// The shared wall and step (`common::wall_and_step`) split into the background, a strip
/// along the top, and a moving item that fills the rest of the view, where it is at frame
/// t + 1 (its map's pose).
fn scene() -> (GaussianCloud, GaussianCloud) {
    let (mut background, mut item) = (GaussianCloud::new(), GaussianCloud::new());
    for g in common::wall_and_step(9) {
        if g.mean.y < -0.95 {
            background.push(g);
        } else {
            item.push(g);
        }
    }
    (background, item)
}

/// The frame at `pose` with seeded uniform noise of σ 0.08 in colour and 2 cm in depth.
fn observe(cloud: &GaussianCloud, k: Intrinsics, pose: Pose) -> Frame {
    let out = render(
        cloud,
        &Camera::from_world_pose(k, pose),
        &RenderOptions::default(),
    )
    .unwrap();
    let mut frame = Frame::try_new(0.0, out.color.clone(), out.normalized_depth(0.5), k).unwrap();
    let mut rng = fastrand::Rng::with_seed(11);
    let noise = |rng: &mut fastrand::Rng, sigma: f32| sigma * 12f32.sqrt() * (rng.f32() - 0.5);
    for p in frame.rgb.as_mut_slice() {
        for c in p.iter_mut() {
            *c += noise(&mut rng, 0.08);
        }
    }
    for d in frame.depth.as_mut_slice().iter_mut().filter(|d| **d > 0.0) {
        *d += noise(&mut rng, 0.02);
    }
    frame
}

/// Stage 1 then stage 2 from three predictions off by 1–3 cm: each one's (translation,
/// rotation) error, with the foreground item as object 0 under `prior`.
fn stage_one_and_two(prior: ObjectPrior) -> Vec<[(f64, f64); 2]> {
    stage_one_and_two_on(&mut CpuRasterizer, prior, 1.0)
        .iter()
        .map(|r| r.errors)
        .collect()
}

/// One run of [`stage_one_and_two_on`].
struct Run {
    /// Stage 2's pose.
    pose: Pose,
    /// (translation, rotation) error after stage 1 and after stage 2.
    errors: [(f64, f64); 2],
    /// The exposure transfer of each stage.
    exposures: [Exposure; 2],
}

/// The views of a test: the background, the scene with the item tagged as object 0, and the
/// frame at the true pose (identity) re-exposed by `brightness`, whole and as stage 1 sees it
/// (the item's pixels left out by the dynamic mask: 3 % of the view remains).
struct Views {
    background: GaussianCloud,
    all: GaussianCloud,
    frame: Frame,
    masked: Frame,
}

fn views(brightness: f32) -> Views {
    let k = Intrinsics::try_new(300.0, 300.0, 159.5, 119.5, 320, 240).unwrap();
    let (background, mut item) = scene();
    item.object_ids.iter_mut().for_each(|o| *o = 0);
    let mut all = background.clone();
    all.append(&item).unwrap();
    let mut frame = observe(&all, k, Pose::IDENTITY);
    let item_alpha = render(
        &item,
        &Camera::from_world_pose(k, Pose::IDENTITY),
        &RenderOptions::default(),
    )
    .unwrap()
    .alpha;
    for c in frame.rgb.as_mut_slice().iter_mut().flatten() {
        *c *= brightness;
    }
    let mut masked = frame.clone();
    for (d, a) in masked
        .depth
        .as_mut_slice()
        .iter_mut()
        .zip(item_alpha.as_slice())
    {
        if *a > 0.02 {
            *d = 0.0;
        }
    }
    Views {
        background,
        all,
        frame,
        masked,
    }
}

/// A prediction off the true pose by `s` (m, and s/3 rad).
fn predicted(s: f64) -> Pose {
    Pose::exp(Twist {
        rho: DVec3::new(s, -s, 0.0),
        phi: DVec3::new(0.0, 0.0, s / 3.0),
    })
}

/// [`stage_one_and_two`] rendered by `raster`, on frames the camera re-exposed by
/// `brightness`.
fn stage_one_and_two_on(
    raster: &mut dyn Rasterizer,
    prior: ObjectPrior,
    brightness: f32,
) -> Vec<Run> {
    let Views {
        background,
        all,
        frame,
        masked,
    } = views(brightness);
    let truth = Pose::IDENTITY;
    let error = |p: &Pose| {
        let e = p.inverse() * truth;
        (e.translation.length(), e.angle_rad())
    };
    let config = TrackingConfig {
        foreground_prior: prior,
        ..TrackingConfig::default()
    };
    [0.01, 0.02, 0.03]
        .iter()
        .map(|&s| {
            let mut tracker = CameraTracker::new(config);
            let one = tracker
                .track(raster, &background, &masked, predicted(s))
                .unwrap();
            let (two, outcome) = tracker
                .localize_stage_two(raster, &all, &frame, &one, &[])
                .unwrap();
            assert!(one.ok && two.ok, "{one:?} {two:?}");
            assert_eq!(outcome, StageTwoOutcome::Kept);
            // The tracker continues from stage 2's pose.
            assert_eq!(
                tracker.predict().map(|p| p.translation),
                Some(two.pose.translation)
            );
            Run {
                pose: two.pose,
                errors: [error(&one.pose), error(&two.pose)],
                exposures: [one.exposure, two.exposure],
            }
        })
        .collect()
}

#[test]
fn stage_two_recovers_the_pose_stage_one_leaves_biased() {
    let fixed = ObjectPrior {
        sigma_m: 0.0,
        sigma_rad: 0.0,
    };
    for [(t1, r1), (t2, r2)] in stage_one_and_two(fixed) {
        assert!(t1 > 0.005, "stage 1 was not biased here: {t1} m");
        assert!(
            t2 < 0.002 && r2 < 0.0015 && t2 < t1 / 3.0,
            "stage 1 {t1} m {r1} rad, stage 2 {t2} m {r2} rad"
        );
    }
}

/// A frame the camera re-exposed 20 % darker than the maps: stage 1 fits the transfer on the
/// background it sees, and stage 2 keeps it rather than refitting it against a view that
/// includes the foreground maps; it still gains as on a frame exposed like the maps.
#[test]
fn stage_two_keeps_the_exposure_stage_one_fitted() {
    let fixed = ObjectPrior {
        sigma_m: 0.0,
        sigma_rad: 0.0,
    };
    for run in stage_one_and_two_on(&mut CpuRasterizer, fixed, 0.8) {
        let [one, two] = run.exposures;
        assert!((one.gain - 1.25).abs() < 0.1, "stage 1 fitted {one:?}");
        assert_eq!(two, one);
        let [(t1, _), (t2, r2)] = run.errors;
        assert!(
            t2 < 0.002 && r2 < 0.0015 && t2 < t1 / 3.0,
            "{:?}",
            run.errors
        );
    }
}

/// A foreground map 10 cm off where the item is, held fixed, pulls stage 2 away from the
/// truth that stage 1 found on the background: the correction limit rejects that pose, and
/// the tracker goes on from stage 1's.
#[test]
fn a_stage_two_correction_beyond_the_limit_is_rejected() {
    let Views {
        background,
        mut all,
        frame,
        masked,
    } = views(1.0);
    for (m, o) in all.means.iter_mut().zip(&all.object_ids) {
        if *o == 0 {
            m.x += 0.1;
        }
    }
    let run = |limit_m: f64| {
        let mut tracker = CameraTracker::new(TrackingConfig {
            foreground_prior: ObjectPrior {
                sigma_m: 0.0,
                sigma_rad: 0.0,
            },
            stage_two_max_correction_m: limit_m,
            ..TrackingConfig::default()
        });
        let one = tracker
            .track(&mut CpuRasterizer, &background, &masked, predicted(0.01))
            .unwrap();
        let (two, outcome) = tracker
            .localize_stage_two(&mut CpuRasterizer, &all, &frame, &one, &[])
            .unwrap();
        let moved = (one.pose.inverse() * two.pose).translation.length();
        (one, two, outcome, moved, tracker.predict().unwrap())
    };
    // Without a limit to speak of, the misplaced map drags the camera centimetres off.
    let (_, two, outcome, moved, next) = run(1.0);
    assert!(two.ok && moved > 0.05, "stage 2 moved {moved} m");
    assert_eq!(outcome, StageTwoOutcome::Kept);
    assert_eq!(next.translation, two.pose.translation);
    // Under the default 5 cm it is rejected, and stage 1's pose stands.
    let default = TrackingConfig::default().stage_two_max_correction_m;
    let (one, two, outcome, moved, next) = run(default);
    assert!(one.ok && !two.ok && moved > default, "{two:?}");
    assert_eq!(outcome, StageTwoOutcome::BeyondCorrectionLimit);
    assert_eq!(next.translation, one.pose.translation);
}

#[test]
fn the_looser_the_foreground_prior_the_less_stage_two_gains() {
    let mean = |v: &[[(f64, f64); 2]], i: usize| v.iter().map(|e| e[i].0).sum::<f64>() / 3.0;
    let mut errors = Vec::new();
    let mut stage_one = 0.0;
    for sigma in [0.0, 0.001, 0.01, 0.1] {
        let runs = stage_one_and_two(ObjectPrior {
            sigma_m: sigma,
            sigma_rad: sigma,
        });
        stage_one = mean(&runs, 0);
        errors.push(mean(&runs, 1));
    }
    // Tied to the world, the item fixes the camera; freed, its correction absorbs its
    // pixels and stage 2 is left with stage 1's background.
    assert!(errors.windows(2).all(|w| w[0] < w[1]), "{errors:?}");
    assert!(
        errors[3] > 0.6 * stage_one,
        "{errors:?}, stage 1 {stage_one}"
    );
}

/// Stage 2 with the item as an unknown of the solve needs the renderer's top-K contributors
/// (the objects' labels): on splat-wgpu's kernels (Mesa's lavapipe in CI) it gains as on the
/// CPU reference and lands next to its pose.
#[test]
fn stage_two_on_the_wgpu_backend_follows_the_cpu_reference() {
    let gpu = splat_wgpu::Gpu::new()
        .expect("a wgpu adapter (CI installs lavapipe: apt-get install -y mesa-vulkan-drivers)");
    let mut gpu = splat_wgpu::GpuRasterizer::new(gpu);
    let prior = ObjectPrior::default();
    assert!(
        !prior.is_fixed(),
        "the item must be an unknown of the solve"
    );
    let cpu = stage_one_and_two_on(&mut CpuRasterizer, prior, 1.0);
    let wgpu = stage_one_and_two_on(&mut gpu, prior, 1.0);
    for (a, b) in cpu.iter().zip(&wgpu) {
        let (ea, eb) = (a.errors, b.errors);
        let d = a.pose.inverse() * b.pose;
        eprintln!(
            "cpu {ea:?} wgpu {eb:?}: {:.2e} m, {:.2e} rad apart",
            d.translation.length(),
            d.angle_rad()
        );
        // Stage 1 sees 3 % of the view, so the renderers' rounding moves its pose by up to a
        // fraction of a millimetre (measured: 0.75 mm and 0.23 mrad apart after stage 2 at
        // most, 0.0001 mm at least), well below what stage 2 gains (4.7–10.4 mm).
        assert!(eb[1].0 < eb[0].0, "wgpu: stage 2 did not gain: {eb:?}");
        assert!(
            d.translation.length() < 1e-3 && d.angle_rad() < 5e-4,
            "{d:?}"
        );
    }
}
