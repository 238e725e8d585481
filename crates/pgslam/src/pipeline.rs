//! The per-frame loop of PG-SLAM (the paper's algorithm box).

use std::borrow::Cow;
use std::time::Instant;

use datasets::Trajectory;
use mapping_bg::{BackgroundMap, Correction, LocalMap, LoopClosure, Observation};
use perception::{
    BackgroundView, GeometricMasks, Instance, InstanceTracker, PersonDetector, PrecomputedMasks,
    Track, geometric_check,
};
use splat_core::{Camera, Frame, GaussianCloud, Image, Mask, Pose, Rasterizer, RenderOptions};
use tracking::{CameraTracker, ResidualTerm};

use crate::{Blackout, PipelineConfig, PrecomputedFlow, Resolution, Result};

/// Milliseconds spent per stage, summed over the run.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StageTimes {
    /// Tracking (render model view + alignment).
    pub tracking_ms: f64,
    /// Person detection (detector, selfie segmentation, masks in the boxes).
    #[serde(default)]
    pub detection_ms: f64,
    /// Dynamic masks (background render + geometric check, precomputed masks).
    pub masks_ms: f64,
    /// Background mapping (densification + optimisation).
    pub mapping_ms: f64,
    /// Optical flow and its constraint's setup (`[tracking.flow]`).
    #[serde(default)]
    pub flow_ms: f64,
    /// Rigid items (`[items]`): their flow, motion segmentation and maps.
    #[serde(default)]
    pub items_ms: f64,
    /// Humans (`[humans]`): body fits, eq. 4 and eq. 8.
    #[serde(default)]
    pub humans_ms: f64,
}

/// What happened to one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameReport {
    /// Estimated `world_from_camera`; `None` for a depth blackout, which has no pose.
    pub pose: Option<Pose>,
    /// Whether the frame was blacked out ([`crate::recovery`]).
    pub blackout: Option<Blackout>,
    /// Whether tracking succeeded (else the constant-velocity prediction was kept).
    pub tracked: bool,
    /// Whether the frame became a keyframe.
    pub keyframe: bool,
    /// Mean mapping loss after this frame's optimisation, if it was mapped.
    pub mapping_loss: Option<f64>,
    /// Fraction of the frame's pixels marked dynamic.
    pub dynamic_fraction: f64,
    /// Fraction of the frame's pixels that see through the map (observed surface behind what
    /// the map holds there): left out of tracking and mapping like the dynamic ones, but not
    /// counted among them ([`perception::GeometricMasks::behind`]).
    pub behind_fraction: f64,
    /// Fraction of the frame's pixels in thin bands in front of the map along its depth edges
    /// (a map or pose a little off): left out like the dynamic ones, not counted among them
    /// ([`perception::GeometricMasks::edges`]).
    pub edge_fraction: f64,
    /// Background Gaussians removed as ghosts of something that moved ([`mapping_bg::ghosts`]).
    pub ghosts_removed: usize,
    /// What stage 2 did (`tracking.stage_two`); `None` where it did not run.
    pub stage_two: Option<StageTwoReport>,
}

/// Keyframe PSNR of the background map, rendered on the run's backend.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct KeyframePsnr {
    /// Mean over keyframes, all pixels, dB.
    pub mean_db: f64,
    /// Mean over keyframes, static pixels only (what the background map is meant to
    /// explain); keyframes with no static pixel are left out, `None` when all are.
    pub static_mean_db: Option<f64>,
    /// Keyframes rendered.
    pub keyframes: usize,
}

/// What the background mapping does with a tracked frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum MappingStep {
    /// Not a keyframe: the map is left alone.
    Skip,
    /// A keyframe: densify and optimise (or begin the next local map when far from this one).
    Keyframe,
    /// Tracking is lost: begin the next local map here so tracking can resume.
    Recover,
}

/// The state of a run inside a [`Pipeline`], which a checkpoint saves: all but the
/// configuration, the rasterizer and the networks, which hold none.
#[derive(Clone, serde::Serialize, serde::Deserialize)]
pub(crate) struct PipelineState {
    tracker: CameraTracker,
    background: BackgroundMap,
    #[serde(with = "trajectory_serde")]
    trajectory: Trajectory,
    /// The latest frame's dynamic pixels (processing resolution): people, movers, items.
    dynamic: Option<Mask>,
    /// The latest frame's dynamic pixels and those where the map is wrong (the geometric
    /// check's `behind` and `edges`): not mapped, and left out of the next frame's first
    /// stage-1 pass.
    #[serde(default)]
    untracked: Option<Mask>,
    /// The person detector's latest detection (dilated), reused between detections.
    people: Option<Mask>,
    /// Stable ids for the detected instances over time.
    instances: InstanceTracker,
    since_keyframe: usize,
    failures_in_a_row: usize,
    /// Depth-blackout frames since the last pose: the next frame is relocalised.
    gap: usize,
    /// The last tracked frame, its pose and its people, the first image of the next optical
    /// flow.
    previous: Option<Previous>,
    /// The rigid items (§IV-B).
    items: mapping_fg::Items,
    /// The humans (§IV-A).
    #[serde(default)]
    humans: mapping_fg::Humans,
}

/// The last tracked frame, as the next frame's flow and item motion need it.
#[derive(Clone, serde::Serialize, serde::Deserialize)]
struct Previous {
    frame: Frame,
    pose: Pose,
    /// Its people (dilated): never rigid items.
    people: Option<Mask>,
}

/// `Trajectory` (of `datasets`, which has no serde) as its two lists.
mod flow;
mod stage_two;
pub use stage_two::StageTwoReport;

mod trajectory_serde {
    use datasets::Trajectory;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    use splat_core::Pose;

    pub(super) fn serialize<S: Serializer>(t: &Trajectory, s: S) -> Result<S::Ok, S::Error> {
        (&t.timestamps, &t.poses).serialize(s)
    }

