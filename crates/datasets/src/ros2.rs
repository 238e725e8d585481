//! ROS 2 recordings in MCAP (`ros2 bag record`'s default storage) as a frame source.
//!
//! Colour comes from a `sensor_msgs/msg/Image` (`rgb8`, `bgr8`, `rgba8`, `bgra8`, `mono8`) or
//! `sensor_msgs/msg/CompressedImage` (PNG, JPEG) topic, depth from an `Image` topic (`16UC1` or
//! `mono16` in millimetres, as REP 118 and the RealSense driver publish it; `32FC1` in metres),
//! the camera from `sensor_msgs/msg/CameraInfo` (K, and D for `plumb_bob`), all CDR-encoded.
//! Frames are stamped with the message headers' stamps (the sensor's clock, not the recorder's)
//! and colour and depth are paired as TUM's `associate.py` does.
//!
//! Opening reads the summary (the index at the file's end) and then every message of the two
//! image topics once, keeping only their stamps; a frame is read on demand from its chunk,
//! so memory does not grow with the recording's length.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use mcap::sans_io::indexed_reader::{IndexedReadEvent, IndexedReader, IndexedReaderOptions};
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader};
use splat_core::{DepthImage, Frame, Image, Intrinsics, RgbImage};

use crate::cdr::Cdr;
use crate::{Association, CameraModel, Error, FrameSource, Result, Trajectory, associate};

const IMAGE: &str = "sensor_msgs/msg/Image";
const COMPRESSED: &str = "sensor_msgs/msg/CompressedImage";
const CAMERA_INFO: &str = "sensor_msgs/msg/CameraInfo";

/// How to open a recording.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Ros2Options {
    /// The colour topic; `None`: the only image topic whose name does not contain `depth`.
    pub rgb_topic: Option<String>,
    /// The depth topic; `None`: the only `Image` topic whose name contains `depth`.
    pub depth_topic: Option<String>,
    /// A camera file (`camera.toml`) used in place of the recording's `CameraInfo`.
    pub camera_file: Option<PathBuf>,
    /// Colour–depth pairing tolerance, seconds (0.02 when `None`, TUM's default).
    pub max_difference_s: Option<f64>,
}

/// One message of an image topic: when it was logged (to find it again) and its stamp.
#[derive(Clone, Copy, Debug)]
struct Stamped {
    log_time: u64,
    stamp_s: f64,
}

/// An opened ROS 2 MCAP recording.
#[derive(Debug)]
pub struct Ros2Recording {
    path: PathBuf,
    summary: mcap::Summary,
    /// The colour and depth topics used.
    pub rgb_topic: String,
    /// See [`Self::rgb_topic`].
    pub depth_topic: String,
    /// The camera (from `CameraInfo` or the camera file).
    pub camera: CameraModel,
    /// The camera's depth correction (a camera file's `depth_distortion`).
    depth_correction: Option<crate::DepthCorrection>,
    /// The camera's vignetting (a camera file's `vignetting`).
    vignetting: Option<crate::Vignetting>,
    /// Whether the colour topic is a `CompressedImage`.
    rgb_compressed: bool,
    /// Paired (colour, depth) messages in time order.
    frames: Vec<(Stamped, Stamped)>,
    /// Colour messages without a depth partner.
    pub unpaired_rgb: usize,
}

