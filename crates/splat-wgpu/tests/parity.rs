//! The WGSL kernels against splat-core, the CPU oracle: every shader module validates with
//! naga, and projection, forward images, top-K, binning counts and every gradient match on
//! Mesa's lavapipe (or any adapter). A missing adapter fails loudly: CI installs lavapipe
//! (`apt-get install -y mesa-vulkan-drivers`).

#![allow(clippy::unwrap_used)]

use glam::{DQuat, DVec3, Quat, Vec3};
use splat_core::{
    Camera, CpuRasterizer, GaussianCloud, GaussianInit, Gradients, Image, ImageGrads, Intrinsics,
    Mask, PixelRect, Pose, Rasterizer, Render, RenderOptions, project_splats,
};
use splat_wgpu::{Gpu, GpuOptions, GpuRasterizer, shaders};

fn gpu_with(options: GpuOptions) -> GpuRasterizer {
    let gpu = Gpu::with_options(options)
        .expect("a wgpu adapter (CI installs lavapipe: apt-get install -y mesa-vulkan-drivers)");
    eprintln!(
        "adapter: {} ({:?}, {:?})",
        gpu.info.name, gpu.info.backend, gpu.info.device_type
    );
    GpuRasterizer::new(gpu)
}

fn gpu() -> GpuRasterizer {
    gpu_with(GpuOptions::default())
}

#[test]
fn every_shader_module_validates_with_naga() {
    for (name, src) in shaders::ALL {
        let module = naga::front::wgsl::parse_str(src)
            .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {e:?}"));
    }
}

/// Random Gaussians in front of (and some behind, beside and far from) the camera, with
/// edge cases: huge, tiny, transparent, degenerate rotation, non-finite.
fn cloud(n: usize, seed: u64) -> GaussianCloud {
    let mut rng = fastrand::Rng::with_seed(seed);
    let mut c = GaussianCloud::new();
    let mut r = |a: f32, b: f32| a + (b - a) * rng.f32();
    for i in 0..n {
        let mean = Vec3::new(r(-3.0, 3.0), r(-2.0, 2.0), r(-1.0, 8.0));
        let scale = match i % 11 {
            0 => Vec3::splat(r(0.5, 3.0)),
            1 => Vec3::splat(1e-4),
            _ => Vec3::new(r(0.005, 0.2), r(0.005, 0.2), r(0.001, 0.1)),
        };
        let rotation = Quat::from_xyzw(r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0));
        c.push(GaussianInit {
            mean,
            scale,
            rotation: if rotation.length() > 0.1 {
                rotation.normalize()
            } else {
                Quat::IDENTITY
            },
            opacity: if i % 13 == 0 { 0.001 } else { r(0.05, 0.99) },
            color: Vec3::new(r(0.0, 1.0), r(0.0, 1.0), r(0.0, 1.0)),
        });
    }
    // Degenerate and non-finite entries must cull on both sides.
    c.rotations[3] = Quat::from_xyzw(0.0, 0.0, 0.0, 0.0);
    c.means[5] = Vec3::new(f32::NAN, 0.0, 2.0);
    c
}

/// A scene in view: overlapping Gaussians in front of the camera.
fn scene(n: usize, seed: u64) -> GaussianCloud {
    let mut c = cloud(n, seed);
    for (i, m) in c.means.iter_mut().enumerate() {
        if i % 11 != 0 {
            m.z = 1.0 + m.z.abs() * 0.6;
            m.x *= 0.4 * m.z;
            m.y *= 0.4 * m.z;
        }
    }
    c
}

fn camera() -> Camera {
    let k = Intrinsics::try_new(300.0, 310.0, 159.5, 119.5, 320, 240).unwrap();
    let pose = Pose::try_new(
        DQuat::from_rotation_y(0.2) * DQuat::from_rotation_x(-0.1),
        DVec3::new(0.1, -0.05, 0.3),
    )
    .unwrap();
    Camera::from_world_pose(k, pose)
}