    pub(super) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Trajectory, D::Error> {
        let (timestamps, poses) = <(Vec<f64>, Vec<Pose>)>::deserialize(d)?;
        Ok(Trajectory { timestamps, poses })
    }
}

/// PG-SLAM's pipeline (static background part).
pub struct Pipeline {
    config: PipelineConfig,
    raster: Box<dyn Rasterizer>,
    /// Offline instance masks, when the run was given them.
    precomputed: Option<PrecomputedMasks>,
    /// The latest frame's precomputed instances with their ids, by timestamp: the dynamic mask
    /// and the humans both take them, from one read of the file.
    precomputed_frame: Option<(f64, FrameInstances)>,
    /// The person detector, when `[perception] network` is on.
    persons: Option<PersonDetector>,
    /// Offline optical flow (`pgslam run --flow DIR`) instead of DIS.
    precomputed_flow: Option<PrecomputedFlow>,
    /// The latest frame's observed flow from the last tracked frame, by timestamp: the items
    /// and both tracking stages take it, from one computation.
    frame_flow: Option<(f64, std::sync::Arc<::flow::FlowField>)>,
    state: PipelineState,
    /// The people of this frame's detection, when the detector ran on it (the log's
    /// skeletons; not run state, so not checkpointed).
    people_seen: Option<Vec<SeenPerson>>,
    /// Time per stage.
    pub times: StageTimes,
}

/// A person the detector found in the latest frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeenPerson {
    /// The person's stable instance id (as in `--save-masks`).
    pub id: u32,
    /// COCO keypoints (x, y, score) at the processing resolution.
    pub keypoints: [[f32; 3]; perception::multipose::KEYPOINTS],
}

impl Pipeline {
    /// A pipeline with no frame yet, rendering with `config.backend`.
    ///
    /// # Errors
    /// When the backend cannot be opened (no GPU adapter for `wgpu`), or the person detector
    /// is enabled and cannot be loaded ([`crate::Error::Detector`]).
    pub fn new(config: PipelineConfig) -> Result<Self> {
        Self::with_rasterizer(config, config.backend.open()?)
    }

    /// A pipeline with no frame yet, rendering with `raster` (any [`Rasterizer`]; the
    /// config's `backend` is then only a label).
    ///
    /// # Errors
    /// A configuration value out of range ([`crate::Error::ConfigValue`]), or the person
    /// detector is enabled and cannot be loaded ([`crate::Error::Detector`]).
    pub fn with_rasterizer(config: PipelineConfig, raster: Box<dyn Rasterizer>) -> Result<Self> {
        config.validate()?;
        let persons = config
            .perception
            .network
            .then(|| PersonDetector::load_default(config.perception.persons))
            .transpose()
            .map_err(|source| crate::Error::Detector { source })?;
        Ok(Self {
            raster,
            precomputed: None,
            precomputed_frame: None,
            persons,
            precomputed_flow: None,
            frame_flow: None,
            state: PipelineState {
                tracker: CameraTracker::new(config.tracking),
                background: BackgroundMap::new(),
                trajectory: Trajectory::default(),
                dynamic: None,
                untracked: None,
                people: None,
                instances: InstanceTracker::new(config.perception.instances),
                since_keyframe: 0,
                failures_in_a_row: 0,
                gap: 0,
                previous: None,
                items: mapping_fg::Items::new(),
                humans: mapping_fg::Humans::default(),
            },
            config,
            people_seen: None,
            times: StageTimes::default(),
        })
    }

    /// Adds offline instance masks (`pgslam run --masks DIR`): every instance they hold for a
    /// frame is dynamic, besides what the enabled sources find. A frame without a mask within
    /// 0.02 s is an error, not a silently unmasked frame.
    pub fn with_precomputed_masks(mut self, masks: PrecomputedMasks) -> Self {
        self.precomputed = Some(masks);
        self
    }

    /// Gives the items exact or offline optical flow (`pgslam run --flow DIR`, the `flow/`
    /// folder the synthetic sequences carry) in place of DIS. A frame without its flow file is
    /// an error, not a silent switch to DIS.
    pub fn with_precomputed_flow(mut self, flow: PrecomputedFlow) -> Self {
        self.precomputed_flow = Some(flow);
        self
    }

    /// Fits the humans with `body` (an SMPL model the user supplies, [`smpl::BodyModel::load_npz`])
    /// instead of [`smpl::open_body`].
    pub fn with_body_model(mut self, body: std::sync::Arc<smpl::BodyModel>) -> Self {
        self.state.humans.set_body(body);
        self
    }

    /// The rigid items found so far (lost ones included).
    pub fn items(&self) -> &[mapping_fg::ItemMap] {
        self.state.items.items()
    }

    /// The humans found so far (lost ones included), and the body model they are fitted with.
    pub fn humans(&self) -> &mapping_fg::Humans {
        &self.state.humans
    }

    /// The instances seen in the latest detection, with their stable ids (masks at the
    /// processing resolution, without the margin).
    pub fn latest_instances(&self) -> impl Iterator<Item = &Track> {
        self.state
            .instances
            .tracks()
            .iter()
            .filter(|t| t.missing == 0)
    }

    /// The people the detector found in the latest frame; `None` when it did not run on it
    /// (off, or between detections).
    pub fn latest_people(&self) -> Option<&[SeenPerson]> {
        self.people_seen.as_deref()
    }