fn bad(path: &Path, reason: impl Into<String>) -> Error {
    Error::Parse {
        path: path.to_path_buf(),
        line: 0,
        reason: reason.into(),
    }
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

impl Ros2Recording {
    /// Opens `path`.
    ///
    /// # Errors
    /// [`Error::Io`] for an unreadable file; [`Error::Parse`] naming the file for one that is
    /// not an indexed MCAP (a recording cut short: `mcap recover` fixes it), topics that cannot
    /// be chosen (listing the candidates), no camera, or no colour–depth pair.
    pub fn open(path: &Path, opts: &Ros2Options) -> Result<Self> {
        let summary = read_summary(path)?;
        let topics = |schemas: &[&str]| -> Vec<String> {
            let mut t: Vec<String> = summary
                .channels
                .values()
                .filter(|c| {
                    c.message_encoding == "cdr"
                        && c.schema
                            .as_ref()
                            .is_some_and(|s| schemas.contains(&s.name.as_str()))
                })
                .map(|c| c.topic.clone())
                .collect();
            t.sort();
            t.dedup();
            t
        };
        let images = topics(&[IMAGE, COMPRESSED]);
        let pick = |given: &Option<String>, want_depth: bool, what: &str| -> Result<String> {
            if let Some(t) = given {
                return if images.contains(t) {
                    Ok(t.clone())
                } else {
                    Err(bad(
                        path,
                        format!("has no CDR image topic {t}; its image topics: {images:?}"),
                    ))
                };
            }
            let found: Vec<&String> = images
                .iter()
                .filter(|t| t.to_ascii_lowercase().contains("depth") == want_depth)
                .collect();
            match found[..] {
                [one] => Ok(one.clone()),
                [] => Err(bad(
                    path,
                    format!("has no {what} image topic; its image topics: {images:?}"),
                )),
                _ => Err(bad(
                    path,
                    format!(
                        "has several {what} image topics, {found:?}: choose one with --{what}-topic"
                    ),
                )),
            }
        };
        let rgb_topic = pick(&opts.rgb_topic, false, "rgb")?;
        let depth_topic = pick(&opts.depth_topic, true, "depth")?;
        let schema_of = |topic: &str| {
            summary
                .channels
                .values()
                .find(|c| c.topic == topic)
                .and_then(|c| c.schema.as_ref())
                .map_or(String::new(), |s| s.name.clone())
        };
        if schema_of(&depth_topic) == COMPRESSED {
            return Err(bad(
                path,
                format!(
                    "depth topic {depth_topic} is a CompressedImage, which pgslam does not read: record the raw sensor_msgs/msg/Image depth topic"
                ),
            ));
        }
        let rgb_compressed = schema_of(&rgb_topic) == COMPRESSED;
        let mut rgb = Vec::new();
        let mut depth = Vec::new();
        // The first CameraInfo of each topic.
        let mut infos = std::collections::BTreeMap::new();
        let mut wanted = vec![rgb_topic.clone(), depth_topic.clone()];
        wanted.extend(topics(&[CAMERA_INFO]));
        let opts_all = IndexedReaderOptions::new().include_topics(wanted);
        for_each_message(path, &summary, opts_all, |topic, log_time, data| {
            let reason = |e: String| {
                bad(
                    path,
                    format!("a {topic} message at log time {log_time} ns {e}"),
                )
            };
            if topic == rgb_topic || topic == depth_topic {
                let (stamp_s, _) = Cdr::new(data)
                    .and_then(|mut c| c.header())
                    .map_err(reason)?;
                let list = if topic == rgb_topic {
                    &mut rgb
                } else {
                    &mut depth
                };
                list.push(Stamped { log_time, stamp_s });
            } else if !infos.contains_key(topic) {
                infos.insert(topic.to_string(), camera_info(data).map_err(reason)?);
            }
            Ok(())
        })?;
        let camera = match &opts.camera_file {
            Some(file) => CameraModel::read(file)?,
            None => choose_camera(path, infos, &rgb_topic)?,
        };
        rgb.sort_by(|a, b| a.stamp_s.total_cmp(&b.stamp_s));
        depth.sort_by(|a, b| a.stamp_s.total_cmp(&b.stamp_s));
        let times = |v: &[Stamped]| v.iter().map(|s| s.stamp_s).collect::<Vec<_>>();
        let mut pairs = associate(
            &times(&rgb),
            &times(&depth),
            opts.max_difference_s.unwrap_or(0.02),
            0.0,
            Association::Tum,
        );
        pairs.sort_unstable();
        if pairs.is_empty() {
            return Err(bad(
                path,
                format!(
                    "no colour message of {rgb_topic} ({}) has a depth message of {depth_topic} ({}) within the pairing tolerance",
                    rgb.len(),
                    depth.len()
                ),
            ));
        }
        Ok(Self {
            path: path.to_path_buf(),
            summary,
            rgb_topic,
            depth_topic,
            depth_correction: camera.depth_correction(),
            vignetting: camera.vignetting_correction(),
            camera,
            rgb_compressed,
            unpaired_rgb: rgb.len() - pairs.len(),
            frames: pairs.into_iter().map(|(r, d)| (rgb[r], depth[d])).collect(),
        })
    }

    /// The message of `topic` logged at `at`, decoded by `decode`.
    fn read<T>(
        &self,
        topic: &str,
        at: Stamped,
        decode: impl Fn(&[u8]) -> std::result::Result<T, String>,
    ) -> Result<T> {
        let mut found = None;
        let opts = IndexedReaderOptions::new()
            .include_topics([topic.to_string()])
            .starting_at(at.log_time)
            .ending_before(at.log_time + 1);
        for_each_message(&self.path, &self.summary, opts, |_, _, data| {
            // Several messages may share a log time; the stamp tells this one.
            let stamp = Cdr::new(data).and_then(|mut c| c.header()).map(|h| h.0);
            if found.is_none() && stamp == Ok(at.stamp_s) {
                found = Some(decode(data));
            }
            Ok(())
        })?;
        let what = format!("the {topic} message stamped {:.6} s", at.stamp_s);
        match found {
            Some(Ok(v)) => Ok(v),
            Some(Err(e)) => Err(bad(&self.path, format!("{what} {e}"))),
            None => Err(bad(&self.path, format!("{what} is no longer there"))),
        }
    }
}

impl FrameSource for Ros2Recording {
    type Error = Error;

    fn name(&self) -> String {
        self.path.file_stem().map_or_else(
            || self.path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    }

    fn len(&self) -> usize {
        self.frames.len()
    }

    fn frame(&self, index: usize) -> Result<Frame> {
        let (rgb_at, depth_at) = self.frames[index];
        let k = self.camera.intrinsics;
        let mut rgb = self.read(&self.rgb_topic, rgb_at, |m| {
            if self.rgb_compressed {
                compressed_colour(m, &k)
            } else {
                colour_image(m, &k)
            }
        })?;
        let mut depth = self.read(&self.depth_topic, depth_at, |m| depth_image(m, &k))?;
        if let Some(c) = &self.depth_correction {
            c.apply(&mut depth);
        }
        if let Some(v) = &self.vignetting {
            v.apply(&mut rgb);
        }
        Frame::try_new(rgb_at.stamp_s, rgb, depth, k).map_err(|e| bad(&self.path, e.to_string()))
    }

    fn groundtruth(&self) -> Option<&Trajectory> {
        None
    }
}

/// The camera of the `CameraInfo` topic beside the colour topic (`/camera/color/camera_info`
/// for `/camera/color/image_raw`), else of the only one.
fn choose_camera(
    path: &Path,
    infos: std::collections::BTreeMap<String, CameraModel>,
    rgb_topic: &str,
) -> Result<CameraModel> {
    let topics: Vec<String> = infos.keys().cloned().collect();
    let beside = infos
        .iter()
        .find(|(t, _)| share_namespace(t, rgb_topic))
        .map(|(_, m)| *m);
    match (beside, infos.len()) {
        (Some(m), _) => Ok(m),
        (None, 1) => Ok(infos.into_values().next().expect("one")),
        (None, 0) => Err(bad(
            path,
            "has no sensor_msgs/msg/CameraInfo message: give the camera with --camera camera.toml",
        )),
        (None, _) => Err(bad(
            path,
            format!(
                "has several CameraInfo topics, {topics:?}, none beside {rgb_topic}: give the camera with --camera camera.toml"
            ),
        )),
    }
}

/// `/a/b/camera_info` and `/a/b/image_raw` share the namespace `/a/b`.
fn share_namespace(a: &str, b: &str) -> bool {
    let ns = |t: &str| t.rsplit_once('/').map_or("", |(n, _)| n).to_string();
    ns(a) == ns(b)
}

fn read_summary(path: &Path) -> Result<mcap::Summary> {
    let mut file = File::open(path).map_err(io(path))?;
    let mut magic = [0u8; 8];
    if file.read_exact(&mut magic).is_err() || &magic != b"\x89MCAP0\r\n" {
        return Err(bad(
            path,
            "is not an MCAP file (no MCAP magic at its start)",
        ));
    }
    file.rewind().map_err(io(path))?;
    let mut reader = SummaryReader::new();
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| bad(path, format!("is not a readable MCAP file: {e}")))? {
            SummaryReadEvent::ReadRequest(n) => {
                let got = file.read(reader.insert(n)).map_err(io(path))?;
                reader.notify_read(got);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let at = file
                    .seek(to)
                    .map_err(|e| bad(path, format!("is not a readable MCAP file: {e}")))?;
                reader.notify_seeked(at);
            }
        }
    }
    reader.finish().ok_or_else(|| {
        bad(
            path,
            "has no summary section (a recording cut short?): `mcap recover` rewrites it with one",
        )
    })
}

