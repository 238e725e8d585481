//! Forward-pass claims: analytic values, poison inputs, determinism, patches and masks, top-K.

#![allow(clippy::unwrap_used)]

use glam::{DQuat, DVec3, Quat, Vec3};
use splat_core::{
    Camera, GaussianCloud, GaussianInit, Image, ImageGrads, Intrinsics, Mask, PixelRect, Pose,
    RenderOptions, render,
};

fn camera(w: u32, h: u32) -> Camera {
    let k =
        Intrinsics::try_new(60.0, 60.0, w as f32 / 2.0 - 0.5, h as f32 / 2.0 - 0.5, w, h).unwrap();
    Camera::from_world_pose(k, Pose::IDENTITY)
}

fn random_cloud(n: usize, seed: u64) -> GaussianCloud {
    let mut rng = fastrand::Rng::with_seed(seed);
    let mut u = |a: f32, b: f32| a + (b - a) * rng.f32();
    let mut c = GaussianCloud::new();
    for _ in 0..n {
        let z = u(1.0, 4.0);
        c.push(GaussianInit {
            mean: Vec3::new(u(-0.7, 0.7) * z, u(-0.5, 0.5) * z, z),
            scale: Vec3::new(u(0.01, 0.15), u(0.01, 0.15), u(0.01, 0.15)),
            rotation: Quat::from_xyzw(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0)),
            opacity: u(0.05, 0.999),
            color: Vec3::new(u(0.0, 1.0), u(0.0, 1.0), u(0.0, 1.0)),
        });
    }
    c
}

#[test]
fn single_isotropic_gaussian_matches_the_closed_form() {
    let cam = camera(48, 40);
    let (z, sigma, o) = (2.0f32, 0.05f32, 0.8f32);
    let color = Vec3::new(0.9, 0.4, 0.1);
    let mut cloud = GaussianCloud::new();
    cloud.push(GaussianInit {
        mean: Vec3::new(0.1, -0.05, z),
        scale: Vec3::splat(sigma),
        rotation: Quat::from_rotation_y(0.3),
        opacity: o,
        color,
    });
    let bg = [0.2, 0.3, 0.4];
    let opts = RenderOptions {
        background: bg,
        ..RenderOptions::default()
    };
    let out = render(&cloud, &cam, &opts).unwrap();
    let k = cam.intrinsics;
    let (mx, my) = (k.fx * 0.1 / z + k.cx, k.fy * -0.05 / z + k.cy);
    // EWA of an isotropic Gaussian: Jacobian-scaled variance plus the 0.3 px² dilation.
    let var = |f: f32, x: f32| (f * sigma / z).powi(2) * (1.0 + (x / z).powi(2)) + 0.3;
    let mut checked = 0;
    for (px, py) in [(26u32, 19u32), (25, 19), (27, 20), (24, 18), (26, 22)] {
        let (dx, dy) = (px as f32 - mx, py as f32 - my);
        // The covariance is diagonal up to the x-y coupling of J; evaluate it in full.
        let (a, c) = (var(k.fx, 0.1), var(k.fy, -0.05));
        let b = (k.fx * sigma / z) * (k.fy * sigma / z) * (0.1 / z) * (-0.05 / z);
        let det = a * c - b * b;
        let power = -0.5 * (c * dx * dx - 2.0 * b * dx * dy + a * dy * dy) / det;
        let alpha = (o * power.exp()).min(0.99);
        if alpha < 1.0 / 255.0 {
            continue;
        }
        checked += 1;
        let got = *out.alpha.get(px, py);
        assert!(
            (got - alpha).abs() < 2e-6,
            "alpha at ({px},{py}): {got} vs {alpha}"
        );
        assert!((*out.depth.get(px, py) - alpha * z).abs() < 1e-5);
        let c = out.color.get(px, py);
        for ch in 0..3 {
            let want = alpha * color[ch] + (1.0 - alpha) * bg[ch];
            assert!((c[ch] - want).abs() < 2e-6, "colour {ch} at ({px},{py})");
        }
    }
    assert!(checked >= 4);
    // Far from the centre nothing is drawn: background only.
    assert_eq!(*out.alpha.get(0, 0), 0.0);
    assert_eq!(out.color.get(0, 0), &bg);
}