    /// `frame` as [`Self::process`] sees it: at the processing resolution.
    pub fn at_processing_resolution<'a>(&self, frame: &'a Frame) -> Cow<'a, Frame> {
        match self.config.resolution {
            Resolution::Full => Cow::Borrowed(frame),
            Resolution::Half => Cow::Owned(frame.downscaled(2)),
        }
    }

    /// `frame` rectified for the sensor's rolling shutter (`rolling_shutter_readout_s`) by the
    /// rotation rate of the last two poses; as it is with a global shutter, or while the
    /// motion model has no step (the first frames, after a reset), since then the rate is
    /// unknown. Its time counts as tracking's.
    fn rectified(&mut self, frame: Frame) -> Frame {
        let readout = self.config.rolling_shutter_readout_s;
        let (poses, times) = (
            &self.state.trajectory.poses,
            &self.state.trajectory.timestamps,
        );
        let n = poses.len();
        if readout == 0.0 || n < 2 || self.state.tracker.velocity().is_none() {
            return frame;
        }
        let dt = times[n - 1] - times[n - 2];
        if dt <= 0.0 {
            return frame;
        }
        let start = Instant::now();
        let step = poses[n - 2].inverse() * poses[n - 1];
        let rectified = tracking::rectify_rolling_shutter(&frame, step.log().phi / dt, readout);
        self.times.tracking_ms += start.elapsed().as_secs_f64() * 1e3;
        rectified
    }

    /// Background and items as they were at `t_s` ([`Self::scene_at`]), rendered on the run's
    /// backend from `world_from_camera` with `intrinsics`.
    ///
    /// # Errors
    /// A render error (invalid intrinsics, a backend error).
    pub fn render_scene(
        &mut self,
        t_s: f64,
        world_from_camera: Pose,
        intrinsics: &splat_core::Intrinsics,
    ) -> Result<splat_core::Render> {
        self.state
            .render_scene(self.raster.as_mut(), t_s, world_from_camera, intrinsics)
    }

    /// The rigid items' Gaussians as they were at `t_s`, in the world frame (empty when none
    /// was there).
    pub fn scene_items_at(&self, t_s: f64) -> GaussianCloud {
        self.state.items_at(t_s)
    }

    /// The latest frame's dynamic pixels at the processing resolution, if any source ran.
    pub fn latest_dynamic_mask(&self) -> Option<&Mask> {
        self.state.dynamic.as_ref()
    }

    /// Processes one frame: predict → stage 1 → background mapping → record.
    ///
    /// # Errors
    /// Render errors (invalid frame intrinsics).
    pub fn process(&mut self, frame: Frame) -> Result<FrameReport> {
        let frame = match self.at_processing_resolution(&frame) {
            Cow::Borrowed(_) => frame,
            Cow::Owned(scaled) => scaled,
        };
        let frame = self.rectified(frame);
        self.people_seen = None;
        let blackout = self.config.recovery.assess(&frame);
        let initializing = self.state.background.needs_initialization();
        // No pose without depth; and a map must not begin with a frame that has no image.
        if blackout == Some(Blackout::NoDepth) || (initializing && blackout.is_some()) {
            return Ok(self.blacked_out(blackout));
        }
        if initializing {
            return self.initialize(frame);
        }
        // The people the detector finds in this frame, with the previous frame's dynamic
        // pixels, are left out of stage 1 (eq. 13): predict (constant velocity) and localise
        // against the background.
        let people = self.detect_people(&frame)?;
        let first_pass = union_of([people.as_ref(), self.state.untracked.as_ref()])?;
        let before = self.state.tracker.clone();
        let mut track = self.localize_stage_one(&without(&frame, first_pass.as_ref()), blackout)?;
        // Dynamic masks at the stage-1 pose; where they mark much that the first pass used,
        // stage 1 runs again without it.
        let items = self.map_items(&frame, &track.pose, track.ok && blackout.is_none())?;
        let (movers, geometric) = self.detect_dynamic(&frame, &track.pose)?;
        let dynamic = union_of([people.as_ref(), movers.as_ref(), items.as_ref()])?;
        // Where the frame sees through the map, the map is wrong (or a mover recedes behind
        // its own ghost, which one frame cannot tell apart): not a mover, but tracking and
        // mapping leave it out, and the ghost test clears the map there, so that the next
        // frames map what is seen. The thin bands along the map's edges are its error too.
        let behind = geometric.as_ref().map(|g| &g.behind);
        let edges = geometric.as_ref().map(|g| &g.edges);
        let untracked = union_of([dynamic.as_ref(), behind, edges])?;
        if let Some(d) = &untracked
            && newly_marked(d, first_pass.as_ref()) > self.config.perception.retrack_fraction
        {
            self.state.tracker = before;
            track = self.localize_stage_one(&without(&frame, Some(d)), blackout)?;
        }
        self.state.gap = 0;
        let index = self.state.trajectory.len();
        self.state.trajectory.push(frame.timestamp_s, track.pose);
        // The humans follow at the stage-1 pose; a failed or image-less frame's pose and
        // colours would corrupt them.
        let mut stage_two = None;
        if track.ok && blackout.is_none() {
            // At the map's exposure, so that stage 2 compares like with like.
            self.map_humans(&at_map_exposure(&frame, &track.exposure), track.pose)?;
            if self.config.tracking.stage_two {
                let (kept, report) = self.localize_stage_two(&frame, track, untracked.as_ref())?;
                track = kept;
                stage_two = Some(report);
                if let Some(last) = self.state.trajectory.poses.last_mut() {
                    *last = track.pose;
                }
            }
        }
        let dynamic_fraction = dynamic.as_ref().map_or(0.0, fraction);
        let behind_fraction = behind.map_or(0.0, fraction);
        let edge_fraction = edges.map_or(0.0, fraction);
        // Whatever moved away from where it was mapped leaves Gaussians in free space in front
        // of what its pixels now see; a failed frame's pose is too unsure to judge that.
        let ghosts_removed = match &untracked {
            Some(d) if track.ok => self.state.background.remove_ghosts(
                &track.pose,
                &frame.intrinsics,
                &frame.depth,
                d,
                &self.config.mapping,
            ),
            _ => 0,
        };
        if track.ok && blackout.is_none() {
            self.remember(&frame, track.pose, people.as_ref())?;
        } else {
            self.state.previous = None;
        }
        let observation = match &untracked {
            Some(d) if fraction(d) > 0.0 => Observation::masked(frame, invert(d)),
            _ => Observation::from(frame),
        };
        self.state.dynamic = dynamic;
        self.state.untracked = untracked;
        let step = match self.mapping_step(track.ok) {
            // A frame without image content would map black Gaussians.
            _ if blackout.is_some() => MappingStep::Skip,
            step => step,
        };
        let mapping_loss = self.map_background(observation, track.pose, index, step)?;
        Ok(FrameReport {
            pose: Some(track.pose),
            blackout,
            tracked: track.ok,
            keyframe: step != MappingStep::Skip,
            mapping_loss,
            dynamic_fraction,
            behind_fraction,
            edge_fraction,
            ghosts_removed,
            stage_two,
        })
    }

    /// The union of the people the detector finds in `frame` (processing resolution); `None`
    /// when the detector is off.
    /// Between detections (`[perception] detect_every` > 1) the last detection's mask is
    /// reused, grown by the margin once more for the people's motion since.
    fn detect_people(&mut self, frame: &Frame) -> Result<Option<Mask>> {
        let Some(detector) = &self.persons else {
            return Ok(None);
        };
        let t = Instant::now();
        let margin = self.config.perception.precomputed_margin_px;
        let every = self.config.perception.detect_every.max(1);
        let index = self.state.trajectory.len();
        let mask = match &self.state.people {
            Some(last) if index % every != 0 && last.size() == frame.depth.size() => {
                perception::geometric::dilate(last, margin)
            }
            _ => {
                let found = detector.detect(&frame.rgb, Some((&frame.depth, &frame.intrinsics)))?;
                let keypoints: Vec<_> = found
                    .persons
                    .iter()
                    .map(|p| p.detection.keypoints)
                    .collect();
                let people: Vec<Instance> = found.persons.into_iter().map(|p| p.instance).collect();
                // Placed at the predicted pose, so that a person hidden for a few frames keeps
                // their id where the masks no longer overlap.
                let placement =
                    self.state
                        .tracker
                        .predict()
                        .map(|world_from_camera| perception::Placement {
                            depth: &frame.depth,
                            intrinsics: &frame.intrinsics,
                            world_from_camera,
                        });
                let events = self
                    .state
                    .instances
                    .update(&people, None, placement.as_ref())?;
                self.people_seen = Some(
                    events
                        .ids
                        .iter()
                        .zip(keypoints)
                        .map(|(&id, keypoints)| SeenPerson { id, keypoints })
                        .collect(),
                );
                let (w, h) = frame.depth.size();
                let mask = perception::union(people.iter().map(|p| &p.mask), w, h)?;
                let mask = perception::geometric::dilate(&mask, margin);
                self.state.people = Some(mask.clone());
                mask
            }
        };
        self.times.detection_ms += t.elapsed().as_secs_f64() * 1e3;
        Ok(Some(mask))
    }

    /// The dynamic pixels of `frame` at `pose`, from the network-free sources the config
    /// enables and the precomputed masks (`None` where there is no such source), and the
    /// geometric check's masks when it runs (its `behind` and `edges` are no movers).
    fn detect_dynamic(
        &mut self,
        frame: &Frame,
        pose: &Pose,
    ) -> Result<(Option<Mask>, Option<perception::GeometricMasks>)> {
        let t = Instant::now();
        let precomputed = self.precomputed_mask(frame, None)?;
        let geometric = if self.config.perception.geometric {
            Some(self.geometric(frame, pose)?)
        } else {
            None
        };
        let movers = union_of([precomputed.as_ref(), geometric.as_ref().map(|g| &g.movers)])?;
        self.times.masks_ms += t.elapsed().as_secs_f64() * 1e3;
        Ok((movers, geometric))
    }

    /// Keeps `frame` as the first image of the next frame's optical flow, when the flow
    /// constraint or the items need one, with its people: those the detector found
    /// (`detected`) and the precomputed masks' persons, which the items' motion segmentation
    /// must not take for rigid items.
    fn remember(&mut self, frame: &Frame, pose: Pose, detected: Option<&Mask>) -> Result<()> {
        if self.config.tracking.flow_constraint || self.config.items.enabled {
            let precomputed = self.precomputed_mask(frame, Some(perception::Class::Person))?;
            self.state.previous = Some(Previous {
                frame: frame.clone(),
                pose,
                people: union_of([detected, precomputed.as_ref()])?,
            });
        }
        Ok(())
    }

    /// Rigid items (§IV-B) between the last tracked frame and `frame` at its stage-1 `pose`:
    /// motion segmentation of the last frame (its people excluded), the items' step to
    /// `frame`, then the pixels the items cover in `frame` (with the precomputed margin;
    /// people are dynamic anyway); `None` when `[items]` is off. Without a `trusted` pose
    /// (stage 1 failed, or the frame has no image) the items are not stepped: a wrong camera
    /// makes the background around an item seem to move with it, and the whole background
    /// look like one rigid mover.
    fn map_items(&mut self, frame: &Frame, pose: &Pose, trusted: bool) -> Result<Option<Mask>> {
        let cfg = self.config.items;
        if !cfg.enabled {
            return Ok(None);
        }
        let t = Instant::now();
        let k = frame.intrinsics;
        if trusted
            && let Some(flow) = self.observed_flow(frame)?
            && let Some(prev) = &self.state.previous
        {
            let raster = self.raster.as_mut();
            let tracked: Vec<Mask> = self
                .state
                .items
                .masks(raster, k, &prev.pose, Some(&prev.frame.depth), &cfg.map)?
                .into_iter()
                .map(|(_, m)| m)
                .collect();
            let instances = perception::motion::segment_items(
                &flow,
                &prev.frame.depth,
                &k,
                &(pose.inverse() * prev.pose),
                prev.people.as_ref(),
                &tracked,
                &cfg.motion,
            )?;
            let masks: Vec<Mask> = instances.into_iter().map(|i| i.mask).collect();
            // Frame t's pixels the background does not explain (the geometric check's
            // disagreement with it, people, items): where a new item may begin.
            let unexplained = self
                .state
                .untracked
                .as_ref()
                .filter(|d| d.size() == prev.frame.depth.size());
            let views = mapping_fg::Views {
                before: (&prev.frame, prev.pose),
                after: (frame, *pose),
            };
            let evidence = mapping_fg::ItemEvidence {
                unexplained,
                people: prev.people.as_ref(),
            };
            self.state
                .items
                .update(raster, &views, &flow, &masks, evidence, &cfg.map)?;
        }
        let now = self
            .state
            .items
            .masks(self.raster.as_mut(), k, pose, None, &cfg.map)?;
        let (w, h) = frame.depth.size();
        let mask = perception::union(now.iter().map(|(_, m)| m), w, h)?;
        let mask =
            perception::geometric::dilate(&mask, self.config.perception.precomputed_margin_px);
        self.times.items_ms += t.elapsed().as_secs_f64() * 1e3;
        Ok(Some(mask))
    }

    /// The humans (§IV-A) stepped to `frame` at its stage-1 `pose`, from this frame's person
    /// instances: the precomputed masks' people when the run has them (their ids are the
    /// files'), else the detector's tracks when it ran on this frame (between detections
    /// the humans count the frame as missed).
    fn map_humans(&mut self, frame: &Frame, pose: Pose) -> Result<()> {
        let cfg = self.config.humans;
        if !cfg.enabled {
            return Ok(());
        }
        let t = Instant::now();
        let (w, h) = frame.depth.size();
        let people: Vec<(u32, Mask)> = match self.precomputed_instances(frame)? {
            Some(instances) => instances
                .iter()
                .filter(|(_, i)| i.class == perception::Class::Person)
                .filter_map(|(id, i)| Some((u32::from(*id), downscale_any(&i.mask, (w, h))?)))
                .collect(),
            None if self.people_seen.is_some() => self
                .latest_instances()
                .filter(|t| t.class == perception::Class::Person)
                .map(|t| (t.id, t.mask.clone()))
                .collect(),
            None => Vec::new(),
        };
        let refs: Vec<(u32, &Mask)> = people.iter().map(|(id, m)| (*id, m)).collect();
        self.state
            .humans
            .update(self.raster.as_mut(), frame, pose, &refs, &cfg)?;
        self.times.humans_ms += t.elapsed().as_secs_f64() * 1e3;
        Ok(())
    }

    /// The network-free check against the background rendered at `pose`.
    fn geometric(&mut self, frame: &Frame, pose: &Pose) -> Result<GeometricMasks> {
        let model = self.state.background.tracking_model();
        let out = self.raster.render(
            &model,
            &Camera::from_world_pose(frame.intrinsics, *pose),
            &RenderOptions::default(),
        )?;
        let depth = out.normalized_depth(0.5);
        let view = BackgroundView {
            color: &out.color,
            depth: &depth,
            alpha: &out.alpha,
        };
        Ok(geometric_check(
            frame,
            &view,
            &self.config.perception.geometric_check,
        )?)
    }

    /// Every precomputed instance of the frame's timestamp (of `class` only, when given), at
    /// the processing resolution and with the configured margin.
    fn precomputed_mask(
        &mut self,
        frame: &Frame,
        class: Option<perception::Class>,
    ) -> Result<Option<Mask>> {
        let Some(instances) = self.precomputed_instances(frame)? else {
            return Ok(None);
        };
        let (w, h) = frame.depth.size();
        let mut all = Image::new(w, h, false);
        for (_, inst) in instances
            .iter()
            .filter(|(_, i)| class.is_none_or(|c| i.class == c))
        {
            let m = downscale_any(&inst.mask, (w, h)).ok_or_else(|| {
                crate::Error::Invalid(format!(
                    "a precomputed mask of {:?} px does not divide into frames of {:?} px",
                    inst.mask.size(),
                    (w, h)
                ))
            })?;
            for (a, b) in all.as_mut_slice().iter_mut().zip(m.as_slice()) {
                *a |= *b;
            }
        }
        Ok(Some(perception::geometric::dilate(
            &all,
            self.config.perception.precomputed_margin_px,
        )))
    }

    /// The precomputed instances of `frame`'s timestamp with their ids (read once per frame);
    /// `None` without precomputed masks.
    fn precomputed_instances(&mut self, frame: &Frame) -> Result<Option<FrameInstances>> {
        let Some(masks) = &self.precomputed else {
            return Ok(None);
        };
        if let Some((t, instances)) = &self.precomputed_frame
            && *t == frame.timestamp_s
        {
            return Ok(Some(std::sync::Arc::clone(instances)));
        }
        let instances: std::sync::Arc<[_]> = masks
            .identified(frame.timestamp_s, PRECOMPUTED_MAX_DIFFERENCE_S)?
            .into();
        self.precomputed_frame = Some((frame.timestamp_s, std::sync::Arc::clone(&instances)));
        Ok(Some(instances))
    }

    /// A frame that cannot be localised (or cannot begin the map): no pose, no mapping; the
    /// next frame with depth is relocalised.
    fn blacked_out(&mut self, blackout: Option<Blackout>) -> FrameReport {
        self.state.gap += 1;
        // Its masks say nothing about the next frame.
        self.state.dynamic = None;
        self.state.untracked = None;
        FrameReport {
            pose: None,
            blackout,
            tracked: false,
            keyframe: false,
            mapping_loss: None,
            dynamic_fraction: 0.0,
            behind_fraction: 0.0,
            edge_fraction: 0.0,
            ghosts_removed: 0,
            stage_two: None,
        }
    }

    /// Stage 1: the pose of `frame` from the background alone (on depth alone for a frame
    /// without image content); relocalised after a depth blackout or when it fails.
    fn localize_stage_one(
        &mut self,
        frame: &Frame,
        blackout: Option<Blackout>,
    ) -> Result<tracking::TrackResult> {
        let t = Instant::now();
        let last = *self
            .state
            .trajectory
            .poses
            .last()
            .expect("a pose before any tracked frame");
        let observed = match (self.state.gap, blackout) {
            (0, None) if self.config.tracking.flow_constraint => self.observed_flow(frame)?,
            _ => None,
        };
        let model = self.state.background.tracking_model();
        let flow = match &observed {
            Some(observed) => {
                let t = Instant::now();
                let predicted = self.state.tracker.predict().unwrap_or(last);
                let term = flow::flow_term(
                    self.raster.as_mut(),
                    &self.state,
                    &self.config.tracking.flow,
                    observed,
                    frame,
                    &model,
                    None,
                    predicted,
                )?;
                self.times.flow_ms += t.elapsed().as_secs_f64() * 1e3;
                term
            }
            None => None,
        };
        let mut track = if self.state.gap > 0 {
            None
        } else if blackout == Some(Blackout::NoImage) {
            let raster = self.raster.as_mut();
            Some(
                self.state
                    .tracker
                    .track_depth_only(raster, &model, frame, last)?,
            )
        } else {
            let raster = self.raster.as_mut();
            let extra: Vec<&dyn ResidualTerm> =
                flow.iter().map(|f| f as &dyn ResidualTerm).collect();
            Some(
                self.state
                    .tracker
                    .track_with_terms(raster, &model, frame, last, &extra)?,
            )
        };
        let raster = self.raster.as_mut();
        if track.is_none_or(|t| !t.ok) && self.config.recovery.relocalize_keyframes > 0 {
            let mut candidates: Vec<Pose> = self.state.tracker.predict().into_iter().collect();
            candidates.push(last);
            let keyframes: Vec<Pose> = self
                .state
                .background
                .local_maps()
                .flat_map(|m| m.keyframes.iter().map(|k| k.pose))
                .collect();
            let k = self.config.recovery.relocalize_keyframes;
            candidates.extend(keyframes.iter().rev().take(k));
            if let Some(found) =
                self.state
                    .tracker
                    .relocalize(raster, &model, frame, &candidates)?
            {
                track = Some(found);
            }
        }
        let track = match track {
            Some(t) => t,
            // Nothing aligned after a gap: resume from the last pose, as a failed frame.
            None => self.state.tracker.track(raster, &model, frame, last)?,
        };
        self.times.tracking_ms += t.elapsed().as_secs_f64() * 1e3;
        Ok(track)
    }

    /// Decides what the background mapping does with this frame. A failed frame never touches
    /// the map; after `recover_after` failures in a row the next local map begins.
    fn mapping_step(&mut self, tracked: bool) -> MappingStep {
        let cfg = &self.config;
        self.state.failures_in_a_row = if tracked {
            0
        } else {
            self.state.failures_in_a_row + 1
        };
        if cfg.recover_after > 0 && self.state.failures_in_a_row >= cfg.recover_after {
            // Lost for too long: restart mapping here rather than coasting on a stale model.
            self.state.failures_in_a_row = 0;
            self.state.tracker.reset_motion();
            return MappingStep::Recover;
        }
        self.state.since_keyframe += 1;
        if tracked && self.state.since_keyframe >= cfg.keyframe_every.max(1) {
            self.state.since_keyframe = 0;
            MappingStep::Keyframe
        } else {
            MappingStep::Skip
        }
    }

    /// Background mapping (§V): a keyframe densifies the active local map, or begins the next
    /// one (a split far from the map, or recovery); then the active map is optimised (eq. 11).
    fn map_background(
        &mut self,
        observation: Observation,
        pose: Pose,
        index: usize,
        step: MappingStep,
    ) -> Result<Option<f64>> {
        if step == MappingStep::Skip {
            return Ok(None);
        }
        let cfg = self.config.mapping;
        let t = Instant::now();
        let next_map =
            step == MappingStep::Recover || self.state.background.needs_new_map(&pose, &cfg);
        if next_map {
            let corrections = self.state.background.start_next_map(
                self.raster.as_mut(),
                observation,
                pose,
                index,
                &cfg,
            )?;
            for c in &corrections {
                self.apply(c);
            }
        } else {
            self.state
                .background
                .add_keyframe(self.raster.as_mut(), observation, pose, &cfg)?;
        }
        let loss = self
            .state
            .background
            .optimize_active(self.raster.as_mut(), &cfg)?;
        self.times.mapping_ms += t.elapsed().as_secs_f64() * 1e3;
        Ok(Some(loss))
    }

    /// Carries a map correction to the trajectory and, when it reaches the latest frame, to
    /// the tracker's motion model.
    fn apply(&mut self, c: &Correction) {
        let end = c.end_frame.unwrap_or(self.state.trajectory.len());
        for p in &mut self.state.trajectory.poses[c.first_frame..end] {
            *p = c.correction * *p;
        }
        if c.end_frame.is_none() {
            self.state.tracker.correct(&c.correction);
        }
    }

    /// Starts the background from `frame`: at the identity for the first frame (it defines the
    /// world frame), else at the last pose — when the map is still empty because earlier
    /// frames had no valid depth.
    fn initialize(&mut self, frame: Frame) -> Result<FrameReport> {
        // The map begins here: there is nothing to relocalise against yet.
        self.state.gap = 0;
        let first = self.state.trajectory.is_empty();
        let pose = self
            .state
            .trajectory
            .poses
            .last()
            .copied()
            .unwrap_or(Pose::IDENTITY);
        let timestamp = frame.timestamp_s;
        // Without a background only the detector and offline masks can tell what moves in the
        // first frame.
        let people = self.detect_people(&frame)?;
        let t = Instant::now();
        let dynamic = union_of([
            people.as_ref(),
            self.precomputed_mask(&frame, None)?.as_ref(),
        ])?;
        let dynamic_fraction = dynamic.as_ref().map_or(0.0, fraction);
        self.remember(&frame, pose, people.as_ref())?;
        let observation = match &dynamic {
            Some(d) if dynamic_fraction > 0.0 => Observation::masked(frame, invert(d)),
            _ => Observation::from(frame),
        };
        self.state.untracked = dynamic.clone();
        self.state.dynamic = dynamic;
        let loss = self.state.background.initialize(
            self.raster.as_mut(),
            observation,
            pose,
            &self.config.mapping,
        )?;
        self.times.mapping_ms += t.elapsed().as_secs_f64() * 1e3;
        self.state.tracker.accept(pose);
        self.state.trajectory.push(timestamp, pose);
        Ok(FrameReport {
            pose: Some(pose),
            blackout: None,
            tracked: first,
            keyframe: true,
            mapping_loss: Some(loss),
            dynamic_fraction,
            behind_fraction: 0.0,
            edge_fraction: 0.0,
            ghosts_removed: 0,
            stage_two: None,
        })
    }

    /// Mean PSNR of the background map rendered at every keyframe against its image, on the
    /// run's own backend; `None` before the first keyframe.
    ///
    /// # Errors
    /// A render error.
    pub fn keyframe_psnr(&mut self) -> Result<Option<KeyframePsnr>> {
        let map = self.background();
        let (mut all, mut stat) = (Vec::new(), Vec::new());
        for kf in self.state.keyframes() {
            let out = self.raster.render(
                &map,
                &Camera::from_world_pose(kf.frame.intrinsics, kf.pose),
                &RenderOptions::default(),
            )?;
            all.push(eval::psnr(&out.color, &kf.frame.rgb, None)?);
            if let Some(mask) = static_pixels(kf) {
                stat.push(eval::psnr(&out.color, &kf.frame.rgb, mask)?);
            }
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        Ok((!all.is_empty()).then(|| KeyframePsnr {
            mean_db: mean(&all),
            static_mean_db: (!stat.is_empty()).then(|| mean(&stat)),
            keyframes: all.len(),
        }))
    }

    /// Its state, for a checkpoint.
    pub(crate) fn state(&self) -> PipelineState {
        self.state.clone()
    }

    /// Takes up a checkpoint's state and stage times: the next frame is processed as if the
    /// run had never stopped.
    pub(crate) fn restore(&mut self, state: PipelineState, times: StageTimes) {
        // A checkpoint holds no body model: the run goes on with the one it was given.
        let body = self.state.humans.shared_body();
        self.state = state;
        self.state.humans.set_body(body);
        self.times = times;
    }

    /// The configuration the pipeline runs with.
    pub fn config(&self) -> &PipelineConfig {
        &self.config
    }

    /// The rasterizer's name (`"cpu"`, `"wgpu"`, or a custom one's).
    pub fn backend_name(&self) -> &'static str {
        self.raster.name()
    }

    /// Loops closed so far, in order.
    pub fn loops(&self) -> &[LoopClosure] {
        self.state.background.loops()
    }

    /// One pose per processed frame, `world_from_camera`, first frame at the identity.
    pub fn trajectory(&self) -> &Trajectory {
        &self.state.trajectory
    }

    /// All local maps, the Gaussians of each tagged with its id.
    pub fn local_maps(&self) -> impl Iterator<Item = &LocalMap> {
        self.state.background.local_maps()
    }

    /// The background map: every local map's Gaussians together.
    pub fn background(&self) -> GaussianCloud {
        self.state.background.cloud()
    }

    /// Background, rigid items and humans as they were at time `t_s` (each item at its pose
    /// of then, each human in its body state of then; those not yet born are left out), in
    /// the world frame: render it from any camera.
    ///
    /// # Errors
    /// A body model that cannot be posed.
    pub fn scene_at(&self, t_s: f64) -> Result<GaussianCloud> {
        self.state.scene_at(t_s)
    }

    /// The humans' Gaussians as they were at `t_s`, in the world frame (object ids are the
    /// humans' ids; empty when none was there).
    ///
    /// # Errors
    /// A body model that cannot be posed.
    pub fn scene_humans_at(&self, t_s: f64) -> Result<GaussianCloud> {
        self.state.humans_at(t_s)
    }
}

