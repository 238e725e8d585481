//! The background map of a run (§V): the finished local maps and the active one, the frame
//! each began at, the loops closed, and the corrections that alignment (eq. 12) and loop closure
//! make to everything mapped after them.

use std::borrow::Cow;

use splat_core::{GaussianCloud, Pose, Rasterizer, Result};

use crate::{LocalMap, LoopClosure, MappingConfig, Observation, align_neighbours, detect_loop};

/// A rigid correction `world' = correction · world` of the camera poses of the frames
/// `first_frame..end_frame` (indices in the order frames were given to the map), which the
/// owner of the trajectory applies. The maps themselves are already corrected.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Correction {
    /// First frame the correction applies to.
    pub first_frame: usize,
    /// One past the last frame; `None`: through the latest frame, and so to whatever carries
    /// the latest pose on (the tracker's motion model).
    pub end_frame: Option<usize>,
    /// The correction.
    pub correction: Pose,
}

/// The static background: local maps in the world frame, oldest first, the newest active.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct BackgroundMap {
    finished: Vec<LocalMap>,
    active: Option<LocalMap>,
    /// Frame index at which each map began: the finished maps', then the active one's.
    map_starts: Vec<usize>,
    loops: Vec<LoopClosure>,
}

impl BackgroundMap {
    /// An empty background; the first frame given to [`BackgroundMap::initialize`] starts it.
    pub fn new() -> Self {
        Self {
            map_starts: vec![0],
            ..Self::default()
        }
    }

    /// Whether there is no Gaussian to track against yet (no frame with valid depth so far).
    pub fn needs_initialization(&self) -> bool {
        self.active.as_ref().is_none_or(|m| m.cloud.is_empty())
    }

    /// (Re)starts the active local map from `observation` at `pose` and optimises it once; returns the
    /// mapping loss. Used while [`BackgroundMap::needs_initialization`]: a map left empty by
    /// frames without depth is replaced, keeping its id and start.
    ///
    /// # Errors
    /// A render error.
    pub fn initialize(
        &mut self,
        raster: &mut dyn Rasterizer,
        observation: Observation,
        pose: Pose,
        cfg: &MappingConfig,
    ) -> Result<f64> {
        let id = self.active.as_ref().map_or(0, |m| m.id);
        let mut map = LocalMap::new(id, observation, pose, cfg);
        let loss = map.optimize(raster, cfg)?;
        self.active = Some(map);
        Ok(loss)
    }

