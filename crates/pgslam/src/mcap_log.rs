//! `--log FILE.mcap`: the run as an MCAP log that Foxglove opens with no extension.
//!
//! Every message is JSON against a JSON schema named after one of Foxglove's well-known
//! schemas (`foxglove.RawImage`, …): the schemas here carry the fields pgslam writes, with the
//! well-known names and types, and byte fields as base64 strings (`contentEncoding`), which is
//! how Foxglove reads JSON-encoded images and point clouds.
//!
//! | topic | schema | what | when |
//! |---|---|---|---|
//! | `/camera/rgb` | `foxglove.CompressedImage` (PNG) | the input colour | every frame |
//! | `/camera/depth` | `foxglove.RawImage` (`16UC1`, mm) | the input depth | every frame |
//! | `/camera/dynamic_mask` | `foxglove.RawImage` (`mono8`, 255 dynamic) | the frame's dynamic pixels | frames with a mask source |
//! | `/camera/model_view` | `foxglove.CompressedImage` (PNG) | background + items rendered at the estimated pose | every tracked frame |
//! | `/tf` | `foxglove.FrameTransform` | `world` → `camera`, the estimated `world_from_camera` | every frame with a pose |
//! | `/camera/trajectory` | `foxglove.PosesInFrame` | the online poses so far, in `world` | every frame with a pose |
//! | `/map/background` | `foxglove.PointCloud` | background Gaussian centres with colour, in `world` | every `map_every` frames and the last |
//! | `/map/foreground` | `foxglove.PointCloud` | rigid items' Gaussian centres at the frame's time | every frame with an item |
//! | `/people/skeletons` | `foxglove.SceneUpdate` | detected people as 3-D COCO skeletons (keypoints on depth) and their root (mid-hip) trajectories, in `world` | frames the detector ran |
//!
//! Images are at the processing resolution. Messages are stamped (log and publish time) with
//! the frame's timestamp. Each frame ends a chunk that is flushed to disk, so a log of a run
//! still going can be read up to its last frame (linearly: the index comes at the end).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use base64::Engine as _;
use serde_json::{Value, json};
use splat_core::gaussians::SH_C0;
use splat_core::{Frame, GaussianCloud, Mask, Pose};

use crate::{Error, FrameReport, Pipeline, Result};

/// The topics, their schemas, in the order they are registered.
const TOPICS: [(&str, &str); 9] = [
    ("/camera/rgb", "foxglove.CompressedImage"),
    ("/camera/depth", "foxglove.RawImage"),
    ("/camera/dynamic_mask", "foxglove.RawImage"),
    ("/camera/model_view", "foxglove.CompressedImage"),
    ("/tf", "foxglove.FrameTransform"),
    ("/camera/trajectory", "foxglove.PosesInFrame"),
    ("/map/background", "foxglove.PointCloud"),
    ("/map/foreground", "foxglove.PointCloud"),
    ("/people/skeletons", "foxglove.SceneUpdate"),
];

/// The COCO skeleton's bones, as keypoint index pairs.
const BONES: [(usize, usize); 16] = [
    (5, 7),
    (7, 9),
    (6, 8),
    (8, 10),
    (5, 6),
    (5, 11),
    (6, 12),
    (11, 12),
    (11, 13),
    (13, 15),
    (12, 14),
    (14, 16),
    (0, 1),
    (0, 2),
    (1, 3),
    (2, 4),
];
/// Keypoints below this score are left out of a skeleton.
const KEYPOINT_SCORE: f32 = 0.3;

/// An MCAP log being written.
pub struct McapLog {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: Vec<u16>,
    sequence: u32,
    frames: usize,
    /// Background point clouds every this many frames.
    map_every: usize,
    /// Each person's root positions so far, by track id.
    roots: BTreeMap<u32, Vec<glam::DVec3>>,
}