impl PipelineState {
    /// See [`Pipeline::scene_at`].
    pub(crate) fn scene_at(&self, t_s: f64) -> Result<GaussianCloud> {
        let mut scene = self.background.cloud();
        scene
            .append(&self.items_at(t_s))
            .expect("background and items use SH degree 0");
        scene.append(&self.humans_at(t_s)?)?;
        Ok(scene)
    }

    /// The humans' Gaussians as they were at `t_s` (each at its state nearest `t_s`, when
    /// `t_s` lies within a frame's time of its span), in the world frame.
    pub(crate) fn humans_at(&self, t_s: f64) -> Result<GaussianCloud> {
        Ok(self.humans.cloud_at(t_s, HUMAN_MAX_GAP_S)?)
    }

    /// See [`Pipeline::render_scene`].
    pub(crate) fn render_scene(
        &self,
        raster: &mut dyn Rasterizer,
        t_s: f64,
        world_from_camera: Pose,
        intrinsics: &splat_core::Intrinsics,
    ) -> Result<splat_core::Render> {
        let camera = Camera::from_world_pose(*intrinsics, world_from_camera);
        Ok(raster.render(&self.scene_at(t_s)?, &camera, &RenderOptions::default())?)
    }

    /// The foreground as it was at `t_s`: the rigid items, then the humans (world frame).
    pub(crate) fn foreground_at(&self, t_s: f64) -> Result<GaussianCloud> {
        let mut fg = self.items_at(t_s);
        fg.append(&self.humans_at(t_s)?)?;
        Ok(fg)
    }

