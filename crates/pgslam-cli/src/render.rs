//! `pgslam render`: images of a finished or interrupted run from its folder, without
//! re-running it, and the re-rendered keyframes' quality.

use std::path::PathBuf;

use anyhow::Context;
use pgslam::{Backend, SavedRun};
use splat_core::Pose;

/// Arguments of `pgslam render`.
#[derive(clap::Args)]
pub struct RenderArgs {
    /// The run's output folder (it needs the checkpoint.bin the run writes at its end).
    run_dir: PathBuf,
    /// Time to render, seconds (the processed frame nearest to it); needed unless --keyframes.
    #[arg(long, required_unless_present = "keyframes")]
    time: Option<f64>,
    /// PNG file to write (with --time).
    #[arg(long, requires = "time")]
    out: Option<PathBuf>,
    /// Write the foreground Gaussians (rigid items and humans) as they were at --time to this
    /// PLY file (world frame, 3DGS layout).
    #[arg(long, requires = "time", value_name = "FILE.ply")]
    ply: Option<PathBuf>,
    /// The SMPL body model (`.npz`) the run was given with `pgslam run --body`; without it the
    /// humans are posed on OpenBody.
    #[arg(long, value_name = "FILE.npz")]
    body: Option<PathBuf>,
    /// Render from this `world_from_camera` pose (tx ty tz qx qy qz qw, the TUM order) in place
    /// of the estimated camera at --time.
    #[arg(long, num_args = 7, value_names = ["TX", "TY", "TZ", "QX", "QY", "QZ", "QW"], allow_negative_numbers = true)]
    pose: Option<Vec<f64>>,
    /// Move the camera this many degrees around the point it looks at (at the view's median
    /// depth), about its own vertical axis.
    #[arg(long, allow_negative_numbers = true, value_name = "DEG")]
    orbit: Option<f64>,
    /// Render every keyframe again from its pose and print PSNR/SSIM against its input
    /// image, over all and over static pixels; also written to RUN_DIR/keyframes.json.
    #[arg(long)]
    keyframes: bool,
    /// Rendering backend, cpu or wgpu (default: the run's).
    #[arg(long)]
    backend: Option<Backend>,
}

/// Runs `pgslam render`.
pub fn run(a: &RenderArgs) -> anyhow::Result<()> {
    let mut saved = SavedRun::open(&a.run_dir, a.backend)
        .with_context(|| format!("reading the run in {}", a.run_dir.display()))?;
    if let Some(file) = &a.body {
        let body = smpl::BodyModel::load_npz(file)
            .with_context(|| format!("loading the body model {}", file.display()))?;
        saved = saved.with_body_model(std::sync::Arc::new(body));
    }
    if let (Some(t), Some(ply)) = (a.time, &a.ply) {
        let (t_frame, _) = saved.frame_at(t)?;
        let cloud = saved.foreground_at(t_frame)?;
        splat_core::ply::write_ply(ply, &cloud, splat_core::ply::PlyLayout::Standard)
            .with_context(|| format!("writing {}", ply.display()))?;
        println!(
            "wrote the foreground at {t_frame:.6} s ({} Gaussians) to {}",
            cloud.len(),
            ply.display()
        );
    }
    if let Some(t) = a.time.filter(|_| a.ply.is_none() || a.out.is_some()) {
        let out = a
            .out
            .as_ref()
            .context("--time needs --out FILE.png or --ply FILE.ply")?;
        let (t_frame, estimated) = saved.frame_at(t)?;
        let mut pose = match &a.pose {
            Some(p) => given_pose(p)?,
            None => estimated,
        };
        if let Some(deg) = a.orbit {
            let view = saved.render(t_frame, pose)?;
            let distance = pgslam::median_depth(&view)
                .context("--orbit: nothing of the map is in view to orbit around")?;
            pose = pgslam::orbit(&pose, distance, deg);
        }
        let view = saved.render(t_frame, pose)?;
        pgslam::write_rgb_png(out, &view.color)?;
        println!("rendered the scene at {t_frame:.6} s to {}", out.display());
    }
    if a.keyframes {
        let quality = saved.keyframe_quality()?;
        // Static metrics average over the keyframes that have static pixels.
        let mean = |f: fn(&pgslam::KeyframeQuality) -> Option<f64>| {
            let v: Vec<f64> = quality.iter().filter_map(f).collect();
            v.iter().sum::<f64>() / v.len().max(1) as f64
        };
        println!(
            "{} keyframes re-rendered: PSNR {:.2} dB (static {:.2} dB), SSIM {:.4} (static {:.4})",
            quality.len(),
            mean(|q| Some(q.psnr_db)),
            mean(|q| q.psnr_static_db),
            mean(|q| Some(q.ssim)),
            mean(|q| q.ssim_static)
        );
        let path = a.run_dir.join("keyframes.json");
        std::fs::write(&path, serde_json::to_string_pretty(&quality)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

fn given_pose(p: &[f64]) -> anyhow::Result<Pose> {
    let rotation = glam::DQuat::from_xyzw(p[3], p[4], p[5], p[6]);
    if !(rotation.length() > 1e-9) {
        anyhow::bail!("--pose: the quaternion (qx qy qz qw) is zero or not finite");
    }
    Ok(Pose::try_new(
        rotation.normalize(),
        glam::DVec3::new(p[0], p[1], p[2]),
    )?)
}
