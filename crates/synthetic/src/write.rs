//! Writing a synthetic sequence in TUM layout with its ground truth.

use std::io::Write as _;
use std::path::Path;

use image::{GrayImage, ImageBuffer, Luma, Rgb, RgbImage};
use splat_core::{Intrinsics, Pose};

use datasets::Trajectory;

use crate::{Error, Raster, Result, Scene, ScenePreset, SensorModel, State};

/// What to generate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SynthConfig {
    /// Scene.
    pub preset: ScenePreset,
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
            preset: ScenePreset::StaticRoom,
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
        .map_err(|e| Error::Invalid(format!("image size {}×{}: {e}", self.width, self.height)))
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
    img.save(path).map_err(|source| Error::Image {
        path: path.to_path_buf(),
        source,
    })
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    std::fs::File::create(path)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .map_err(io(path))
}

fn tum_line(t: f64, p: &Pose) -> String {
    let (q, v) = (p.rotation, p.translation);
    format!(
        "{t:.6} {:.6} {:.6} {:.6} {:.6} {:.6} {:.6} {:.6}",
        v.x, v.y, v.z, q.x, q.y, q.z, q.w
    )
}

/// A `frames`-long `preset` sequence (seed 7) of `width`×`height`, written into the system's
/// temporary folder under `<name>-<process id>` and opened as a dataset sequence: the round
/// trip the other crates' tests make. The caller removes the folder.
///
/// # Errors
/// As [`write_sequence`], or a sequence that does not open.
pub fn temporary_sequence(
    preset: ScenePreset,
    frames: usize,
    (width, height): (u32, u32),
    name: &str,
) -> Result<(std::path::PathBuf, datasets::Sequence)> {
    let dir = std::env::temp_dir().join(format!("{name}-{}", std::process::id()));
    let cfg = SynthConfig {
        preset,
        frames,
        width,
        height,
        ..SynthConfig::default()
    };
    write_sequence(&cfg, &dir, &mut |_| {})?;
    let seq = datasets::Sequence::open(&dir, &datasets::OpenOptions::default())?;
    Ok((dir, seq))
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
        return Err(Error::Invalid(format!(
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
    let mut truth = GroundTruth::new(cfg, &scene);
    let (mut holes, mut occluded, mut flow_px) = (0usize, 0usize, 0usize);
    let mut current = scene.state(0.0)?;
    let mut raster = scene.render(&k, &current);
    for i in 0..cfg.frames {
        truth.record(&scene, &current)?;
        holes += write_frame(cfg, out, current.t, &raster, &mut rng)?;
        // Flow to the next frame (the last frame has none).
        if i + 1 < cfg.frames {
            let next = scene.state((i + 1) as f64 / cfg.fps)?;
            let next_raster = scene.render(&k, &next);
            occluded += write_flow(out, &scene, &k, (current.t, &raster), (&next, &next_raster))?;
            flow_px += raster.width * raster.height;
            current = next;
            raster = next_raster;
        }
        progress(i + 1);
    }
    truth.write(out)?;
    write_metadata(cfg, &k, &scene, out)?;
    let n = (cfg.width * cfg.height) as usize;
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

/// The per-frame ground truth gathered while frames are written: image lists, the camera,
/// item and human trajectories, and the body poses.
struct GroundTruth {
    rgb_txt: String,
    depth_txt: String,
    camera: Trajectory,
    objects: String,
    humans: Vec<String>,
    poses: String,
}

impl GroundTruth {
    fn new(cfg: &SynthConfig, scene: &Scene) -> Self {
        let header = |what: &str| {
            format!(
                "# {what}\n# synthetic {:?} seed {}\n# timestamp filename\n",
                cfg.preset, cfg.seed
            )
        };
        Self {
            rgb_txt: header("color images"),
            depth_txt: header("depth maps"),
            camera: Trajectory::default(),
            objects: String::from("# timestamp id tx ty tz qx qy qz qw (world_from_object)\n"),
            humans: vec![
                String::from("# timestamp tx ty tz qx qy qz qw (root joint, world)\n");
                scene.humans.len()
            ],
            poses: String::new(),
        }
    }

    /// Records the state of one frame.
    fn record(&mut self, scene: &Scene, s: &State) -> Result<()> {
        let t = s.t;
        let name = format!("{t:.6}.png");
        self.rgb_txt += &format!("{t:.6} rgb/{name}\n");
        self.depth_txt += &format!("{t:.6} depth/{name}\n");
        self.camera.push(t, s.camera);
        for (id, p) in s.items.iter().enumerate() {
            let line = tum_line(t, p);
            let (stamp, rest) = line.split_once(' ').unwrap_or((&line, ""));
            self.objects += &format!("{stamp} {} {rest}\n", id + 1);
        }
        for (hk, p) in s.humans.iter().enumerate() {
            let root = Pose {
                rotation: glam::DQuat::from_scaled_axis(p.global_orient),
                translation: scene.body.pose(p)?.joints[0],
            };
            self.humans[hk] += &(tum_line(t, &root) + "\n");
            let line = serde_json::json!({
                "t": t, "human": hk, "betas": p.betas, "global_orient": p.global_orient.to_array(),
                "transl": p.transl.to_array(),
                "body_pose": p.body_pose.iter().map(|v| v.to_array()).collect::<Vec<_>>(),
            });
            self.poses += &format!("{line}\n");
        }
        Ok(())
    }

    /// Writes the lists and trajectories.
    fn write(&self, out: &Path) -> Result<()> {
        write_text(&out.join("rgb.txt"), &self.rgb_txt)?;
        write_text(&out.join("depth.txt"), &self.depth_txt)?;
        self.camera.write_tum(&out.join("groundtruth.txt"))?;
        write_text(&out.join("objects.txt"), &self.objects)?;
        for (hk, text) in self.humans.iter().enumerate() {
            write_text(&out.join(format!("humans_{hk}.txt")), text)?;
            if hk == 0 {
                write_text(&out.join("humans.txt"), text)?;
            }
        }
        write_text(&out.join("human_poses.jsonl"), &self.poses)
    }
}

/// Passes the exact render through the sensor model and writes colour, depth and the instance
/// mask of the frame at time `t`; returns the number of depth holes.
fn write_frame(
    cfg: &SynthConfig,
    out: &Path,
    t: f64,
    raster: &Raster,
    rng: &mut fastrand::Rng,
) -> Result<usize> {
    let name = format!("{t:.6}.png");
    let (w, h) = (cfg.width, cfg.height);
    let color = cfg.sensor.color(&raster.color, rng);
    let depth = cfg
        .sensor
        .depth(&raster.depth, &raster.color, w as usize, rng);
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
    Ok(depth.iter().filter(|d| **d == 0.0).count())
}

/// Writes the exact flow from the frame at `t` (rendered as `r0`) to the state `s1` (rendered
/// as `r1`) and its occlusion mask; returns the number of occluded pixels.
fn write_flow(
    out: &Path,
    scene: &Scene,
    k: &Intrinsics,
    (t, r0): (f64, &Raster),
    (s1, r1): (&State, &Raster),
) -> Result<usize> {
    let (w, h) = (r0.width as u32, r0.height as u32);
    let f = scene.flow(k, r0, s1, r1);
    let field = flow::FlowField::from_uv(w, h, f.uv)?;
    flow::flo::write_flo(&out.join("flow").join(format!("{t:.6}.flo")), &field)?;
    let occ = GrayImage::from_fn(w, h, |x, y| {
        Luma([if f.occluded[(y * w + x) as usize] {
            255
        } else {
            0
        }])
    });
    save(&occ, &out.join("flow").join(format!("{t:.6}_occ.png")))?;
    Ok(f.occluded.iter().filter(|o| **o).count())
}

/// Writes `classes.json`, `camera.toml` and `camera.json`.
fn write_metadata(cfg: &SynthConfig, k: &Intrinsics, scene: &Scene, out: &Path) -> Result<()> {
    let (w, h) = (cfg.width, cfg.height);
    let classes: serde_json::Map<String, serde_json::Value> = scene
        .instances()
        .iter()
        .map(|(id, c)| (id.to_string(), serde_json::json!(c)))
        .collect();
    write_text(
        &out.join("classes.json"),
        &format!("{:#}\n", serde_json::Value::Object(classes)),
    )?;
    write_text(
        &out.join("camera.toml"),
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
    write_text(&out.join("camera.json"), &format!("{camera:#}\n"))
}