    /// Takes the humans' body model (a checkpoint holds none).
    pub(crate) fn set_body_model(&mut self, body: std::sync::Arc<smpl::BodyModel>) {
        self.humans.set_body(body);
    }

    /// See [`Pipeline::scene_items_at`].
    pub(crate) fn items_at(&self, t_s: f64) -> GaussianCloud {
        let mut items = GaussianCloud::new();
        for cloud in self.items.items().iter().filter_map(|i| i.cloud_at(t_s)) {
            items.append(&cloud).expect("items use SH degree 0");
        }
        items
    }

    pub(crate) fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    /// Every keyframe of every local map, at its corrected pose.
    pub(crate) fn keyframes(&self) -> impl Iterator<Item = &mapping_bg::Keyframe> {
        self.background.local_maps().flat_map(|m| &m.keyframes)
    }

    /// The processing camera (that of the first keyframe); `None` before the first frame.
    pub(crate) fn intrinsics(&self) -> Option<splat_core::Intrinsics> {
        self.keyframes().next().map(|kf| kf.frame.intrinsics)
    }
}

/// A keyframe's static pixels as a metric's mask: `Some(None)` for all pixels (no mask),
/// `None` when its mask leaves no static pixel (a view filled by people), which no static
/// metric can score.
pub(crate) fn static_pixels(kf: &mapping_bg::Keyframe) -> Option<Option<&Mask>> {
    match &kf.static_mask {
        Some(m) if !m.as_slice().iter().any(|&s| s) => None,
        m => Some(m.as_ref()),
    }
}