#[test]
fn gpu_projection_matches_the_cpu_reference() {
    let mut gpu = gpu();
    let (cloud, cam, opts) = (cloud(5000, 3), camera(), RenderOptions::default());
    let cpu = project_splats(&cloud, &cam, &opts).unwrap();
    let gpu_out = gpu.project(&cloud, &cam, &opts).unwrap();
    assert_eq!(cpu.len(), gpu_out.len());
    let (mut kept, mut box_off) = (0, 0);
    // Worst relative difference per quantity: centre, conic, opacity/depth/colour.
    let mut worst = [0.0f32; 3];
    for (i, (c, g)) in cpu.iter().zip(&gpu_out).enumerate() {
        match (c, g) {
            (None, None) => {}
            (Some(c), Some(g)) => {
                kept += 1;
                // Relative to the magnitude, with a floor: 1 for centres (pixels, so a centre
                // near 0 px is compared absolutely), 1e-3 otherwise.
                let rel_to = |floor: f32| {
                    move |a: f32, b: f32| (a - b).abs() / a.abs().max(b.abs()).max(floor)
                };
                let groups: [&[(f32, f32)]; 3] = [
                    &[(c.mean[0], g.mean[0]), (c.mean[1], g.mean[1])],
                    &[
                        (c.conic[0], g.conic[0]),
                        (c.conic[1], g.conic[1]),
                        (c.conic[2], g.conic[2]),
                    ],
                    &[
                        (c.opacity, g.opacity),
                        (c.depth, g.depth),
                        (c.color[0], g.color[0]),
                        (c.color[2], g.color[2]),
                    ],
                ];
                for (k, (w, pairs)) in worst.iter_mut().zip(groups).enumerate() {
                    let rel = rel_to(if k == 0 { 1.0 } else { 1e-3 });
                    for (a, b) in pairs {
                        *w = w.max(rel(*a, *b));
                    }
                }
                // Footprint bounds are ceil/floor of real values: a bound may move by one
                // pixel when the value is within rounding of an integer.
                for k in 0..4 {
                    let d = (c.footprint[k] - g.footprint[k]).abs();
                    assert!(
                        d <= 1,
                        "Gaussian {i}: footprint {:?} vs {:?}",
                        c.footprint,
                        g.footprint
                    );
                    box_off += usize::from(d == 1);
                }
            }
            _ => panic!("Gaussian {i}: culled on one side only: cpu {c:?} gpu {g:?}"),
        }
    }
    eprintln!(
        "{kept} kept, worst relative differences (centre, conic, other) {worst:?}, {box_off} footprint bounds off by one"
    );
    assert!(kept > 2000, "{kept} Gaussians kept");
    // f32 on both sides; WGSL allows 2.5 ULP for division and leaves exp/log precision to
    // the implementation (lavapipe's are approximations), amplified through the projection:
    // measured 2.3e-5 (centres), 2.4e-5 (conics), 2.0e-6 (opacity, depth, colour).
    assert!(worst.iter().all(|w| *w < 1e-4), "{worst:?}");
    assert!(box_off < kept / 100, "{box_off} bounds off by one");
}

/// (mean, max) of |a − b|.
fn diffs(a: &[f32], b: &[f32]) -> (f32, f32) {
    assert_eq!(a.len(), b.len());
    let d: Vec<f32> = a.iter().zip(b).map(|(x, y)| (x - y).abs()).collect();
    let max = d.iter().copied().fold(0.0, f32::max);
    (d.iter().sum::<f32>() / d.len().max(1) as f32, max)
}

fn flat(img: &splat_core::RgbImage) -> Vec<f32> {
    img.as_slice().iter().flatten().copied().collect()
}