impl McapLog {
    /// Creates `path` (replacing a file there) with the schemas and channels of every topic;
    /// the background map is logged every `map_every` frames (≥ 1).
    ///
    /// # Errors
    /// [`Error::Io`] naming the file.
    pub fn create(path: &Path, map_every: usize) -> Result<Self> {
        let file = File::create(path).map_err(|source| io(path, source))?;
        let mut writer = mcap::WriteOptions::new()
            .library(concat!("pgslam ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| mcap_error(path, e))?;
        let mut schemas = BTreeMap::new();
        let mut channels = Vec::new();
        for (topic, name) in TOPICS {
            let schema = match schemas.get(name) {
                Some(&id) => id,
                None => {
                    let text = schema(name).to_string();
                    let id = writer
                        .add_schema(name, "jsonschema", text.as_bytes())
                        .map_err(|e| mcap_error(path, e))?;
                    schemas.insert(name, id);
                    id
                }
            };
            channels.push(
                writer
                    .add_channel(schema, topic, "json", &BTreeMap::new())
                    .map_err(|e| mcap_error(path, e))?,
            );
        }
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            channels,
            sequence: 0,
            frames: 0,
            map_every: map_every.max(1),
            roots: BTreeMap::new(),
        })
    }

    /// Logs one processed frame: `frame` as the pipeline received it, what the pipeline made of
    /// it, and `report`.
    ///
    /// # Errors
    /// A render error (the model view), or [`Error::Io`] naming the log.
    pub fn log_frame(
        &mut self,
        frame: &Frame,
        pipeline: &mut Pipeline,
        report: &FrameReport,
    ) -> Result<()> {
        let frame = pipeline.at_processing_resolution(frame);
        let t = frame.timestamp_s;
        let stamp = time(t);
        self.put(
            0,
            t,
            &compressed_image(&stamp, &crate::png::encode_rgb(&frame.rgb)),
        )?;
        self.put(1, t, &depth_image(&stamp, &frame))?;
        if let Some(mask) = pipeline.latest_dynamic_mask() {
            let msg = mask_image(&stamp, mask);
            self.put(2, t, &msg)?;
        }
        if let Some(pose) = report.pose {
            if report.tracked {
                let view = pipeline.render_scene(t, pose, &frame.intrinsics)?;
                self.put(
                    3,
                    t,
                    &compressed_image(&stamp, &crate::png::encode_rgb(&view.color)),
                )?;
            }
            self.put(4, t, &frame_transform(&stamp, &pose))?;
            let poses: Vec<Value> = pipeline.trajectory().poses.iter().map(pose_json).collect();
            self.put(
                5,
                t,
                &json!({ "timestamp": stamp, "frame_id": "world", "poses": poses }),
            )?;
            let people = people_update(&stamp, &frame, &pose, pipeline, &mut self.roots);
            if let Some(msg) = people {
                self.put(8, t, &msg)?;
            }
        }
        if self.frames % self.map_every == 0 {
            self.put(6, t, &point_cloud(&stamp, &pipeline.background()))?;
        }
        let items = pipeline.scene_items_at(t);
        if !items.is_empty() {
            self.put(7, t, &point_cloud(&stamp, &items))?;
        }
        self.frames += 1;
        // A finished chunk per frame: what is on disk can be read while the run goes on.
        self.writer.flush().map_err(|e| mcap_error(&self.path, e))
    }

    /// Logs the final background map (with the corrections of the whole run) and writes the
    /// summary and index.
    ///
    /// # Errors
    /// [`Error::Io`] naming the log.
    pub fn finish(mut self, pipeline: &Pipeline) -> Result<()> {
        if let Some(&t) = pipeline.trajectory().timestamps.last() {
            self.put(6, t, &point_cloud(&time(t), &pipeline.background()))?;
        }
        self.writer
            .finish()
            .map(drop)
            .map_err(|e| mcap_error(&self.path, e))
    }

    fn put(&mut self, topic: usize, t_s: f64, message: &Value) -> Result<()> {
        let ns = nanoseconds(t_s);
        self.sequence += 1;
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[topic],
            sequence: self.sequence,
            log_time: ns,
            publish_time: ns,
        };
        let bytes = serde_json::to_vec(message).expect("a JSON value serialises");
        self.writer
            .write_to_known_channel(&header, &bytes)
            .map_err(|e| mcap_error(&self.path, e))
    }
}

fn io(path: &Path, source: std::io::Error) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn mcap_error(path: &Path, e: mcap::McapError) -> Error {
    io(path, std::io::Error::other(e))
}

fn base64(bytes: &[u8]) -> String {
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

/// A timestamp as MCAP's and Foxglove's nanoseconds (times before 0 are clamped to it).
fn nanoseconds(t_s: f64) -> u64 {
    (t_s.max(0.0) * 1e9).round() as u64
}

fn time(t_s: f64) -> Value {
    let ns = nanoseconds(t_s);
    json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 })
}