/// Calls `each(topic, log_time, data)` for the messages `opts` selects, in log-time order.
fn for_each_message(
    path: &Path,
    summary: &mcap::Summary,
    opts: IndexedReaderOptions,
    mut each: impl FnMut(&str, u64, &[u8]) -> Result<()>,
) -> Result<()> {
    let mut file = File::open(path).map_err(io(path))?;
    let mcap_error = |e: mcap::McapError| bad(path, format!("cannot be read: {e}"));
    let mut reader = IndexedReader::new_with_options(summary, opts).map_err(mcap_error)?;
    let mut buffer = Vec::new();
    while let Some(event) = reader.next_event() {
        match event.map_err(mcap_error)? {
            IndexedReadEvent::ReadChunkRequest { offset, length } => {
                file.seek(SeekFrom::Start(offset)).map_err(io(path))?;
                buffer.resize(length, 0);
                file.read_exact(&mut buffer).map_err(io(path))?;
                reader
                    .insert_chunk_record_data(offset, &buffer)
                    .map_err(mcap_error)?;
            }
            IndexedReadEvent::Message { header, data } => {
                let topic = summary
                    .channels
                    .get(&header.channel_id)
                    .map_or("", |c| c.topic.as_str());
                each(topic, header.log_time, data)?;
            }
        }
    }
    Ok(())
}

