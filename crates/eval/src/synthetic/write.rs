//! Writing a synthetic sequence in TUM layout with its ground truth.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use image::{GrayImage, ImageBuffer, Luma, Rgb, RgbImage};
use splat_core::{Intrinsics, Pose};

use super::{Preset, Scene, SensorModel};
use crate::{Error, Result, Trajectory};

/// What to generate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SynthConfig {
    /// Scene.
    pub preset: Preset,
    /// Frames.
    pub frames: usize,
    /// Seed of textures, motion phases and sensor noise.
    pub seed: u64,
    /// Image size; intrinsics are a 525 px focal length at 640 × 480, scaled.
    pub width: u32,
    /// See `width`.
    pub height: u32,
    /// Frame rate (Hz).
    pub fps: f64,
    /// Sensor model.
    pub sensor: SensorModel,
}

impl Default for SynthConfig {
    fn default() -> Self {
        Self {
            preset: Preset::StaticRoom,
            frames: 300,
            seed: 7,
            width: 640,
            height: 480,
            fps: 30.0,
            sensor: SensorModel::default(),
        }
    }
}

impl SynthConfig {
    /// The pinhole camera of the sequence.
    ///
    /// # Errors
    /// A zero image size.
    pub fn intrinsics(&self) -> Result<Intrinsics> {
        let s = self.width as f32 / 640.0;
        Intrinsics::try_new(
            525.0 * s,
            525.0 * s,
            (self.width as f32 - 1.0) / 2.0,
            (self.height as f32 - 1.0) / 2.0,
            self.width,
            self.height,
        )
        .map_err(|e| Error::Degenerate(format!("image size {}×{}: {e}", self.width, self.height)))
    }
}

/// What was written.
#[derive(Clone, Debug, PartialEq)]
pub struct SynthSummary {
    /// Frames written.
    pub frames: usize,
    /// Fraction of pixels without depth, over all frames.
    pub depth_holes: f64,
    /// Fraction of pixels flagged occluded in the flow, over all flow frames.
    pub occluded: f64,
}

/// Depth PNG units per metre (TUM's).
const DEPTH_SCALE: f64 = 5000.0;