/// Pixels where the two backends disagree by more than rounding: where the stop rule
/// (T < 1e-4 ends the pixel) fell on different sides for a splat whose T·(1 − α) lies within
/// rounding of 1e-4. Asserts that they are that: nearly opaque on both sides, and rare.
fn stop_rule_flips(cpu: &Render, gpu: &Render) -> Vec<usize> {
    let (ca, ga) = (cpu.alpha.as_slice(), gpu.alpha.as_slice());
    let (cc, gc) = (cpu.color.as_slice(), gpu.color.as_slice());
    let (cd, gd) = (cpu.depth.as_slice(), gpu.depth.as_slice());
    let flips: Vec<usize> = (0..ca.len())
        .filter(|&i| {
            (ca[i] - ga[i]).abs() > 1e-5
                || (cd[i] - gd[i]).abs() > 1e-5
                || (0..3).any(|c| (cc[i][c] - gc[i][c]).abs() > 1e-5)
        })
        .collect();
    for &i in &flips {
        assert!(
            ca[i] > 0.999 && ga[i] > 0.999,
            "pixel {i} differs but is not saturated: alpha {} vs {}",
            ca[i],
            ga[i]
        );
    }
    assert!(
        flips.len() * 10_000 <= ca.len(),
        "{} of {} pixels differ",
        flips.len(),
        ca.len()
    );
    flips
}

/// Renders on both backends and checks colour, depth, alpha, counters and top-K. Returns the
/// two views.
fn forward_parity(
    gpu: &mut GpuRasterizer,
    cloud: &GaussianCloud,
    cam: &Camera,
    opts: &RenderOptions,
    what: &str,
) -> (Render, Render) {
    let cpu = CpuRasterizer.render(cloud, cam, opts).unwrap();
    let g = gpu.render(cloud, cam, opts).unwrap();
    assert_eq!(cpu.color.size(), g.color.size(), "{what}: image size");
    let flips = stop_rule_flips(&cpu, &g);
    let keep = |v: &[f32], per: usize| -> Vec<f32> {
        v.iter()
            .enumerate()
            .filter(|(i, _)| !flips.contains(&(i / per)))
            .map(|(_, x)| *x)
            .collect()
    };
    let (c_mean, c_max) = diffs(&keep(&flat(&cpu.color), 3), &keep(&flat(&g.color), 3));
    let (a_mean, a_max) = diffs(&keep(cpu.alpha.as_slice(), 1), &keep(g.alpha.as_slice(), 1));
    let (d_mean, d_max) = diffs(&keep(cpu.depth.as_slice(), 1), &keep(g.depth.as_slice(), 1));
    eprintln!(
        "{what}: {} visible, {} intersections, {} stop-rule flips; other pixels: |Δcolour| mean {c_mean:e} max {c_max:e}; |Δalpha| mean {a_mean:e} max {a_max:e}; |Δdepth| mean {d_mean:e} max {d_max:e}",
        g.stats.visible,
        g.stats.intersections,
        flips.len()
    );
    // Both sides blend in f32 in the same order; splat-core uses a polynomial exp (relative
    // error < 3e-7) and the GPU its own. Measured on lavapipe: max ≤ 3.6e-7 (colour),
    // 6e-8 (alpha), 1.2e-7 (depth) away from stop-rule flips.
    assert!(
        c_max < 1e-5 && a_max < 1e-5 && d_max < 1e-5,
        "{what}: max differences"
    );
    assert!(
        c_mean < 1e-6 && a_mean < 1e-6 && d_mean < 1e-6,
        "{what}: mean differences"
    );
    // A footprint bound may round the other way (see the projection test): the counts agree
    // to a few intersections (measured: exactly, on every scene here).
    assert_eq!(
        cpu.stats.visible, g.stats.visible,
        "{what}: visible Gaussians"
    );
    let di = cpu.stats.intersections.abs_diff(g.stats.intersections);
    assert!(
        di * 1000 <= cpu.stats.intersections.max(1),
        "{what}: intersections {} vs {}",
        cpu.stats.intersections,
        g.stats.intersections
    );
    match (&cpu.contributors, &g.contributors) {
        (None, None) => {}
        (Some(c), Some(gc)) => {
            let (w, _) = diffs(&c.weights, &gc.weights);
            let same = c.ids.iter().zip(&gc.ids).filter(|(a, b)| a == b).count();
            eprintln!(
                "{what}: top-{} ids equal in {same}/{} slots, weights mean |Δ| {w:e}",
                c.k,
                c.ids.len()
            );
            // Slot order may swap where two weights tie to rounding.
            assert!(same * 1000 >= c.ids.len() * 999, "{what}: top-K ids");
            assert!(w < 1e-6, "{what}: top-K weights");
        }
        _ => panic!("{what}: top-K on one side only"),
    }
    (cpu, g)
}