/// `sensor_msgs/msg/CameraInfo` as a camera model (depth in millimetres).
fn camera_info(message: &[u8]) -> std::result::Result<CameraModel, String> {
    let mut c = Cdr::new(message)?;
    c.header()?;
    let height = c.u32()?;
    let width = c.u32()?;
    let model = c.string()?;
    let d = c.f64_sequence()?;
    let k = c.f64_array::<9>()?;
    if !(k[0] > 0.0 && k[4] > 0.0) || width == 0 || height == 0 {
        return Err(format!(
            "has no usable camera (K = {k:?}, {width}×{height}): give the camera with --camera camera.toml"
        ));
    }
    let distortion = match (model.as_str(), &d[..]) {
        (_, []) => None,
        (_, d) if d.iter().all(|&v| v == 0.0) => None,
        ("plumb_bob" | "rational_polynomial", [k1, k2, p1, p2, k3, ..]) => {
            Some([*k1, *k2, *p1, *p2, *k3])
        }
        (other, _) => {
            return Err(format!(
                "has distortion model {other}, which pgslam does not undistort"
            ));
        }
    };
    Ok(CameraModel {
        intrinsics: Intrinsics {
            fx: k[0] as f32,
            fy: k[4] as f32,
            cx: k[2] as f32,
            cy: k[5] as f32,
            width,
            height,
        },
        distortion,
        depth_scale: 1000.0,
        depth_distortion: None,
        vignetting: None,
    })
}

