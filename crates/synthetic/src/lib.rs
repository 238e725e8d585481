//! Synthetic RGB-D sequences for pgslam, the one home of every generated scene.
//!
//! - **Dynamic scenes with full ground truth** ([`ScenePreset`], [`write_sequence`]): camera,
//!   rigid items, OpenBody humans, instance masks and exact optical flow, rendered by an
//!   independent triangle rasteriser and passed through a Kinect-like sensor model. Driven by
//!   `cargo xtask synth`.
//! - **The built-in demo** ([`DemoRoom`]): the room of Gaussians that `pgslam run` tracks when
//!   no sequence is given, a [`datasets::FrameSource`].
//!
//! ```text
//! Scene (room, items, humans, camera path) ─ state(t) ─ rasterize ─ exact depth, colour, ids, hits
//!                                                  └─ hits at t + vertices at t+1 ─ flow t → t+1, occlusion
//! exact ─ SensorModel ─ TUM-layout files (+ masks, flow, objects, humans, camera.json/toml)
//! ```

mod demo;
mod error;
mod raster;
mod scene;
mod sensor;
mod texture;
mod write;

pub use demo::DemoRoom;
pub use error::{Error, Result};
pub use raster::{Hit, Raster, Surface, rasterize};
pub use scene::{
    CameraMotion, CameraPath, Human, Item, ItemMotion, Mesh, Scene, ScenePreset, Walk,
};
pub use sensor::SensorModel;
pub use texture::SolidTexture;
pub use write::{SynthConfig, SynthSummary, temporary_sequence, write_sequence};

use glam::DVec3;
use smpl::BodyPose;
use splat_core::{Intrinsics, Pose};

/// Everything that moves, at one instant.
#[derive(Clone, Debug)]
pub struct State {
    /// Time (s).
    pub t: f64,
    /// `world_from_camera`.
    pub camera: Pose,
    /// `world_from_object` of each item.
    pub items: Vec<Pose>,
    /// Each human's body pose (root rotation and translation in the world frame).
    pub humans: Vec<BodyPose>,
    /// World vertices of every surface: the room, the items, the humans (in that order).
    pub vertices: Vec<Vec<DVec3>>,
}

/// Instance classes, as written to `classes.json`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Class {
    /// The room.
    Background,
    /// A human.
    Person,
    /// A rigid item.
    Item,
}

/// Exact optical flow of one frame to the next.
#[derive(Clone, Debug, PartialEq)]
pub struct ExactFlow {
    /// (u, v) per pixel (pixels).
    pub uv: Vec<[f32; 2]>,
    /// True where the surface point is hidden or outside the image at t+1.
    pub occluded: Vec<bool>,
}

impl Scene {
    /// Instance id and class of each surface (room 0, items from 1, then humans).
    pub fn instances(&self) -> Vec<(u16, Class)> {
        std::iter::once((0, Class::Background))
            .chain((0..self.items.len()).map(|i| (1 + i as u16, Class::Item)))
            .chain(
                (0..self.humans.len()).map(|h| ((1 + self.items.len() + h) as u16, Class::Person)),
            )
            .collect()
    }

    /// The scene at time `t`.
    ///
    /// # Errors
    /// A body-model error (never for the built-in gaits).
    pub fn state(&self, t: f64) -> smpl::Result<State> {
        let items: Vec<Pose> = self.items.iter().map(|i| i.motion.pose(t)).collect();
        let humans: Vec<BodyPose> = self.humans.iter().map(|h| h.walk.pose(t)).collect();
        let mut vertices = vec![self.room.vertices.clone()];
        for (item, pose) in self.items.iter().zip(&items) {
            vertices.push(
                item.mesh
                    .vertices
                    .iter()
                    .map(|v| pose.transform_point(*v))
                    .collect(),
            );
        }
        for pose in &humans {
            vertices.push(self.body.pose(pose)?.vertices);
        }
        Ok(State {
            t,
            camera: self.camera.pose(t, self.followed(&humans)),
            items,
            humans,
            vertices,
        })
    }