#[test]
fn gpu_forward_matches_the_cpu_reference_on_several_scenes() {
    let mut gpu = gpu();
    let cam = camera();
    let bg = [0.1, 0.2, 0.3];
    let base = RenderOptions {
        background: bg,
        ..RenderOptions::default()
    };
    let (cpu, _) = forward_parity(&mut gpu, &scene(4000, 8), &cam, &base, "scene");
    let covered = cpu.alpha.as_slice().iter().filter(|a| **a > 0.5).count();
    assert!(covered > 10_000, "{covered} covered pixels");

    let top = RenderOptions { top_k: 4, ..base };
    forward_parity(&mut gpu, &scene(3000, 9), &cam, &top, "top-4");

    let mask = Mask::from_vec(
        320,
        240,
        (0..320 * 240)
            .map(|i| (i / 320 + i % 320) % 7 != 0 && i % 320 < 250)
            .collect(),
    )
    .unwrap();
    let masked = RenderOptions {
        mask: Some(&mask),
        ..base
    };
    forward_parity(&mut gpu, &scene(3000, 10), &cam, &masked, "mask");

    let region = RenderOptions {
        region: Some(PixelRect {
            x: 37,
            y: 21,
            width: 201,
            height: 130,
        }),
        top_k: 2,
        ..base
    };
    forward_parity(&mut gpu, &scene(3000, 11), &cam, &region, "region");

    // Huge Gaussians: every splat covers most of the image.
    let mut huge = scene(300, 12);
    huge.log_scales
        .iter_mut()
        .for_each(|s| *s += Vec3::splat(2.5));
    forward_parity(&mut gpu, &huge, &cam, &base, "huge");
}

#[test]
fn empty_and_all_offscreen_clouds_leave_the_background() {
    let mut gpu = gpu();
    let opts = RenderOptions {
        background: [0.2, 0.4, 0.6],
        top_k: 2,
        ..RenderOptions::default()
    };
    let at_origin = Camera::from_world_pose(camera().intrinsics, Pose::IDENTITY);
    let mut behind = cloud(100, 4);
    behind.means.iter_mut().for_each(|m| m.z = -5.0 - m.z.abs());
    let mut beside = scene(100, 5);
    beside.means.iter_mut().for_each(|m| m.x += 50.0);
    for (what, c) in [
        ("empty", GaussianCloud::new()),
        ("behind", behind),
        ("beside", beside),
    ] {
        let (cpu, g) = forward_parity(&mut gpu, &c, &at_origin, &opts, what);
        assert_eq!(g.stats.intersections, 0, "{what}");
        assert!(g.alpha.as_slice().iter().all(|a| *a == 0.0), "{what}");
        assert!(
            g.color.as_slice().iter().all(|c| *c == [0.2, 0.4, 0.6]),
            "{what}"
        );
        // The backward pass of nothing is zero on both sides.
        let grads = image_grads(320, 240, 1);
        let cg = cpu.backward(&c, &grads.view()).unwrap();
        let gg = gpu.backward(&g, &c, &grads.view()).unwrap();
        assert_eq!(cg, gg, "{what}: gradients");
    }
}

#[test]
fn launches_wider_than_one_dispatch_dimension_are_split_into_rows() {
    // A 3-workgroup cap per dimension forces the two-dimensional split on every
    // one-dimensional kernel (projection, counts, scans, sort, ranges, backward).
    let mut gpu = gpu_with(GpuOptions {
        max_workgroups_per_dimension: Some(3),
    });
    let (cloud, cam) = (scene(3000, 13), camera());
    let opts = RenderOptions::default();
    let (cpu, g) = forward_parity(&mut gpu, &cloud, &cam, &opts, "split dispatch");
    assert!(
        g.stats.intersections > 3 * 64 * 256,
        "enough to need many rows"
    );
    let grads = image_grads(320, 240, 2);
    let skip = touching_flips(&cloud, &cam, &opts, &stop_rule_flips(&cpu, &g));
    let report = gradient_parity(
        &cpu.backward(&cloud, &grads.view()).unwrap(),
        &gpu.backward(&g, &cloud, &grads.view()).unwrap(),
        &skip,
    );
    // Measured: 3.5e-5 (means), the same rounding-level agreement as without the split.
    assert!(report < 1e-4, "split dispatch gradients: {report:e}");
}