#[test]
fn poison_gaussians_render_cleanly() {
    let cam = camera(40, 30);
    let mut cloud = random_cloud(20, 3);
    let good = cloud.clone();
    let add = |c: &mut GaussianCloud, f: &dyn Fn(&mut GaussianCloud, usize)| {
        c.push(GaussianInit {
            mean: Vec3::new(0.0, 0.0, 2.0),
            scale: Vec3::splat(0.1),
            rotation: Quat::IDENTITY,
            opacity: 0.5,
            color: Vec3::splat(0.5),
        });
        let i = c.len() - 1;
        f(c, i);
    };
    add(&mut cloud, &|c, i| c.means[i].x = f32::NAN);
    add(&mut cloud, &|c, i| c.means[i].z = f32::INFINITY);
    add(&mut cloud, &|c, i| c.means[i].z = -2.0); // behind the camera
    add(&mut cloud, &|c, i| c.means[i].z = 0.0); // on the camera centre
    add(&mut cloud, &|c, i| {
        c.log_scales[i] = Vec3::splat(f32::INFINITY)
    });
    add(&mut cloud, &|c, i| {
        c.log_scales[i] = Vec3::splat(f32::NEG_INFINITY)
    }); // zero scale
    add(&mut cloud, &|c, i| c.log_scales[i] = Vec3::splat(f32::NAN));
    add(&mut cloud, &|c, i| {
        c.rotations[i] = Quat::from_xyzw(0.0, 0.0, 0.0, 0.0)
    });
    add(&mut cloud, &|c, i| {
        c.rotations[i] = Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0)
    });
    add(&mut cloud, &|c, i| c.opacity_logits[i] = f32::NAN);
    add(&mut cloud, &|c, i| c.sh_dc[i] = Vec3::splat(f32::INFINITY));
    add(&mut cloud, &|c, i| c.log_scales[i] = Vec3::splat(20.0)); // enormous
    let out = render(&cloud, &cam, &RenderOptions::default()).unwrap();
    for p in out.color.as_slice() {
        assert!(p.iter().all(|v| v.is_finite()));
    }
    assert!(out.depth.as_slice().iter().all(|v| v.is_finite()));
    assert!(
        out.alpha
            .as_slice()
            .iter()
            .all(|v| v.is_finite() && (0.0..=1.0).contains(v))
    );
    let ones = Image::new(40, 30, [1.0f32; 3]);
    let g = out
        .backward(
            &cloud,
            &ImageGrads {
                color: Some(&ones),
                ..ImageGrads::default()
            },
        )
        .unwrap();
    assert!(g.means.iter().all(|v| v.is_finite()));
    assert!(g.log_scales.iter().all(|v| v.is_finite()));
    assert!(g.rotations.iter().all(|v| v.is_finite()));
    assert!(g.pose.to_array().iter().all(|v| v.is_finite()));
    // Poison that is culled leaves the good Gaussians' image exactly as it was.
    let mut culled_only = good.clone();
    add(&mut culled_only, &|c, i| c.means[i].x = f32::NAN);
    add(&mut culled_only, &|c, i| c.means[i].z = -2.0);
    add(&mut culled_only, &|c, i| {
        c.rotations[i] = Quat::from_xyzw(0.0, 0.0, 0.0, 0.0)
    });
    add(&mut culled_only, &|c, i| c.opacity_logits[i] = f32::NAN);
    let a = render(&good, &cam, &RenderOptions::default()).unwrap();
    let b = render(&culled_only, &cam, &RenderOptions::default()).unwrap();
    assert_eq!(a.color, b.color);
    assert_eq!(a.depth, b.depth);
}