    /// Root position of the human the camera follows, if it follows one.
    fn followed(&self, humans: &[BodyPose]) -> Option<DVec3> {
        let CameraMotion::Follow { human, .. } = self.camera else {
            return None;
        };
        humans.get(human).map(|p| p.transl)
    }

    /// Renders a state exactly (no sensor model).
    pub fn render(&self, k: &Intrinsics, s: &State) -> Raster {
        let room = |p: DVec3| self.room_texture.albedo(p);
        let items: Vec<_> = self
            .items
            .iter()
            .map(|i| move |p: DVec3| i.texture.albedo(p))
            .collect();
        let humans: Vec<_> = self
            .humans
            .iter()
            .map(|h| move |p: DVec3| h.texture.albedo(p))
            .collect();
        let ids = self.instances();
        let mut surfaces = vec![Surface {
            vertices: &s.vertices[0],
            faces: &self.room.faces,
            texture_coords: &self.room.vertices,
            albedo: &room,
            instance: ids[0].0,
        }];
        for (i, item) in self.items.iter().enumerate() {
            surfaces.push(Surface {
                vertices: &s.vertices[1 + i],
                faces: &item.mesh.faces,
                texture_coords: &item.mesh.vertices,
                albedo: &items[i],
                instance: ids[1 + i].0,
            });
        }
        let base = 1 + self.items.len();
        for h in 0..self.humans.len() {
            surfaces.push(Surface {
                vertices: &s.vertices[base + h],
                faces: &self.body.faces,
                texture_coords: &self.body.template,
                albedo: &humans[h],
                instance: ids[base + h].0,
            });
        }
        rasterize(k, &s.camera.inverse(), &surfaces)
    }

    /// Faces of surface `i` (same order as [`State::vertices`]).
    fn faces(&self, i: usize) -> &[[u32; 3]] {
        if i == 0 {
            &self.room.faces
        } else if i <= self.items.len() {
            &self.items[i - 1].mesh.faces
        } else {
            &self.body.faces
        }
    }

    /// Exact flow from the render of `s0` to the state `s1` (rendered as `r1`): each pixel's
    /// surface point moved with its surface and projected at t+1. A point is occluded when it
    /// leaves the image or lies more than 1 % (at least 2 cm) behind what `r1` sees there.
    pub fn flow(&self, k: &Intrinsics, r0: &Raster, s1: &State, r1: &Raster) -> ExactFlow {
        let c1 = s1.camera.inverse();
        let (w, h) = (r0.width, r0.height);
        let (fx, fy, cx, cy) = (
            f64::from(k.fx),
            f64::from(k.fy),
            f64::from(k.cx),
            f64::from(k.cy),
        );
        let mut uv = vec![[0.0f32; 2]; w * h];
        let mut occluded = vec![true; w * h];
        for i in 0..w * h {
            let Some(hit) = r0.hit[i] else { continue };
            let f = self.faces(hit.surface as usize)[hit.face as usize];
            let v = &s1.vertices[hit.surface as usize];
            let world: DVec3 = (0..3).map(|j| hit.bary[j] * v[f[j] as usize]).sum();
            let p = c1.transform_point(world);
            let (x, y) = ((i % w) as f64, (i / w) as f64);
            if p.z <= 0.0 {
                continue;
            }
            let (x1, y1) = (fx * p.x / p.z + cx, fy * p.y / p.z + cy);
            uv[i] = [(x1 - x) as f32, (y1 - y) as f32];
            let (xi, yi) = (x1.round(), y1.round());
            if xi < 0.0 || yi < 0.0 || xi >= w as f64 || yi >= h as f64 {
                continue;
            }
            let seen = r1.depth[yi as usize * w + xi as usize];
            occluded[i] = p.z > seen + (0.01 * p.z).max(0.02);
        }
        ExactFlow { uv, occluded }
    }
}