    /// The Gaussians a new frame is tracked against: the active map and, right after a new map
    /// began, the previous one, whose Gaussians fill the new map's holes until the two are
    /// aligned (§V-B).
    ///
    /// # Panics
    /// Before the first [`BackgroundMap::initialize`].
    pub fn tracking_model(&self) -> Cow<'_, GaussianCloud> {
        let active = &self.active().cloud;
        match self.finished.last() {
            Some(prev) => {
                let mut both = prev.cloud.clone();
                both.append(active).expect("all local maps use SH degree 0");
                Cow::Owned(both)
            }
            None => Cow::Borrowed(active),
        }
    }

    /// Removes the active map's ghosts in a frame ([`crate::ghosts`]): `depth` is the raw
    /// observed depth, `dynamic` the frame's dynamic pixels, `pose` its `world_from_camera`.
    /// Returns how many Gaussians were removed.
    ///
    /// # Panics
    /// Before the first [`BackgroundMap::initialize`], or for depth, mask and intrinsics of
    /// different sizes.
    pub fn remove_ghosts(
        &mut self,
        pose: &Pose,
        intrinsics: &splat_core::Intrinsics,
        depth: &splat_core::DepthImage,
        dynamic: &splat_core::Mask,
        cfg: &MappingConfig,
    ) -> usize {
        if !cfg.ghosts.enabled {
            return 0;
        }
        let map = self
            .active
            .as_mut()
            .expect("the background map is initialised first");
        let ghost = crate::ghosts(&map.cloud, pose, intrinsics, depth, dynamic, &cfg.ghosts);
        map.remove(&ghost)
    }

    /// Whether a keyframe at `pose` should begin a new local map
    /// ([`LocalMap::needs_new_map`]).
    pub fn needs_new_map(&self, pose: &Pose, cfg: &MappingConfig) -> bool {
        self.active().needs_new_map(pose, cfg)
    }

    /// Adds a keyframe to the active map (densified where it sees something new); returns the
    /// number of Gaussians added.
    ///
    /// # Errors
    /// A render error.
    pub fn add_keyframe(
        &mut self,
        raster: &mut dyn Rasterizer,
        observation: Observation,
        pose: Pose,
        cfg: &MappingConfig,
    ) -> Result<usize> {
        self.active_mut()
            .add_keyframe(raster, observation, pose, cfg)
    }

    /// Finishes the active map and begins the next one at `observation` (frame index `frame_index`),
    /// whether the camera moved far (a split) or tracking was lost (recovery). The finished map
    /// is aligned to its predecessor (eq. 12), the correction carried to everything after it,
    /// and it is then checked for a loop with the older maps. Returns the corrections to apply
    /// to the trajectory, in order.
    ///
    /// # Errors
    /// A render error of the alignment.
    pub fn start_next_map(
        &mut self,
        raster: &mut dyn Rasterizer,
        observation: Observation,
        pose: Pose,
        frame_index: usize,
        cfg: &MappingConfig,
    ) -> Result<Vec<Correction>> {
        let active = self.active_mut();
        let next = LocalMap::new(active.id + 1, observation, pose, cfg);
        let finished = std::mem::replace(active, next);
        self.finished.push(finished);
        self.map_starts.push(frame_index);
        let mut corrections = Vec::new();
        let n = self.finished.len() - 1;
        if n > 0 && cfg.align.enabled {
            let delta =
                align_neighbours(raster, &self.finished[n - 1], &self.finished[n], &cfg.align)?;
            corrections.push(self.correct_from(n, &delta));
        }
        corrections.extend(self.close_loop(raster, cfg)?);
        Ok(corrections)
    }

    /// Multi-view optimisation of the active map (eq. 11); returns its loss.
    ///
    /// # Errors
    /// A render error.
    pub fn optimize_active(
        &mut self,
        raster: &mut dyn Rasterizer,
        cfg: &MappingConfig,
    ) -> Result<f64> {
        self.active_mut().optimize(raster, cfg)
    }

    /// Applies `world' = c · world` to map `index` and — when it is the newest finished map —
    /// to the active map, which continues from it; returns the matching trajectory correction.
    fn correct_from(&mut self, index: usize, c: &Pose) -> Correction {
        let newest = index + 1 >= self.finished.len();
        if let Some(m) = self.finished.get_mut(index) {
            m.transform(c);
        }
        if newest && let Some(active) = self.active.as_mut() {
            active.transform(c);
        }
        Correction {
            first_frame: self.map_starts[index],
            end_frame: (!newest).then(|| self.map_starts[index + 1]),
            correction: *c,
        }
    }

    /// Loop closure (§V-B) of the newest finished map against the older ones.
    fn close_loop(
        &mut self,
        raster: &mut dyn Rasterizer,
        cfg: &MappingConfig,
    ) -> Result<Vec<Correction>> {
        let Some(newest) = self.finished.len().checked_sub(1) else {
            return Ok(Vec::new());
        };
        let Some(lc) = detect_loop(
            raster,
            &self.finished,
            newest,
            &cfg.loop_closure,
            &cfg.align,
        )?
        else {
            return Ok(Vec::new());
        };
        let corrections = lc
            .corrections
            .iter()
            .enumerate()
            .map(|(i, c)| self.correct_from(lc.reference + 1 + i, c))
            .collect();
        self.loops.push(lc);
        Ok(corrections)
    }

    fn active(&self) -> &LocalMap {
        self.active
            .as_ref()
            .expect("the background map is initialised first")
    }

    fn active_mut(&mut self) -> &mut LocalMap {
        self.active
            .as_mut()
            .expect("the background map is initialised first")
    }

    /// Loops closed so far, in order.
    pub fn loops(&self) -> &[LoopClosure] {
        &self.loops
    }

    /// All local maps, oldest first, the Gaussians of each tagged with its id.
    pub fn local_maps(&self) -> impl Iterator<Item = &LocalMap> {
        self.finished.iter().chain(self.active.as_ref())
    }

    /// Every local map's Gaussians together.
    pub fn cloud(&self) -> GaussianCloud {
        let mut all = GaussianCloud::new();
        for m in self.local_maps() {
            all.append(&m.cloud)
                .expect("all local maps use SH degree 0");
        }
        all
    }
}