#[test]
fn bad_cameras_and_options_are_errors() {
    let cloud = random_cloud(5, 1);
    let mut cam = camera(32, 32);
    cam.camera_from_world.translation.x = f64::NAN;
    assert!(render(&cloud, &cam, &RenderOptions::default()).is_err());
    let cam = camera(32, 32);
    let bad_region = RenderOptions {
        region: Some(PixelRect {
            x: 20,
            y: 0,
            width: 20,
            height: 4,
        }),
        ..RenderOptions::default()
    };
    assert!(render(&cloud, &cam, &bad_region).is_err());
    let small_mask = Mask::new(16, 16, true);
    let opts = RenderOptions {
        mask: Some(&small_mask),
        ..RenderOptions::default()
    };
    let e = render(&cloud, &cam, &opts).unwrap_err().to_string();
    assert!(e.contains("mask"), "{e}");
    let mut broken = cloud.clone();
    broken.sh_dc.pop();
    assert!(render(&broken, &cam, &RenderOptions::default()).is_err());
}

#[test]
fn results_are_bitwise_identical_across_thread_counts() {
    let cloud = random_cloud(3000, 9);
    let mut cam = camera(160, 120);
    cam.camera_from_world =
        Pose::try_new(DQuat::from_rotation_z(0.1), DVec3::new(0.05, 0.0, 0.1)).unwrap();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let opts = RenderOptions {
                top_k: 4,
                ..RenderOptions::default()
            };
            let out = render(&cloud, &cam, &opts).unwrap();
            let target = Image::new(160, 120, [0.5f32; 3]);
            let l = splat_core::loss::photometric(&out.color, &target, 0.8, None).unwrap();
            let g = out
                .backward(
                    &cloud,
                    &ImageGrads {
                        color: Some(&l.grad),
                        depth: Some(&out.depth),
                        ..ImageGrads::default()
                    },
                )
                .unwrap();
            (
                out.color.clone(),
                out.depth.clone(),
                out.contributors.clone(),
                g,
            )
        })
    };
    let one = run(1);
    let three = run(3);
    assert_eq!(one.0, three.0);
    assert_eq!(one.1, three.1);
    assert_eq!(one.2, three.2);
    assert_eq!(one.3, three.3);
}

#[test]
fn a_patch_renders_like_the_crop_of_the_full_image_and_costs_its_share() {
    let cloud = random_cloud(4000, 11);
    let cam = camera(160, 128);
    let full = render(&cloud, &cam, &RenderOptions::default()).unwrap();
    let rect = PixelRect {
        x: 37,
        y: 21,
        width: 64,
        height: 48,
    };
    let opts = RenderOptions {
        region: Some(rect),
        ..RenderOptions::default()
    };
    let patch = render(&cloud, &cam, &opts).unwrap();
    assert_eq!(patch.color.size(), (64, 48));
    for y in 0..48 {
        for x in 0..64 {
            assert_eq!(patch.color.get(x, y), full.color.get(x + 37, y + 21));
            assert_eq!(patch.depth.get(x, y), full.depth.get(x + 37, y + 21));
        }
    }
    // Work is that of the patch's pixels: four tile-aligned quadrants do exactly the full
    // image's blend evaluations between them.
    let quadrant_work: u64 = [(0, 0), (80, 0), (0, 64), (80, 64)]
        .iter()
        .map(|&(x, y)| {
            let rect = PixelRect {
                x,
                y,
                width: 80,
                height: 64,
            };
            let o = RenderOptions {
                region: Some(rect),
                ..RenderOptions::default()
            };
            render(&cloud, &cam, &o).unwrap().stats.fragments
        })
        .sum();
    assert_eq!(quadrant_work, full.stats.fragments);

    // Its gradient equals the full image's gradient under a cotangent that is zero outside.
    let v = Image::new(64, 48, [0.3f32, -0.2, 0.1]);
    let g_patch = patch
        .backward(
            &cloud,
            &ImageGrads {
                color: Some(&v),
                ..ImageGrads::default()
            },
        )
        .unwrap();
    let mut v_full = Image::new(160, 128, [0.0f32; 3]);
    for y in 0..48 {
        for x in 0..64 {
            *v_full.get_mut(x + 37, y + 21) = [0.3, -0.2, 0.1];
        }
    }
    let g_full = full
        .backward(
            &cloud,
            &ImageGrads {
                color: Some(&v_full),
                ..ImageGrads::default()
            },
        )
        .unwrap();
    for (a, b) in g_patch.means.iter().zip(&g_full.means) {
        assert!(
            (*a - *b).length() <= 1e-4 * (1.0 + b.length()),
            "{a} vs {b}"
        );
    }
}

