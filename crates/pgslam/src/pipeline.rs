//! The per-frame loop.

use std::time::Instant;

use eval::Trajectory;
use mapping_bg::{LocalMap, LoopClosure, align_neighbours, detect_loop};
use splat_core::{Frame, GaussianCloud, Pose, Rasterizer};
use tracking::Tracker;

use crate::{PipelineConfig, Resolution};

/// Milliseconds spent per stage, summed over the run.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct StageTimes {
    /// Tracking (render model view + alignment).
    pub tracking_ms: f64,
    /// Background mapping (densification + optimisation).
    pub mapping_ms: f64,
}

/// What happened to one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameReport {
    /// Estimated `world_from_camera`.
    pub pose: Pose,
    /// Whether tracking succeeded (else the constant-velocity prediction was kept).
    pub tracked: bool,
    /// Whether the frame became a keyframe.
    pub keyframe: bool,
    /// Mean mapping loss after this frame's optimisation, if it was mapped.
    pub mapping_loss: Option<f64>,
}

/// PG-SLAM's pipeline (static background part).
pub struct Pipeline {
    config: PipelineConfig,
    raster: Box<dyn Rasterizer>,
    tracker: Tracker,
    finished_maps: Vec<LocalMap>,
    map: Option<LocalMap>,
    trajectory: Trajectory,
    /// Index in `trajectory` of each map's first frame (finished maps, then the active one).
    map_starts: Vec<usize>,
    loops: Vec<LoopClosure>,
    since_keyframe: usize,
    failures_in_a_row: usize,
    /// Time per stage.
    pub times: StageTimes,
}

impl Pipeline {
    /// A pipeline with no frame yet, rendering with `config.backend`.
    ///
    /// # Errors
    /// When the backend cannot be opened (no GPU adapter for `wgpu`).
    pub fn new(config: PipelineConfig) -> splat_core::Result<Self> {
        Ok(Self::with_rasterizer(config, config.backend.open()?))
    }

    /// A pipeline with no frame yet, rendering with `raster` (any [`Rasterizer`]; the
    /// config's `backend` is then only a label).
    pub fn with_rasterizer(config: PipelineConfig, raster: Box<dyn Rasterizer>) -> Self {
        Self {
            raster,
            tracker: Tracker::new(config.tracking),
            config,
            finished_maps: Vec::new(),
            map: None,
            trajectory: Trajectory::default(),
            map_starts: vec![0],
            loops: Vec::new(),
            since_keyframe: 0,
            failures_in_a_row: 0,
            times: StageTimes::default(),
        }
    }

    /// Processes one frame: track, then map the background on keyframes.
    ///
    /// # Errors
    /// Render errors (invalid frame intrinsics).
    pub fn process(&mut self, frame: Frame) -> splat_core::Result<FrameReport> {
        let cfg = self.config;
        let frame = match cfg.resolution {
            Resolution::Full => frame,
            Resolution::Half => frame.downscaled(2),
        };
        let timestamp = frame.timestamp_s;
        if self.map.as_ref().is_none_or(|m| m.cloud.is_empty()) {
            return self.initialize(frame);
        }
        let map = self.map.as_mut().expect("checked above");

        // Stage 1: localise against the background (eq. 13).
        let t = Instant::now();
        let fallback = *self
            .trajectory
            .poses
            .last()
            .expect("a pose per processed frame");
        // The active local map alone has holes right after it starts; the previous map fills
        // them until the two are aligned (§V-B).
        let track = match self.finished_maps.last() {
            Some(prev) => {
                let mut both = prev.cloud.clone();
                both.append(&map.cloud).expect("SH degree 0");
                self.tracker
                    .track(self.raster.as_mut(), &both, &frame, fallback)?
            }
            None => self
                .tracker
                .track(self.raster.as_mut(), &map.cloud, &frame, fallback)?,
        };
        self.times.tracking_ms += t.elapsed().as_secs_f64() * 1e3;
        self.trajectory.push(timestamp, track.pose);

        // Lost for too long: restart mapping here rather than coasting on a stale model.
        self.failures_in_a_row = if track.ok {
            0
        } else {
            self.failures_in_a_row + 1
        };
        if cfg.recover_after > 0 && self.failures_in_a_row >= cfg.recover_after {
            self.failures_in_a_row = 0;
            self.tracker.reset_motion();
            let t = Instant::now();
            let next = LocalMap::new(map.id + 1, frame, track.pose, &cfg.mapping);
            self.finished_maps.push(std::mem::replace(map, next));
            self.map_starts.push(self.trajectory.len() - 1);
            let loss = map.optimize(self.raster.as_mut(), &cfg.mapping)?;
            self.times.mapping_ms += t.elapsed().as_secs_f64() * 1e3;
            return Ok(FrameReport {
                pose: track.pose,
                tracked: false,
                keyframe: true,
                mapping_loss: Some(loss),
            });
        }

        // Background mapping on keyframes; a failed frame never touches the map.
        self.since_keyframe += 1;
        let keyframe = track.ok && self.since_keyframe >= cfg.keyframe_every.max(1);
        let mut mapping_loss = None;
        if keyframe {
            self.since_keyframe = 0;
            let t = Instant::now();
            if map.needs_new_map(&track.pose, &cfg.mapping) {
                self.split(frame, track.pose)?;
            } else {
                map.add_keyframe(self.raster.as_mut(), frame, track.pose, &cfg.mapping)?;
            }
            let map = self.map.as_mut().expect("split keeps an active map");
            mapping_loss = Some(map.optimize(self.raster.as_mut(), &cfg.mapping)?);
            self.times.mapping_ms += t.elapsed().as_secs_f64() * 1e3;
        }
        Ok(FrameReport {
            pose: track.pose,
            tracked: track.ok,
            keyframe,
            mapping_loss,
        })
    }