/// Seeded dL/d colour, depth and alpha images.
struct Grads {
    color: splat_core::RgbImage,
    depth: splat_core::DepthImage,
    alpha: Image<f32>,
}

impl Grads {
    fn view(&self) -> ImageGrads<'_> {
        ImageGrads {
            color: Some(&self.color),
            depth: Some(&self.depth),
            alpha: Some(&self.alpha),
        }
    }
}

fn image_grads(w: u32, h: u32, seed: u64) -> Grads {
    let mut rng = fastrand::Rng::with_seed(seed);
    let n = (w * h) as usize;
    let mut r = || rng.f32() - 0.5;
    Grads {
        color: Image::from_vec(w, h, (0..n).map(|_| [r(), r(), r()]).collect()).unwrap(),
        depth: Image::from_vec(w, h, (0..n).map(|_| 0.3 * r()).collect()).unwrap(),
        alpha: Image::from_vec(w, h, (0..n).map(|_| r()).collect()).unwrap(),
    }
}

/// Gaussians whose footprint holds a stop-rule flip: their gradients legitimately differ
/// (the flipped pixel ends at a different splat on each side).
fn touching_flips(
    cloud: &GaussianCloud,
    cam: &Camera,
    opts: &RenderOptions,
    flips: &[usize],
) -> Vec<bool> {
    let region = opts
        .region
        .unwrap_or(PixelRect::full(cam.intrinsics.width, cam.intrinsics.height));
    let pixels: Vec<(i32, i32)> = flips
        .iter()
        .map(|&i| {
            let i = i as u32;
            (
                (region.x + i % region.width) as i32,
                (region.y + i / region.width) as i32,
            )
        })
        .collect();
    project_splats(cloud, cam, opts)
        .unwrap()
        .iter()
        .map(|s| {
            s.is_some_and(|s| {
                let [x0, y0, x1, y1] = s.footprint;
                pixels
                    .iter()
                    .any(|&(x, y)| x >= x0 && x <= x1 && y >= y0 && y <= y1)
            })
        })
        .collect()
}

/// Worst relative L2 difference over the gradient groups (means, log-scales, rotations,
/// opacity, colour, 2D-centre norm; pose when nothing is skipped), leaving out the Gaussians
/// `skip` marks; asserts visibility agrees.
fn gradient_parity(cpu: &Gradients, gpu: &Gradients, skip: &[bool]) -> f64 {
    assert_eq!(cpu.visible, gpu.visible, "visibility");
    let rel = |a: Vec<f32>, b: Vec<f32>| {
        let per = a.len() / skip.len().max(1);
        let kept = |i: usize| per == 0 || !skip[i / per];
        let num: f64 = a
            .iter()
            .zip(&b)
            .enumerate()
            .filter(|(i, _)| kept(*i))
            .map(|(_, (x, y))| f64::from(x - y).powi(2))
            .sum();
        let den: f64 = a
            .iter()
            .enumerate()
            .filter(|(i, _)| kept(*i))
            .map(|(_, x)| f64::from(*x).powi(2))
            .sum();
        (num / den.max(1e-30)).sqrt()
    };
    let v3 = |v: &[Vec3]| v.iter().flat_map(|x| x.to_array()).collect::<Vec<f32>>();
    let groups = [
        ("means", rel(v3(&cpu.means), v3(&gpu.means))),
        ("log_scales", rel(v3(&cpu.log_scales), v3(&gpu.log_scales))),
        (
            "rotations",
            rel(
                cpu.rotations.iter().flat_map(|q| q.to_array()).collect(),
                gpu.rotations.iter().flat_map(|q| q.to_array()).collect(),
            ),
        ),
        (
            "opacity",
            rel(cpu.opacity_logits.clone(), gpu.opacity_logits.clone()),
        ),
        ("sh_dc", rel(v3(&cpu.sh_dc), v3(&gpu.sh_dc))),
        (
            "mean2d_norm",
            rel(cpu.mean2d_norm.clone(), gpu.mean2d_norm.clone()),
        ),
    ];
    let pose = {
        let (c, g) = (cpu.pose.to_array(), gpu.pose.to_array());
        let num: f64 = c.iter().zip(&g).map(|(x, y)| (x - y).powi(2)).sum();
        (num / c.iter().map(|x| x * x).sum::<f64>().max(1e-30)).sqrt()
    };
    let skipped = skip.iter().filter(|s| **s).count();
    eprintln!("pose: relative L2 difference {pose:e} ({skipped} Gaussians skipped elsewhere)");
    // The pose sums every Gaussian, skipped ones included: a flip moves it by its share.
    let groups: Vec<(&str, f64)> = groups
        .into_iter()
        .chain((skipped == 0).then_some(("pose", pose)))
        .collect();
    eprintln!("relative L2 differences: {groups:?}");
    groups.iter().map(|g| g.1).fold(0.0, f64::max)
}