#[test]
fn a_mask_selects_pixels_and_skips_empty_tiles() {
    let cloud = random_cloud(4000, 12);
    let cam = camera(128, 96);
    let full = render(&cloud, &cam, &RenderOptions::default()).unwrap();
    let mut mask = Mask::new(128, 96, false);
    for y in 10..30 {
        for x in 50..90 {
            *mask.get_mut(x, y) = true;
        }
    }
    let opts = RenderOptions {
        mask: Some(&mask),
        ..RenderOptions::default()
    };
    let out = render(&cloud, &cam, &opts).unwrap();
    for y in 0..96 {
        for x in 0..128 {
            if *mask.get(x, y) {
                assert_eq!(out.color.get(x, y), full.color.get(x, y));
            } else {
                assert_eq!(out.color.get(x, y), &[0.0; 3]);
                assert_eq!(*out.alpha.get(x, y), 0.0);
            }
        }
    }
    assert!(out.stats.fragments * 4 < full.stats.fragments);
}

#[test]
fn top_k_lists_the_heaviest_blend_weights() {
    let cloud = random_cloud(150, 13);
    let cam = camera(64, 48);
    let opts = RenderOptions {
        top_k: 16,
        ..RenderOptions::default()
    };
    let out = render(&cloud, &cam, &opts).unwrap();
    let top = out.contributors.as_ref().unwrap();
    let mut complete = 0;
    for y in 0..48 {
        for x in 0..64 {
            let entries: Vec<(u32, f32)> = top.pixel(x, y).collect();
            assert!(
                entries.windows(2).all(|w| w[0].1 >= w[1].1),
                "not sorted at ({x},{y})"
            );
            let sum: f32 = entries.iter().map(|e| e.1).sum();
            let alpha = *out.alpha.get(x, y);
            assert!(sum <= alpha + 1e-5);
            if entries.len() < 16 {
                // Every contributor fits: the weights add up to the accumulated alpha.
                assert!((sum - alpha).abs() < 1e-5, "({x},{y}): {sum} vs {alpha}");
                complete += 1;
            }
        }
    }
    assert!(complete > 100);
    let k4 = render(
        &cloud,
        &cam,
        &RenderOptions {
            top_k: 4,
            ..RenderOptions::default()
        },
    )
    .unwrap();
    let k4 = k4.contributors.unwrap();
    for (x, y) in [(10, 10), (30, 20), (50, 40)] {
        let a: Vec<_> = k4.pixel(x, y).collect();
        let b: Vec<_> = top.pixel(x, y).take(4).collect();
        assert_eq!(a, b);
    }
}

#[test]
fn a_window_renders_as_the_window_of_the_full_image() {
    let cam = camera(64, 48);
    let (x0, y0, w, h) = (13, 7, 30, 21);
    let window = Camera {
        intrinsics: cam.intrinsics.cropped(x0, y0, w, h),
        ..cam
    };
    // Splats centred inside the window (as an item's window holds the item): the Jacobian
    // clamp at 1.3× the field of view, which depends on the image's extent, touches none.
    let mut cloud = random_cloud(400, 11);
    let inside: Vec<bool> = cloud
        .means
        .iter()
        .map(|m| {
            let p = window.intrinsics.project(*m);
            p.x >= 0.0 && p.y >= 0.0 && p.x < w as f32 && p.y < h as f32
        })
        .collect();
    cloud.retain(&inside);
    assert!(cloud.len() > 40, "{}", cloud.len());
    let full = render(&cloud, &cam, &RenderOptions::default()).unwrap();
    let part = render(&cloud, &window, &RenderOptions::default()).unwrap();
    assert_eq!(part.color.size(), (w, h));
    let crop = full.color.crop(x0, y0, w, h);
    let depth = full.depth.crop(x0, y0, w, h);
    let mut worst = 0.0f32;
    for (a, b) in part.color.as_slice().iter().zip(crop.as_slice()) {
        worst = (0..3).fold(worst, |m, c| m.max((a[c] - b[c]).abs()));
    }
    for (a, b) in part.depth.as_slice().iter().zip(depth.as_slice()) {
        worst = worst.max((a - b).abs());
    }
    assert!(worst < 1e-5, "{worst}");
}
