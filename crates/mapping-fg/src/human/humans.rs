//! A run's humans: one [`HumanMap`] per person instance id, births, updates and losses.

use std::sync::Arc;

use smpl::BodyModel;
use splat_core::{Frame, GaussianCloud, Mask, Pose, Rasterizer};

use super::{HumanConfig, HumanMap, PersonView};
use crate::Result;

/// What one update did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HumanUpdate {
    /// Humans born from instances no human had.
    pub born: usize,
    /// Humans stepped to this frame.
    pub updated: usize,
    /// Humans not seen (or with too little depth) this frame.
    pub missed: usize,
}

/// The humans of a run and the body model they share.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Humans {
    humans: Vec<HumanMap>,
    /// Not saved: a checkpoint is resumed with the body model it was run with.
    #[serde(skip, default = "open_body")]
    body: Arc<BodyModel>,
}

fn open_body() -> Arc<BodyModel> {
    Arc::new(smpl::open_body())
}

impl Default for Humans {
    fn default() -> Self {
        Self::new(open_body())
    }
}

impl Humans {
    /// No humans yet; they will be fitted with `body` (SMPL from a user's file, or
    /// [`smpl::open_body`]).
    pub fn new(body: Arc<BodyModel>) -> Self {
        Self {
            humans: Vec::new(),
            body,
        }
    }

    /// Replaces the body model (before the first human is born, or when resuming).
    pub fn set_body(&mut self, body: Arc<BodyModel>) {
        self.body = body;
    }

    /// The body model.
    pub fn body(&self) -> &BodyModel {
        &self.body
    }

    /// The body model, shared.
    pub fn shared_body(&self) -> Arc<BodyModel> {
        Arc::clone(&self.body)
    }

    /// Every human ever born, lost ones included, in order of birth.
    pub fn humans(&self) -> &[HumanMap] {
        &self.humans
    }

    /// Steps the humans to `frame` (camera `world_from_camera`, stage 1) given its person
    /// instances `(id, mask)`. An instance whose id has a human not lost updates it; an id
    /// without a human begins one (up to `max_humans` not lost); a lost human stays lost.
    ///
    /// # Errors
    /// A render error, or a body model that cannot be posed.
    pub fn update(
        &mut self,
        raster: &mut dyn Rasterizer,
        frame: &Frame,
        world_from_camera: Pose,
        people: &[(u32, &Mask)],
        cfg: &HumanConfig,
    ) -> Result<HumanUpdate> {
        let mut report = HumanUpdate::default();
        let body = Arc::clone(&self.body);
        let mut seen = vec![false; self.humans.len()];
        for &(id, mask) in people {
            let view = PersonView {
                frame,
                world_from_camera,
                mask,
            };
            match self.humans.iter().position(|h| h.id == id) {
                Some(i) if self.humans[i].is_lost(cfg) => {}
                Some(i) => {
                    seen[i] = true;
                    if self.humans[i].update(&body, raster, &view, cfg)? {
                        report.updated += 1;
                    } else {
                        report.missed += 1;
                    }
                }
                None => {
                    let active = self.humans.iter().filter(|h| !h.is_lost(cfg)).count();
                    if active >= cfg.max_humans {
                        continue;
                    }
                    if let Some(h) = HumanMap::birth(id, &body, raster, &view, cfg)? {
                        self.humans.push(h);
                        seen.push(true);
                        report.born += 1;
                    }
                }
            }
        }
        for (h, s) in self.humans.iter_mut().zip(seen) {
            if !s && !h.is_lost(cfg) {
                h.missed();
                report.missed += 1;
            }
        }
        Ok(report)
    }

    /// Every human's Gaussians as they were at `t_s` (the state nearest it, within `max_gap_s`
    /// of the human's frames), in the world frame; object ids are the humans' ids.
    ///
    /// # Errors
    /// A body model that cannot be posed.
    pub fn cloud_at(&self, t_s: f64, max_gap_s: f64) -> Result<GaussianCloud> {
        let mut all = GaussianCloud::new();
        for h in &self.humans {
            if let Some(k) = h.state_near(t_s, max_gap_s) {
                all.append(&h.cloud_at_state(&self.body, k)?)?;
            }
        }
        Ok(all)
    }
}