/// An `Image` message's size, encoding and rows.
struct RawImage<'a> {
    width: u32,
    height: u32,
    encoding: String,
    big_endian: bool,
    step: usize,
    data: &'a [u8],
}

fn raw_image(message: &[u8]) -> std::result::Result<RawImage<'_>, String> {
    let mut c = Cdr::new(message)?;
    c.header()?;
    let height = c.u32()?;
    let width = c.u32()?;
    let encoding = c.string()?;
    let big_endian = c.u8()? != 0;
    let step = c.u32()? as usize;
    let data = c.bytes()?;
    if data.len() < step * height as usize {
        return Err(format!(
            "has {} data bytes for {height} rows of {step}",
            data.len()
        ));
    }
    Ok(RawImage {
        width,
        height,
        encoding,
        big_endian,
        step,
        data,
    })
}

fn check_size(width: u32, height: u32, k: &Intrinsics) -> std::result::Result<(), String> {
    if (width, height) != (k.width, k.height) {
        return Err(format!(
            "is {width}×{height}, the camera says {}×{}",
            k.width, k.height
        ));
    }
    Ok(())
}

/// `(bytes per pixel, offsets of r, g, b)` of the colour encodings.
fn colour_layout(encoding: &str) -> Option<(usize, [usize; 3])> {
    Some(match encoding {
        "rgb8" => (3, [0, 1, 2]),
        "bgr8" | "8UC3" => (3, [2, 1, 0]),
        "rgba8" => (4, [0, 1, 2]),
        "bgra8" | "8UC4" => (4, [2, 1, 0]),
        "mono8" | "8UC1" => (1, [0, 0, 0]),
        _ => return None,
    })
}

fn compressed_colour(message: &[u8], k: &Intrinsics) -> std::result::Result<RgbImage, String> {
    let mut c = Cdr::new(message)?;
    c.header()?;
    let format = c.string()?;
    let img = image::load_from_memory(c.bytes()?)
        .map_err(|e| format!("(format {format}) does not decode: {e}"))?
        .to_rgb32f();
    check_size(img.width(), img.height(), k)?;
    let (w, h) = img.dimensions();
    Ok(Image::from_vec(w, h, img.pixels().map(|p| p.0).collect()).expect("decoded size"))
}

fn colour_image(message: &[u8], k: &Intrinsics) -> std::result::Result<RgbImage, String> {
    let raw = raw_image(message)?;
    check_size(raw.width, raw.height, k)?;
    let (bpp, [r, g, b]) = colour_layout(&raw.encoding).ok_or_else(|| {
        format!(
            "has colour encoding {}: rgb8, bgr8, rgba8, bgra8 or mono8",
            raw.encoding
        )
    })?;
    let mut out = Vec::with_capacity((raw.width * raw.height) as usize);
    for y in 0..raw.height as usize {
        let row = &raw.data[y * raw.step..];
        for x in 0..raw.width as usize {
            let p = &row[x * bpp..];
            out.push([r, g, b].map(|o| f32::from(p[o]) / 255.0));
        }
    }
    Ok(Image::from_vec(raw.width, raw.height, out).expect("sized"))
}