/// Timestamp tolerance of precomputed masks (TUM's colour–depth pairing tolerance).
const PRECOMPUTED_MAX_DIFFERENCE_S: f64 = 0.02;

/// One frame's precomputed instances with their ids in the files, shared.
type FrameInstances = std::sync::Arc<[(u16, Instance)]>;

/// A human is drawn at time t when t is within this of its frames (about two frames of a
/// 30 Hz sensor): outside its span it was not seen, and its body is not extrapolated.
const HUMAN_MAX_GAP_S: f64 = 0.07;

/// `mask` at `size`, an integer factor smaller: a pixel is set when any pixel of its block is
/// (a dynamic edge stays dynamic); `None` when the sizes do not divide.
fn downscale_any(mask: &Mask, (w, h): (u32, u32)) -> Option<Mask> {
    let (mw, mh) = mask.size();
    if w == 0 || h == 0 || mw % w != 0 || mh % h != 0 || mw / w != mh / h {
        return None;
    }
    let f = mw / w;
    let data = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            (0..f * f).any(|k| *mask.get(x * f + k % f, y * f + k / f))
        })
        .collect();
    Some(Image::from_vec(w, h, data).expect("sized"))
}

/// `frame` with the depth of `dynamic` pixels invalid, so stage 1 does not use them (the frame
/// itself, uncopied, when there is no mask).
fn without<'a>(frame: &'a Frame, dynamic: Option<&Mask>) -> Cow<'a, Frame> {
    let Some(d) = dynamic.filter(|d| d.size() == frame.depth.size()) else {
        return Cow::Borrowed(frame);
    };
    let mut f = frame.clone();
    for (z, &m) in f.depth.as_mut_slice().iter_mut().zip(d.as_slice()) {
        if m {
            *z = 0.0;
        }
    }
    Cow::Owned(f)
}