fn io(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn save<P, C>(img: &ImageBuffer<P, C>, path: &Path) -> Result<()>
where
    P: image::Pixel + image::PixelWithColorType,
    C: std::ops::Deref<Target = [P::Subpixel]>,
    [P::Subpixel]: image::EncodableLayout,
{
    img.save(path)
        .map_err(|e| io(path)(std::io::Error::other(e)))
}

fn tum_line(t: f64, p: &Pose) -> String {
    let (q, v) = (p.rotation, p.translation);
    format!(
        "{t:.6} {:.6} {:.6} {:.6} {:.6} {:.6} {:.6} {:.6}",
        v.x, v.y, v.z, q.x, q.y, q.z, q.w
    )
}

/// Generates and writes a sequence into `out` (created): `rgb/`, `depth/`, `rgb.txt`,
/// `depth.txt`, `groundtruth.txt`, `masks/` (8-bit instance ids) + `classes.json`, `flow/`
/// (`.flo` forward flow t → t+1 and `*_occ.png`, 255 = occluded or leaving), `objects.txt`,
/// `humans.txt` (root joint of human 0, TUM format; `humans_<k>.txt` for each),
/// `human_poses.jsonl`, `camera.json` and `camera.toml` (so `pgslam run` opens it).
///
/// `progress` is called with the number of frames written so far.
///
/// # Errors
/// An invalid configuration or an I/O error naming the file.
pub fn write_sequence(
    cfg: &SynthConfig,
    out: &Path,
    progress: &mut dyn FnMut(usize),
) -> Result<SynthSummary> {
    if cfg.frames == 0 || !(cfg.fps > 0.0) {
        return Err(Error::Degenerate(format!(
            "{} frames at {} Hz",
            cfg.frames, cfg.fps
        )));
    }
    let k = cfg.intrinsics()?;
    let scene = Scene::preset(cfg.preset, cfg.seed);
    for d in ["rgb", "depth", "masks", "flow"] {
        let p = out.join(d);
        std::fs::create_dir_all(&p).map_err(io(&p))?;
    }
    let mut rng = fastrand::Rng::with_seed(cfg.seed ^ 0x5EED);
    let (w, h) = (cfg.width, cfg.height);
    let n = (w * h) as usize;
    let state = |i: usize| {
        scene
            .state(i as f64 / cfg.fps)
            .map_err(|e| Error::Degenerate(format!("body model: {e}")))
    };
    let (mut rgb_txt, mut depth_txt) = (String::new(), String::new());
    let header = |what: &str| {
        format!(
            "# {what}\n# synthetic {:?} seed {}\n# timestamp filename\n",
            cfg.preset, cfg.seed
        )
    };
    rgb_txt += &header("color images");
    depth_txt += &header("depth maps");
    let mut gt = Trajectory::default();
    let mut objects = String::from("# timestamp id tx ty tz qx qy qz qw (world_from_object)\n");
    let mut humans: Vec<String> =
        vec![
            String::from("# timestamp tx ty tz qx qy qz qw (root joint, world)\n");
            scene.humans.len()
        ];
    let mut poses = String::new();
    let (mut holes, mut occluded, mut flow_px) = (0usize, 0usize, 0usize);
    let mut current = state(0)?;
    let mut raster = scene.render(&k, &current);
    for i in 0..cfg.frames {
        let t = current.t;
        let name = format!("{t:.6}.png");
        gt.push(t, current.camera);
        for (id, p) in current.items.iter().enumerate() {
            let line = tum_line(t, p);
            let (stamp, rest) = line.split_once(' ').unwrap_or((&line, ""));
            objects += &format!("{stamp} {} {rest}\n", id + 1);
        }
        for (hk, p) in current.humans.iter().enumerate() {
            let root = Pose {
                rotation: glam::DQuat::from_scaled_axis(p.global_orient),
                translation: scene
                    .body
                    .pose(p)
                    .map_err(|e| Error::Degenerate(e.to_string()))?
                    .joints[0],
            };
            humans[hk] += &(tum_line(t, &root) + "\n");
            let line = serde_json::json!({
                "t": t, "human": hk, "betas": p.betas, "global_orient": p.global_orient.to_array(),
                "transl": p.transl.to_array(),
                "body_pose": p.body_pose.iter().map(|v| v.to_array()).collect::<Vec<_>>(),
            });
            poses += &format!("{line}\n");
        }
        // Sensor model on the exact render.
        let color = cfg.sensor.color(&raster.color, &mut rng);
        let depth = cfg
            .sensor
            .depth(&raster.depth, &raster.color, w as usize, &mut rng);
        holes += depth.iter().filter(|d| **d == 0.0).count();
        let rgb = RgbImage::from_fn(w, h, |x, y| {
            let c = color[(y * w + x) as usize];
            Rgb(c.map(|v| (v * 255.0).round() as u8))
        });
        save(&rgb, &out.join("rgb").join(&name))?;
        let dimg: ImageBuffer<Luma<u16>, Vec<u16>> = ImageBuffer::from_fn(w, h, |x, y| {
            Luma([(depth[(y * w + x) as usize] * DEPTH_SCALE)
                .round()
                .min(65535.0) as u16])
        });
        save(&dimg, &out.join("depth").join(&name))?;
        let mask = GrayImage::from_fn(w, h, |x, y| {
            Luma([raster.instance[(y * w + x) as usize] as u8])
        });
        save(&mask, &out.join("masks").join(&name))?;
        rgb_txt += &format!("{t:.6} rgb/{name}\n");
        depth_txt += &format!("{t:.6} depth/{name}\n");
        // Flow to the next frame (the last frame has none).
        if i + 1 < cfg.frames {
            let next = state(i + 1)?;
            let next_raster = scene.render(&k, &next);
            let f = scene.flow(&k, &raster, &next, &next_raster);
            let field = flow::FlowField::from_uv(w, h, f.uv)
                .map_err(|e| Error::Degenerate(e.to_string()))?;
            let flo = out.join("flow").join(format!("{t:.6}.flo"));
            flow::flo::write_flo(&flo, &field).map_err(|e| io(&flo)(std::io::Error::other(e)))?;
            let occ = GrayImage::from_fn(w, h, |x, y| {
                Luma([if f.occluded[(y * w + x) as usize] {
                    255
                } else {
                    0
                }])
            });
            save(&occ, &out.join("flow").join(format!("{t:.6}_occ.png")))?;
            occluded += f.occluded.iter().filter(|o| **o).count();
            flow_px += n;
            current = next;
            raster = next_raster;
        }
        progress(i + 1);
    }
    let write = |name: &str, text: &str| -> Result<()> {
        let p: PathBuf = out.join(name);
        std::fs::File::create(&p)
            .and_then(|mut f| f.write_all(text.as_bytes()))
            .map_err(io(&p))
    };
    write("rgb.txt", &rgb_txt)?;
    write("depth.txt", &depth_txt)?;
    gt.write_tum(&out.join("groundtruth.txt"))?;
    write("objects.txt", &objects)?;
    for (hk, text) in humans.iter().enumerate() {
        write(&format!("humans_{hk}.txt"), text)?;
        if hk == 0 {
            write("humans.txt", text)?;
        }
    }
    write("human_poses.jsonl", &poses)?;
    let classes: serde_json::Map<String, serde_json::Value> = scene
        .instances()
        .iter()
        .map(|(id, c)| (id.to_string(), serde_json::json!(c)))
        .collect();
    write(
        "classes.json",
        &format!("{:#}\n", serde_json::Value::Object(classes)),
    )?;
    write(
        "camera.toml",
        &format!(
            "fx = {}\nfy = {}\ncx = {}\ncy = {}\nwidth = {w}\nheight = {h}\ndepth_scale = {DEPTH_SCALE}\n",
            k.fx, k.fy, k.cx, k.cy
        ),
    )?;
    let camera = serde_json::json!({
        "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy, "width": w, "height": h,
        "depth_scale": DEPTH_SCALE, "fps": cfg.fps, "preset": format!("{:?}", cfg.preset),
        "seed": cfg.seed, "sensor": cfg.sensor,
    });
    write("camera.json", &format!("{camera:#}\n"))?;
    Ok(SynthSummary {
        frames: cfg.frames,
        depth_holes: holes as f64 / (n * cfg.frames) as f64,
        occluded: if flow_px == 0 {
            0.0
        } else {
            occluded as f64 / flow_px as f64
        },
    })
}