fn depth_image(message: &[u8], k: &Intrinsics) -> std::result::Result<DepthImage, String> {
    let raw = raw_image(message)?;
    check_size(raw.width, raw.height, k)?;
    let (bytes, scale): (usize, Option<f32>) = match raw.encoding.as_str() {
        "16UC1" | "mono16" => (2, Some(1000.0)),
        "32FC1" => (4, None),
        other => {
            return Err(format!(
                "has depth encoding {other}: 16UC1/mono16 (millimetres) or 32FC1 (metres)"
            ));
        }
    };
    let mut out = Vec::with_capacity((raw.width * raw.height) as usize);
    for y in 0..raw.height as usize {
        let row = &raw.data[y * raw.step..];
        for x in 0..raw.width as usize {
            let mut b = [0u8; 4];
            b[..bytes].copy_from_slice(&row[x * bytes..(x + 1) * bytes]);
            if raw.big_endian {
                b[..bytes].reverse();
            }
            let d = match scale {
                Some(s) => f32::from(u16::from_le_bytes([b[0], b[1]])) / s,
                None => f32::from_le_bytes(b),
            };
            // NaN and ±inf mark missing depth in 32FC1; 0 everywhere else.
            out.push(if d.is_finite() && d > 0.0 { d } else { 0.0 });
        }
    }
    Ok(Image::from_vec(raw.width, raw.height, out).expect("sized"))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A little-endian CDR message builder.
    #[derive(Default)]
    struct Msg(Vec<u8>);

    impl Msg {
        fn new() -> Self {
            Self(Vec::new())
        }
        fn pad(&mut self, n: usize) {
            while self.0.len() % n != 0 {
                self.0.push(0);
            }
        }
        fn u32(mut self, v: u32) -> Self {
            self.pad(4);
            self.0.extend(v.to_le_bytes());
            self
        }
        fn u8(mut self, v: u8) -> Self {
            self.0.push(v);
            self
        }
        fn f64(mut self, v: f64) -> Self {
            self.pad(8);
            self.0.extend(v.to_le_bytes());
            self
        }
        fn string(self, s: &str) -> Self {
            let mut m = self.u32(s.len() as u32 + 1);
            m.0.extend(s.as_bytes());
            m.0.push(0);
            m
        }
        fn bytes(self, b: &[u8]) -> Self {
            let mut m = self.u32(b.len() as u32);
            m.0.extend(b);
            m
        }
        fn header(self, t: f64) -> Self {
            self.u32(t.trunc() as u32)
                .u32((t.fract() * 1e9).round() as u32)
                .string("cam")
        }
        fn done(self) -> Vec<u8> {
            let mut out = vec![0, 1, 0, 0];
            out.extend(self.0);
            out
        }
    }

    fn image(t: f64, encoding: &str, bpp: u32, data: &[u8]) -> Vec<u8> {
        Msg::new()
            .header(t)
            .u32(2)
            .u32(3)
            .string(encoding)
            .u8(0)
            .u32(3 * bpp)
            .bytes(data)
            .done()
    }

    fn info(t: f64) -> Vec<u8> {
        let mut m = Msg::new()
            .header(t)
            .u32(2)
            .u32(3)
            .string("plumb_bob")
            .u32(0);
        for v in [2.0, 0.0, 1.5, 0.0, 2.0, 1.0, 0.0, 0.0, 1.0] {
            m = m.f64(v);
        }
        m.done()
    }

    /// A recording of `messages` (topic, schema, CDR bytes, log time ns).
    fn write(name: &str, messages: &[(&str, &str, Vec<u8>, u64)]) -> PathBuf {
        let path =
            std::env::temp_dir().join(format!("pgslam-ros2-{}-{name}.mcap", std::process::id()));
        let mut w =
            mcap::Writer::new(std::io::BufWriter::new(File::create(&path).unwrap())).unwrap();
        let mut channels = std::collections::BTreeMap::new();
        for (seq, (topic, schema, data, t)) in messages.iter().enumerate() {
            let channel = *channels.entry(*topic).or_insert_with(|| {
                let s = w.add_schema(schema, "ros2msg", b"").unwrap();
                w.add_channel(s, topic, "cdr", &Default::default()).unwrap()
            });
            let header = mcap::records::MessageHeader {
                channel_id: channel,
                sequence: seq as u32,
                log_time: *t,
                publish_time: *t,
            };
            w.write_to_known_channel(&header, data).unwrap();
        }
        w.finish().unwrap();
        path
    }

    fn frame_messages(t: f64) -> Vec<(&'static str, &'static str, Vec<u8>, u64)> {
        let ns = (t * 1e9) as u64;
        let rgb: Vec<u8> = (0..18).collect();
        let depth: Vec<u8> = [1000u16, 0, 2000, 1500, 500, 65535]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        vec![
            ("/cam/color/camera_info", CAMERA_INFO, info(t), ns),
            ("/cam/color/image_raw", IMAGE, image(t, "bgr8", 3, &rgb), ns),
            (
                "/cam/depth/image_raw",
                IMAGE,
                image(t + 0.001, "16UC1", 2, &depth),
                ns + 1_000_000,
            ),
        ]
    }

    #[test]
    fn frames_come_from_the_topics_and_the_camera_info() {
        let mut messages = frame_messages(10.0);
        messages.extend(frame_messages(10.5));
        let path = write("ok", &messages);
        let rec = Ros2Recording::open(&path, &Ros2Options::default()).unwrap();
        assert_eq!(rec.len(), 2);
        assert_eq!(
            (rec.camera.intrinsics.fx, rec.camera.intrinsics.cx),
            (2.0, 1.5)
        );
        let f = rec.frame(1).unwrap();
        assert!((f.timestamp_s - 10.5).abs() < 1e-9);
        // bgr8: the first pixel's bytes are (0, 1, 2) = (b, g, r).
        assert_eq!(*f.rgb.get(0, 0), [2.0 / 255.0, 1.0 / 255.0, 0.0]);
        assert_eq!(*f.depth.get(0, 0), 1.0);
        assert_eq!(*f.depth.get(1, 0), 0.0);
        assert!((f.depth.get(2, 1) - 65.535).abs() < 1e-6);
    }

    #[test]
    fn bad_recordings_are_errors_that_say_what_is_wrong() {
        let err = |path: &Path, opts: &Ros2Options| {
            Ros2Recording::open(path, opts).unwrap_err().to_string()
        };
        let messages = frame_messages(1.0);
        let no_info = write("noinfo", &messages[1..]);
        assert!(err(&no_info, &Ros2Options::default()).contains("no sensor_msgs/msg/CameraInfo"));
        let no_depth = write("nodepth", &messages[..2]);
        assert!(err(&no_depth, &Ros2Options::default()).contains("no depth image topic"));
        let opts = Ros2Options {
            rgb_topic: Some("/nope".into()),
            ..Ros2Options::default()
        };
        let good = write("good", &messages);
        assert!(err(&good, &opts).contains("no CDR image topic /nope"));
        // Cut short: no summary.
        let bytes = std::fs::read(&good).unwrap();
        let cut = good.with_extension("cut.mcap");
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let e = err(&cut, &Ros2Options::default());
        assert!(e.contains(&cut.display().to_string()), "{e}");
        std::fs::write(&cut, b"not an mcap file at all").unwrap();
        let e = err(&cut, &Ros2Options::default());
        assert!(e.contains("MCAP"), "{e}");
        // A depth encoding that is not depth.
        let mut odd = messages.clone();
        odd[2].2 = image(1.001, "rgb8", 3, &[0; 18]);
        let odd = write("odd", &odd);
        let rec = Ros2Recording::open(&odd, &Ros2Options::default()).unwrap();
        let e = rec.frame(0).unwrap_err().to_string();
        assert!(
            e.contains("depth encoding rgb8") && e.contains("/cam/depth/image_raw"),
            "{e}"
        );
        // Compressed depth is not read.
        let mut compressed = messages.clone();
        compressed[2].1 = COMPRESSED;
        let compressed = write("compressed", &compressed);
        assert!(err(&compressed, &Ros2Options::default()).contains("record the raw"));
        // Colour and depth too far apart in time to pair.
        let mut apart = messages.clone();
        apart[2].2 = image(1.5, "16UC1", 2, &[0; 12]);
        let apart = write("apart", &apart);
        assert!(err(&apart, &Ros2Options::default()).contains("pairing tolerance"));
    }
}