/// The union of the masks present (all of one size); `None` when none is.
fn union_of<const N: usize>(masks: [Option<&Mask>; N]) -> Result<Option<Mask>> {
    let present: Vec<&Mask> = masks.into_iter().flatten().collect();
    let Some(first) = present.first() else {
        return Ok(None);
    };
    Ok(Some(perception::union(
        present.iter().copied(),
        first.width(),
        first.height(),
    )?))
}

/// `frame` with its colours brought to the map's exposure by `exposure` (stage 1's transfer):
/// maps fitted from each frame as it came would take on every re-exposure of the camera.
fn at_map_exposure<'a>(frame: &'a Frame, exposure: &tracking::Exposure) -> Cow<'a, Frame> {
    if *exposure == tracking::Exposure::IDENTITY {
        return Cow::Borrowed(frame);
    }
    Cow::Owned(Frame {
        timestamp_s: frame.timestamp_s,
        rgb: exposure.apply_rgb(&frame.rgb),
        depth: frame.depth.clone(),
        intrinsics: frame.intrinsics,
    })
}

/// Fraction of `mask`'s pixels that are set.
fn fraction(mask: &Mask) -> f64 {
    let n = mask.as_slice().iter().filter(|&&m| m).count();
    n as f64 / mask.as_slice().len().max(1) as f64
}