    /// Finishes the active map and starts the next one at `frame`; the finished map is aligned
    /// to its predecessor (eq. 12), the correction carried to everything after it, and then
    /// checked for a loop with the older maps.
    fn split(&mut self, frame: Frame, pose: Pose) -> splat_core::Result<()> {
        let cfg = self.config.mapping;
        let active = self
            .map
            .as_mut()
            .expect("a map exists after initialisation");
        let next = LocalMap::new(active.id + 1, frame, pose, &cfg);
        let finished = std::mem::replace(active, next);
        self.finished_maps.push(finished);
        self.map_starts.push(self.trajectory.len() - 1);
        let n = self.finished_maps.len() - 1;
        if n > 0 {
            let delta = align_neighbours(
                self.raster.as_mut(),
                &self.finished_maps[n - 1],
                &self.finished_maps[n],
                &cfg.align,
            )?;
            self.correct_from(n, &delta);
        }
        self.close_loop()
    }

    /// Applies a correction `world' = c · world` to map `index`, the poses from its start on,
    /// and — when it is the newest finished map — the active map and the tracker, which
    /// continue from it.
    fn correct_from(&mut self, index: usize, c: &Pose) {
        let newest = index + 1 >= self.map_starts.len() - 1;
        let end = if newest {
            self.trajectory.len()
        } else {
            self.map_starts[index + 1]
        };
        for p in &mut self.trajectory.poses[self.map_starts[index]..end] {
            *p = *c * *p;
        }
        if let Some(m) = self.finished_maps.get_mut(index) {
            m.transform(c);
        }
        if newest {
            if let Some(active) = self.map.as_mut() {
                active.transform(c);
            }
            self.tracker.correct(c);
        }
    }

    /// Loop closure (§V-B) of the newest finished map against the older ones.
    fn close_loop(&mut self) -> splat_core::Result<()> {
        let Some(newest) = self.finished_maps.len().checked_sub(1) else {
            return Ok(());
        };
        let m = &self.config.mapping;
        let Some(lc) = detect_loop(
            self.raster.as_mut(),
            &self.finished_maps,
            newest,
            &m.loop_closure,
            &m.align,
        )?
        else {
            return Ok(());
        };
        for (i, c) in lc.corrections.iter().enumerate() {
            self.correct_from(lc.reference + 1 + i, c);
        }
        self.loops.push(lc);
        Ok(())
    }

    /// The rasterizer's name (`"cpu"`, `"wgpu"`, or a custom one's).
    pub fn backend_name(&self) -> &'static str {
        self.raster.name()
    }

    /// Loops closed so far, in order.
    pub fn loops(&self) -> &[LoopClosure] {
        &self.loops
    }

    /// Starts the active local map from `frame`: at the identity for the first frame (it
    /// defines the world frame), else at the last pose — when the map is still empty because
    /// earlier frames had no valid depth.
    fn initialize(&mut self, frame: Frame) -> splat_core::Result<FrameReport> {
        let cfg = self.config;
        let first = self.trajectory.is_empty();
        let pose = self
            .trajectory
            .poses
            .last()
            .copied()
            .unwrap_or(Pose::IDENTITY);
        let t = Instant::now();
        let id = self.map.as_ref().map_or(0, |m| m.id);
        let timestamp = frame.timestamp_s;
        let mut map = LocalMap::new(id, frame, pose, &cfg.mapping);
        let loss = map.optimize(self.raster.as_mut(), &cfg.mapping)?;
        self.times.mapping_ms += t.elapsed().as_secs_f64() * 1e3;
        self.map = Some(map);
        self.tracker.accept(pose);
        self.trajectory.push(timestamp, pose);
        Ok(FrameReport {
            pose,
            tracked: first,
            keyframe: true,
            mapping_loss: Some(loss),
        })
    }

    /// One pose per processed frame, `world_from_camera`, first frame at the identity.
    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    /// All local maps, the Gaussians of each tagged with its id.
    pub fn local_maps(&self) -> impl Iterator<Item = &LocalMap> {
        self.finished_maps.iter().chain(self.map.as_ref())
    }

    /// The background map: every local map's Gaussians together.
    pub fn background(&self) -> GaussianCloud {
        let mut all = GaussianCloud::new();
        for m in self.local_maps() {
            all.append(&m.cloud)
                .expect("all local maps use SH degree 0");
        }
        all
    }
}