#[test]
fn gpu_gradients_match_the_cpu_reference() {
    let what = "backward";
    let mut gpu = gpu();
    let cam = camera();
    let base = RenderOptions {
        background: [0.3, 0.1, 0.2],
        ..RenderOptions::default()
    };
    let mask = Mask::from_vec(320, 240, (0..320 * 240).map(|i| i % 5 != 0).collect()).unwrap();
    let region = PixelRect {
        x: 40,
        y: 30,
        width: 190,
        height: 170,
    };
    let cases = [
        ("scene", base),
        (
            "mask",
            RenderOptions {
                mask: Some(&mask),
                ..base
            },
        ),
        (
            "region",
            RenderOptions {
                region: Some(region),
                ..base
            },
        ),
        ("huge", base),
    ];
    for (i, (case, opts)) in cases.iter().enumerate() {
        let mut cloud = if *case == "huge" {
            // Few Gaussians, each covering most of the image.
            let mut c = scene(300, 20 + i as u64);
            c.log_scales.iter_mut().for_each(|s| *s += Vec3::splat(2.5));
            c
        } else {
            scene(2500, 20 + i as u64)
        };
        // The scene's huge and tiny Gaussians are isotropic, whose rotation gradient is zero
        // up to rounding noise on either side; stretch them so every rotation gradient means
        // something.
        for (j, s) in cloud.log_scales.iter_mut().enumerate() {
            if j % 11 < 2 {
                *s += Vec3::new(0.0, -0.3, -0.6);
            }
        }
        let cpu = CpuRasterizer.render(&cloud, &cam, opts).unwrap();
        let g = gpu.render(&cloud, &cam, opts).unwrap();
        let (w, h) = cpu.color.size();
        let grads = image_grads(w, h, 30 + i as u64);
        let cg = CpuRasterizer.backward(&cpu, &cloud, &grads.view()).unwrap();
        let gg = gpu.backward(&g, &cloud, &grads.view()).unwrap();
        let skip = touching_flips(&cloud, &cam, opts, &stop_rule_flips(&cpu, &g));
        let skipped = skip.iter().filter(|s| **s).count();
        // Flips are rare pixels (asserted above), but in a dense scene dozens of footprints
        // cover each; most Gaussians must still be compared.
        assert!(
            skipped * 2 <= g.stats.visible,
            "{what} / {case}: {skipped} of {} Gaussians touch stop-rule flips",
            g.stats.visible
        );
        let worst = gradient_parity(&cg, &gg, &skip);
        eprintln!("{what} / {case}: worst relative L2 difference {worst:e}");
        // f32 sums in different orders (per-tile trees, then the tiles in emission order,
        // against splat-core's lane sums) over a few thousand fragments per Gaussian.
        // Measured on lavapipe: ≤ 9.8e-6 for every group and case (the region case; 1.7e-6
        // for the huge Gaussians).
        assert!(worst < 1e-4, "{what} / {case}: {worst:e}");
    }
}