/// Fraction of the frame set in `now` but not in `before`.
fn newly_marked(now: &Mask, before: Option<&Mask>) -> f32 {
    let n = match before {
        Some(b) if b.size() == now.size() => now
            .as_slice()
            .iter()
            .zip(b.as_slice())
            .filter(|&(&a, &b)| a && !b)
            .count(),
        _ => now.as_slice().iter().filter(|&&m| m).count(),
    };
    n as f32 / now.as_slice().len().max(1) as f32
}

/// The complement of a mask.
fn invert(mask: &Mask) -> Mask {
    let (w, h) = mask.size();
    Image::from_vec(w, h, mask.as_slice().iter().map(|&m| !m).collect()).expect("same size")
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    fn keyframe(static_mask: Option<Mask>) -> mapping_bg::Keyframe {
        let k = splat_core::Intrinsics::try_new(4.0, 4.0, 1.5, 1.5, 4, 4).unwrap();
        let frame =
            Frame::try_new(0.0, Image::new(4, 4, [0.5; 3]), Image::new(4, 4, 1.0), k).unwrap();
        mapping_bg::Keyframe {
            pose: Pose::IDENTITY,
            frame,
            static_mask,
            free_space: None,
        }
    }

    #[test]
    fn a_keyframe_without_static_pixels_has_no_static_metric() {
        let none = keyframe(Some(Image::new(4, 4, false)));
        assert!(static_pixels(&none).is_none());
        let all = keyframe(None);
        assert_eq!(static_pixels(&all), Some(None));
        let mut some = Image::new(4, 4, false);
        *some.get_mut(1, 2) = true;
        let part = keyframe(Some(some.clone()));
        assert_eq!(static_pixels(&part), Some(Some(&some)));
    }
}