fn vec3(v: glam::DVec3) -> Value {
    json!({ "x": v.x, "y": v.y, "z": v.z })
}

fn pose_json(p: &Pose) -> Value {
    let q = p.rotation;
    json!({
        "position": vec3(p.translation),
        "orientation": { "x": q.x, "y": q.y, "z": q.z, "w": q.w },
    })
}

fn compressed_image(stamp: &Value, png: &[u8]) -> Value {
    json!({ "timestamp": stamp, "frame_id": "camera", "format": "png", "data": base64(png) })
}

fn raw_image(stamp: &Value, (w, h): (u32, u32), encoding: &str, step: u32, data: &[u8]) -> Value {
    json!({
        "timestamp": stamp, "frame_id": "camera", "width": w, "height": h,
        "encoding": encoding, "step": step, "data": base64(data),
    })
}

fn depth_image(stamp: &Value, frame: &Frame) -> Value {
    let (w, h) = frame.depth.size();
    let mut data = Vec::with_capacity((w * h * 2) as usize);
    for y in 0..h {
        for x in 0..w {
            let d = *frame.depth.get(x, y);
            let mm = if d.is_finite() && d > 0.0 {
                (d * 1000.0).round().min(f32::from(u16::MAX)) as u16
            } else {
                0
            };
            data.extend_from_slice(&mm.to_le_bytes());
        }
    }
    raw_image(stamp, (w, h), "16UC1", 2 * w, &data)
}

fn mask_image(stamp: &Value, mask: &Mask) -> Value {
    let img = crate::png::mask_to_gray8(mask);
    raw_image(stamp, mask.size(), "mono8", mask.size().0, img.as_raw())
}

fn frame_transform(stamp: &Value, pose: &Pose) -> Value {
    let q = pose.rotation;
    json!({
        "timestamp": stamp, "parent_frame_id": "world", "child_frame_id": "camera",
        "translation": vec3(pose.translation),
        "rotation": { "x": q.x, "y": q.y, "z": q.z, "w": q.w },
    })
}

/// Gaussian centres with their base colour: x, y, z as float32, red, green, blue as uint8.
fn point_cloud(stamp: &Value, cloud: &GaussianCloud) -> Value {
    let mut data = Vec::with_capacity(cloud.len() * 16);
    for (m, dc) in cloud.means.iter().zip(&cloud.sh_dc) {
        for c in m.to_array() {
            data.extend_from_slice(&c.to_le_bytes());
        }
        let rgb = (glam::Vec3::splat(0.5) + SH_C0 * *dc).clamp(glam::Vec3::ZERO, glam::Vec3::ONE);
        data.extend(rgb.to_array().map(|c| (c * 255.0).round() as u8));
        data.push(255);
    }
    let field =
        |name: &str, offset: u32, ty: u32| json!({ "name": name, "offset": offset, "type": ty });
    // Foxglove's NumericType: 1 = UINT8, 7 = FLOAT32.
    json!({
        "timestamp": stamp, "frame_id": "world", "pose": pose_json(&Pose::IDENTITY),
        "point_stride": 16,
        "fields": [field("x", 0, 7), field("y", 4, 7), field("z", 8, 7),
                   field("red", 12, 1), field("green", 13, 1), field("blue", 14, 1), field("alpha", 15, 1)],
        "data": base64(&data),
    })
}