/// The gradient sums do not depend on the order the GPU runs its tiles in: repeated backward
/// passes of one render agree bit for bit (whole view and a masked render), so optimisations
/// on the GPU repeat as they do on the CPU.
#[test]
fn gpu_gradients_repeat_bit_for_bit() {
    let mut gpu = gpu();
    let cam = camera();
    let mask = Mask::from_vec(320, 240, (0..320 * 240).map(|i| i % 7 != 0).collect()).unwrap();
    for (case, opts) in [
        ("scene", RenderOptions::default()),
        (
            "mask",
            RenderOptions {
                mask: Some(&mask),
                ..RenderOptions::default()
            },
        ),
    ] {
        let cloud = scene(2500, 50);
        let view = gpu.render(&cloud, &cam, &opts).unwrap();
        let grads = image_grads(320, 240, 51);
        let first = gpu.backward(&view, &cloud, &grads.view()).unwrap();
        let bits = |g: &Gradients| -> Vec<u32> {
            let v3 = |v: &[Vec3]| v.iter().flat_map(|x| x.to_array()).collect::<Vec<_>>();
            let mut all = v3(&g.means);
            all.extend(v3(&g.log_scales));
            all.extend(v3(&g.sh_dc));
            all.extend(g.rotations.iter().flat_map(|q| q.to_array()));
            all.extend(&g.opacity_logits);
            all.iter().map(|x| x.to_bits()).collect()
        };
        for repeat in 1..5 {
            let again = gpu.backward(&view, &cloud, &grads.view()).unwrap();
            let differ = bits(&first)
                .iter()
                .zip(bits(&again))
                .filter(|(a, b)| **a != *b)
                .count();
            assert_eq!(
                differ, 0,
                "{case}: repeat {repeat}: {differ} gradient entries differ"
            );
            assert_eq!(
                first.pose, again.pose,
                "{case}: repeat {repeat}: pose gradient"
            );
        }
    }
}

#[test]
fn buffers_persist_across_optimisation_steps() {
    let mut gpu = gpu();
    let (mut cloud, cam) = (scene(2000, 40), camera());
    let grads = image_grads(320, 240, 41);
    let mut sizes = Vec::new();
    for step in 0..4 {
        let view = gpu.render(&cloud, &cam, &RenderOptions::default()).unwrap();
        let g = gpu.backward(&view, &cloud, &grads.view()).unwrap();
        // A small step, as an optimiser would take: the scene changes a little.
        for (m, d) in cloud.means.iter_mut().zip(&g.means) {
            *m -= 1e-4 * *d;
        }
        sizes.push(gpu.allocated_bytes());
        eprintln!("step {step}: {} bytes allocated", sizes[step]);
    }
    assert!(sizes[0] > 0);
    assert!(sizes.windows(2).all(|w| w[0] == w[1]), "{sizes:?}");
}

#[test]
fn backward_refuses_views_it_did_not_render_last() {
    let mut gpu = gpu();
    let (cloud, cam) = (scene(500, 50), camera());
    let opts = RenderOptions::default();
    let grads = image_grads(320, 240, 51);
    let first = gpu.render(&cloud, &cam, &opts).unwrap();
    let _second = gpu.render(&cloud, &cam, &opts).unwrap();
    let e = gpu.backward(&first, &cloud, &grads.view()).unwrap_err();
    assert!(e.to_string().contains("latest render"), "{e}");
    let cpu = CpuRasterizer.render(&cloud, &cam, &opts).unwrap();
    assert!(gpu.backward(&cpu, &cloud, &grads.view()).is_err());
    let e = first.backward(&cloud, &grads.view()).unwrap_err();
    assert!(e.to_string().contains("another backend"), "{e}");
    // Wrong sizes are input errors, as on the CPU.
    let view = gpu.render(&cloud, &cam, &opts).unwrap();
    let small = image_grads(32, 24, 52);
    assert!(gpu.backward(&view, &cloud, &small.view()).is_err());
    assert!(gpu.backward(&view, &scene(10, 1), &grads.view()).is_err());
}