/// The latest detection's people as 3-D skeletons in the world frame (keypoints lifted with
/// the depth under them) and each one's root (mid-hip) trajectory so far; `None` when the
/// detector did not run on this frame.
fn people_update(
    stamp: &Value,
    frame: &Frame,
    pose: &Pose,
    pipeline: &Pipeline,
    roots: &mut BTreeMap<u32, Vec<glam::DVec3>>,
) -> Option<Value> {
    let people = pipeline.latest_people()?;
    let mut entities = Vec::new();
    for person in people {
        let lifted: Vec<Option<glam::DVec3>> = person
            .keypoints
            .iter()
            .map(|k| {
                (k[2] >= KEYPOINT_SCORE)
                    .then(|| lift(frame, k[0], k[1]))
                    .flatten()
                    .map(|p| pose.transform_point(p))
            })
            .collect();
        let mut points = Vec::new();
        for (a, b) in BONES {
            if let (Some(pa), Some(pb)) = (lifted[a], lifted[b]) {
                points.extend([vec3(pa), vec3(pb)]);
            }
        }
        let trail = roots.entry(person.id).or_default();
        if let (Some(l), Some(r)) = (lifted[11], lifted[12]) {
            trail.push((l + r) / 2.0);
        }
        let colour = json!({ "r": 1.0, "g": 0.4, "b": 0.1, "a": 1.0 });
        let line = |ty: u32, points: Vec<Value>| {
            json!({
                "type": ty, "pose": pose_json(&Pose::IDENTITY), "thickness": 3.0,
                "scale_invariant": true, "points": points, "color": colour,
                "colors": [], "indices": [],
            })
        };
        // LINE_LIST (2) for the bones, LINE_STRIP (0) for the root trajectory.
        let lines = vec![
            line(2, points),
            line(0, trail.iter().copied().map(vec3).collect()),
        ];
        entities.push(json!({
            "timestamp": stamp, "frame_id": "world", "id": format!("person-{}", person.id),
            "lifetime": { "sec": 0, "nsec": 0 }, "frame_locked": false,
            "metadata": [], "lines": lines,
            // The primitives a skeleton does not use: SceneEntity lists all as required.
            "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "triangles": [],
            "texts": [], "models": [],
        }));
    }
    Some(json!({
        "deletions": [{ "timestamp": stamp, "type": 1, "id": "" }],
        "entities": entities,
    }))
}

/// The camera-frame point under pixel (x, y): the median valid depth of its 5×5 block, since a
/// keypoint on a limb's edge often falls on the background or a hole.
fn lift(frame: &Frame, x: f32, y: f32) -> Option<glam::DVec3> {
    let k = frame.intrinsics;
    let (px, py) = (x.round() as i64, y.round() as i64);
    let mut depths: Vec<f32> = (-2..=2)
        .flat_map(|dy| (-2..=2).map(move |dx| (px + dx, py + dy)))
        .filter(|&(u, v)| u >= 0 && v >= 0 && u < i64::from(k.width) && v < i64::from(k.height))
        .map(|(u, v)| *frame.depth.get(u as u32, v as u32))
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect();
    if depths.is_empty() {
        return None;
    }
    let mid = depths.len() / 2;
    let z = *depths.select_nth_unstable_by(mid, f32::total_cmp).1;
    Some(glam::DVec3::new(
        f64::from((x - k.cx) / k.fx * z),
        f64::from((y - k.cy) / k.fy * z),
        f64::from(z),
    ))
}

/// The JSON schema of a well-known Foxglove schema, with the fields pgslam writes.
fn schema(name: &str) -> Value {
    let number = json!({ "type": "number" });
    let integer = json!({ "type": "integer", "minimum": 0 });
    let string = json!({ "type": "string" });
    let bytes = json!({ "type": "string", "contentEncoding": "base64" });
    let object = |title: &str, fields: &[(&str, &Value)]| {
        let properties: serde_json::Map<String, Value> = fields
            .iter()
            .map(|(k, v)| ((*k).to_string(), (*v).clone()))
            .collect();
        let required: Vec<&str> = fields.iter().map(|(k, _)| *k).collect();
        json!({ "title": title, "type": "object", "properties": properties, "required": required })
    };
    let array = |items: &Value| json!({ "type": "array", "items": items });
    let time = object("time", &[("sec", &integer), ("nsec", &integer)]);
    let vector = object(
        "foxglove.Vector3",
        &[("x", &number), ("y", &number), ("z", &number)],
    );
    let point = object(
        "foxglove.Point3",
        &[("x", &number), ("y", &number), ("z", &number)],
    );
    let quaternion = object(
        "foxglove.Quaternion",
        &[
            ("x", &number),
            ("y", &number),
            ("z", &number),
            ("w", &number),
        ],
    );
    let colour = object(
        "foxglove.Color",
        &[
            ("r", &number),
            ("g", &number),
            ("b", &number),
            ("a", &number),
        ],
    );
    let pose = object(
        "foxglove.Pose",
        &[("position", &vector), ("orientation", &quaternion)],
    );
    let boolean = json!({ "type": "boolean" });
    let mut s = match name {
        "foxglove.CompressedImage" => object(
            name,
            &[
                ("timestamp", &time),
                ("frame_id", &string),
                ("data", &bytes),
                ("format", &string),
            ],
        ),
        "foxglove.RawImage" => object(
            name,
            &[
                ("timestamp", &time),
                ("frame_id", &string),
                ("width", &integer),
                ("height", &integer),
                ("encoding", &string),
                ("step", &integer),
                ("data", &bytes),
            ],
        ),
        "foxglove.FrameTransform" => object(
            name,
            &[
                ("timestamp", &time),
                ("parent_frame_id", &string),
                ("child_frame_id", &string),
                ("translation", &vector),
                ("rotation", &quaternion),
            ],
        ),
        "foxglove.PosesInFrame" => object(
            name,
            &[
                ("timestamp", &time),
                ("frame_id", &string),
                ("poses", &array(&pose)),
            ],
        ),
        "foxglove.PointCloud" => {
            let field = object(
                "foxglove.PackedElementField",
                &[("name", &string), ("offset", &integer), ("type", &integer)],
            );
            object(
                name,
                &[
                    ("timestamp", &time),
                    ("frame_id", &string),
                    ("pose", &pose),
                    ("point_stride", &integer),
                    ("fields", &array(&field)),
                    ("data", &bytes),
                ],
            )
        }
        "foxglove.SceneUpdate" => {
            let line = object(
                "foxglove.LinePrimitive",
                &[
                    ("type", &integer),
                    ("pose", &pose),
                    ("thickness", &number),
                    ("scale_invariant", &boolean),
                    ("points", &array(&point)),
                    ("color", &colour),
                    ("colors", &array(&colour)),
                    ("indices", &array(&integer)),
                ],
            );
            let duration = object(
                "duration",
                &[("sec", &json!({ "type": "integer" })), ("nsec", &integer)],
            );
            let pair = object(
                "foxglove.KeyValuePair",
                &[("key", &string), ("value", &string)],
            );
            // Primitive kinds pgslam never writes: always empty.
            let unused = json!({ "type": "array", "maxItems": 0 });
            let entity = object(
                "foxglove.SceneEntity",
                &[
                    ("timestamp", &time),
                    ("frame_id", &string),
                    ("id", &string),
                    ("lifetime", &duration),
                    ("frame_locked", &boolean),
                    ("metadata", &array(&pair)),
                    ("lines", &array(&line)),
                    ("arrows", &unused),
                    ("cubes", &unused),
                    ("spheres", &unused),
                    ("cylinders", &unused),
                    ("triangles", &unused),
                    ("texts", &unused),
                    ("models", &unused),
                ],
            );
            let deletion = object(
                "foxglove.SceneEntityDeletion",
                &[("timestamp", &time), ("type", &integer), ("id", &string)],
            );
            object(
                name,
                &[
                    ("deletions", &array(&deletion)),
                    ("entities", &array(&entity)),
                ],
            )
        }
        other => unreachable!("no schema for {other}"),
    };
    s["$schema"] = json!("https://json-schema.org/draft/2020-12/schema");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_has_a_schema_naming_all_its_fields_required() {
        for (_, name) in TOPICS {
            let s = schema(name);
            assert_eq!(s["title"], name);
            let props = s["properties"].as_object().expect("properties");
            assert_eq!(
                props.len(),
                s["required"].as_array().expect("required").len()
            );
        }
    }

    #[test]
    fn a_keypoint_is_lifted_by_the_median_depth_under_it() {
        let intrinsics = splat_core::Intrinsics {
            fx: 100.0,
            fy: 100.0,
            cx: 10.0,
            cy: 10.0,
            width: 20,
            height: 20,
        };
        let blank = |d: f32| Frame {
            timestamp_s: 0.0,
            rgb: splat_core::Image::new(20, 20, [0.0; 3]),
            depth: splat_core::Image::new(20, 20, d),
            intrinsics,
        };
        let mut frame = blank(2.0);
        // A hole and a far background pixel in the block do not move the median.
        *frame.depth.get_mut(15, 10) = 0.0;
        *frame.depth.get_mut(16, 11) = 9.0;
        let p = lift(&frame, 15.0, 10.0).expect("depth under it");
        assert!((p - glam::DVec3::new(0.1, 0.0, 2.0)).length() < 1e-6, "{p}");
        assert!(lift(&blank(0.0), 5.0, 5.0).is_none());
    }
}
