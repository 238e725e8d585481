//! Scenes: a textured room with furniture, rigid items with smooth motions, OpenBody humans
//! walking and turning, and a handheld-like camera — each a function of time.

use glam::{DMat3, DQuat, DVec3};
use smpl::{BodyModel, BodyPose, open_body};
use splat_core::Pose;

use super::texture::SolidTexture;

/// A triangle mesh in its own frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    /// Vertices.
    pub vertices: Vec<DVec3>,
    /// Triangles.
    pub faces: Vec<[u32; 3]>,
}

impl Mesh {
    /// An axis-aligned box centred at the origin with half-extents `h`, each side split into
    /// `n × n` quads.
    pub fn cuboid(h: DVec3, n: usize) -> Self {
        let mut m = Self {
            vertices: Vec::new(),
            faces: Vec::new(),
        };
        for axis in 0..3 {
            for sign in [-1.0, 1.0] {
                let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                let base = m.vertices.len() as u32;
                for i in 0..=n {
                    for j in 0..=n {
                        let mut p = DVec3::ZERO;
                        p[axis] = sign * h[axis];
                        p[u] = (2.0 * i as f64 / n as f64 - 1.0) * h[u];
                        p[v] = (2.0 * j as f64 / n as f64 - 1.0) * h[v];
                        m.vertices.push(p);
                    }
                }
                let at = |i: usize, j: usize| base + (i * (n + 1) + j) as u32;
                for i in 0..n {
                    for j in 0..n {
                        let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
                        // Outward winding on the + side, flipped on the − side.
                        if sign > 0.0 {
                            m.faces.push([a, b, c]);
                            m.faces.push([a, c, d]);
                        } else {
                            m.faces.push([a, c, b]);
                            m.faces.push([a, d, c]);
                        }
                    }
                }
            }
        }
        m
    }

    /// A UV sphere of radius `r`.
    pub fn sphere(r: f64, rings: usize, segments: usize) -> Self {
        let mut vertices = vec![DVec3::new(0.0, r, 0.0)];
        for i in 1..rings {
            let phi = std::f64::consts::PI * i as f64 / rings as f64;
            for j in 0..segments {
                let th = std::f64::consts::TAU * j as f64 / segments as f64;
                vertices
                    .push(r * DVec3::new(phi.sin() * th.cos(), phi.cos(), phi.sin() * th.sin()));
            }
        }
        vertices.push(DVec3::new(0.0, -r, 0.0));
        let last = (vertices.len() - 1) as u32;
        let at = |i: usize, j: usize| (1 + (i - 1) * segments + j % segments) as u32;
        let mut faces = Vec::new();
        for j in 0..segments {
            faces.push([0, at(1, j + 1), at(1, j)]);
            faces.push([at(rings - 1, j), at(rings - 1, j + 1), last]);
        }
        for i in 1..rings - 1 {
            for j in 0..segments {
                faces.push([at(i, j), at(i, j + 1), at(i + 1, j + 1)]);
                faces.push([at(i, j), at(i + 1, j + 1), at(i + 1, j)]);
            }
        }
        Self { vertices, faces }
    }

    fn translated(mut self, t: DVec3) -> Self {
        self.vertices.iter_mut().for_each(|v| *v += t);
        self
    }

    fn append(&mut self, other: &Mesh) {
        let base = self.vertices.len() as u32;
        self.vertices.extend(&other.vertices);
        self.faces
            .extend(other.faces.iter().map(|f| f.map(|i| i + base)));
    }
}

/// The room: 6 × 3 × 7 m (x ∈ [−3, 3], y ∈ [0, 3] up, z ∈ [−2, 5]), a table and a cabinet.
pub fn room() -> Mesh {
    let mut m = Mesh::cuboid(DVec3::new(3.0, 1.5, 3.5), 12).translated(DVec3::new(0.0, 1.5, 1.5));
    m.append(&Mesh::cuboid(DVec3::new(0.6, 0.37, 0.4), 3).translated(DVec3::new(-1.6, 0.37, 3.6)));
    m.append(&Mesh::cuboid(DVec3::new(0.4, 0.9, 0.3), 3).translated(DVec3::new(2.4, 0.9, 4.4)));
    m.append(&Mesh::cuboid(DVec3::new(0.5, 0.05, 0.5), 3).translated(DVec3::new(1.2, 0.75, 4.2)));
    m
}

/// A rigid item's motion: oscillation along `axis` around `centre` plus a steady spin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ItemMotion {
    /// Mean position (world).
    pub centre: DVec3,
    /// Direction and amplitude (m) of the oscillation.
    pub axis: DVec3,
    /// Oscillation frequency (Hz).
    pub frequency: f64,
    /// Spin axis (world) times rate (rad/s).
    pub spin: DVec3,
}

impl ItemMotion {
    /// The item's `world_from_object` pose at time `t` (s).
    pub fn pose(&self, t: f64) -> Pose {
        Pose {
            rotation: DQuat::from_scaled_axis(self.spin * t),
            translation: self.centre
                + self.axis * (std::f64::consts::TAU * self.frequency * t).sin(),
        }
    }
}

/// A walking human: back and forth along a segment, turning at its ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Walk {
    /// Segment ends on the floor (y ignored).
    pub from: DVec3,
    /// See `from`.
    pub to: DVec3,
    /// Walking speed (m/s).
    pub speed: f64,
    /// Steps per second.
    pub cadence: f64,
}

/// Distance before and after a segment's end over which a walker turns round (m).
const TURN_M: f64 = 0.3;

/// OpenBody's pelvis height above its soles in the rest pose (m).
const PELVIS_HEIGHT: f64 = 0.95;

impl Walk {
    /// The body pose (world frame: root rotation and translation included) at time `t`.
    pub fn pose(&self, t: f64) -> BodyPose {
        let len = (self.to - self.from).length().max(1e-6);
        let s = (t * self.speed).rem_euclid(2.0 * len);
        let dir = (self.to - self.from) / len;
        let pos = if s < len {
            self.from + dir * s
        } else {
            self.to - dir * (s - len)
        };
        // The body turns through 180° over the last and first TURN_M of each leg (a smoothstep
        // of the distance to the segment's end), not at an instant. Half turns completed by
        // s: at the far end (len), at the start (2·len), and the one at the start that was
        // begun before s wrapped to 0.
        let smooth = |x: f64| {
            let x = x.clamp(0.0, 1.0);
            x * x * (3.0 - 2.0 * x)
        };
        let turn = |end: f64| smooth((s - (end - TURN_M)) / (2.0 * TURN_M));
        let half_turns = turn(len) + turn(2.0 * len) + turn(0.0) - 1.0;
        let yaw = dir.x.atan2(dir.z) + std::f64::consts::PI * half_turns;
        let g = std::f64::consts::TAU * self.cadence * 0.5 * t;
        let mut body = vec![DVec3::ZERO; 23];
        // body_pose index = joint − 1.
        body[0] = DVec3::new(0.45 * g.sin(), 0.0, 0.0); // left hip
        body[1] = DVec3::new(-0.45 * g.sin(), 0.0, 0.0); // right hip
        body[3] = DVec3::new(0.5 * (1.0 - g.cos()).max(0.0) * 0.6, 0.0, 0.0); // left knee
        body[4] = DVec3::new(0.5 * (1.0 + g.cos()).max(0.0) * 0.6, 0.0, 0.0); // right knee
        body[15] = DVec3::new(-0.3 * g.sin(), 0.0, -1.25); // left shoulder: arm down, swing
        body[16] = DVec3::new(0.3 * g.sin(), 0.0, 1.25); // right shoulder
        body[17] = DVec3::new(0.0, 0.3, 0.0); // left elbow
        body[18] = DVec3::new(0.0, -0.3, 0.0); // right elbow
        BodyPose {
            betas: Vec::new(),
            body_pose: body,
            global_orient: DVec3::new(0.0, yaw, 0.0),
            transl: DVec3::new(pos.x, PELVIS_HEIGHT + 0.02 * (2.0 * g).cos().abs(), pos.z),
        }
    }
}

/// A handheld-like camera: a slow drift through the room looking towards its far end, plus
/// a small shake.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraPath {
    /// Mean position.
    pub centre: DVec3,
    /// Drift amplitudes per axis (m).
    pub drift: DVec3,
    /// Point looked at.
    pub target: DVec3,
    /// Shake amplitude (m).
    pub shake: f64,
}

/// The middle of the room's floor, which a following camera keeps to.
const ROOM_MIDDLE: DVec3 = DVec3::new(0.0, 0.0, 1.0);

/// `world_from_camera` of a camera at `c` looking at `target` (x right, y down, z forward,
/// world y up).
fn look_at(c: DVec3, target: DVec3) -> Pose {
    let z = (target - c).normalize();
    let y = (DVec3::NEG_Y - z * z.dot(DVec3::NEG_Y)).normalize();
    let x = y.cross(z);
    Pose {
        rotation: DQuat::from_mat3(&DMat3::from_cols(x, y, z)).normalize(),
        translation: c,
    }
}

/// How the camera moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CameraMotion {
    /// A handheld-like drift (TUM walking_xyz-like).
    Handheld(CameraPath),
    /// Along a half circle on a sphere around `centre`, looking at it (TUM
    /// walking_halfsphere-like): azimuth sweeps ±60° and the elevation rises and falls.
    HalfSphere {
        /// Point looked at.
        centre: DVec3,
        /// Sphere radius (m).
        radius: f64,
        /// Seconds per sweep.
        period_s: f64,
    },
    /// Following a human, keeping `distance` from it on the side of the room's middle (Bonn
    /// person_tracking-like).
    Follow {
        /// Index of the human followed.
        human: usize,
        /// Distance kept (m).
        distance: f64,
        /// Camera height (m).
        height: f64,
    },
}

impl CameraMotion {
    /// `world_from_camera` at time `t`; `root` is the followed human's root position when the
    /// motion is [`CameraMotion::Follow`].
    pub fn pose(&self, t: f64, root: Option<DVec3>) -> Pose {
        match *self {
            Self::Handheld(path) => path.pose(t),
            Self::HalfSphere {
                centre,
                radius,
                period_s,
            } => {
                let a = std::f64::consts::TAU * t / period_s;
                let azimuth = std::f64::consts::FRAC_PI_3 * a.sin();
                let elevation = 0.25 + 0.15 * (0.5 * a).sin();
                let c = centre
                    + radius
                        * DVec3::new(
                            azimuth.sin() * elevation.cos(),
                            elevation.sin(),
                            -azimuth.cos() * elevation.cos(),
                        );
                look_at(c, centre)
            }
            Self::Follow {
                distance, height, ..
            } => {
                // Between the person and the room's middle, `distance` from the person: the
                // camera stays inside the room and keeps the person in view while it walks
                // and turns.
                let p = root.unwrap_or(DVec3::new(0.0, 0.95, 3.0));
                let flat = DVec3::new(p.x, 0.0, p.z);
                let away = (ROOM_MIDDLE - flat).normalize_or(DVec3::NEG_Z);
                let c = flat + away * distance + DVec3::new(0.0, height, 0.0);
                look_at(c, DVec3::new(p.x, 1.0, p.z))
            }
        }
    }
}

impl CameraPath {
    /// `world_from_camera` at time `t` (camera x right, y down, z forward).
    pub fn pose(&self, t: f64) -> Pose {
        let c = self.centre
            + DVec3::new(
                self.drift.x * (0.35 * t).sin(),
                self.drift.y * (0.8 * t).sin(),
                self.drift.z * (0.27 * t + 1.0).sin(),
            )
            + self.shake * DVec3::new((7.1 * t).sin(), (9.3 * t).cos(), (5.7 * t).sin());
        let target = self.target + DVec3::new(0.6 * (0.23 * t).sin(), 0.2 * (0.31 * t).sin(), 0.0);
        look_at(c, target)
    }
}

/// What an item is.
#[derive(Clone, Debug, PartialEq)]
pub struct Item {
    /// Shape in the item frame.
    pub mesh: Mesh,
    /// Motion.
    pub motion: ItemMotion,
    /// Texture.
    pub texture: SolidTexture,
}

/// A human.
#[derive(Clone, Debug, PartialEq)]
pub struct Human {
    /// Gait.
    pub walk: Walk,
    /// Texture (evaluated on the rest-pose body, so it sticks to the skin).
    pub texture: SolidTexture,
}

/// A complete scene.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Static geometry.
    pub room: Mesh,
    /// Its texture.
    pub room_texture: SolidTexture,
    /// Moving rigid items (instance ids 1, 2, …).
    pub items: Vec<Item>,
    /// Humans (instance ids after the items).
    pub humans: Vec<Human>,
    /// The body model the humans use.
    pub body: BodyModel,
    /// Camera.
    pub camera: CameraMotion,
}

/// Named scenes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScenePreset {
    /// The room alone (static-SLAM check).
    StaticRoom,
    /// A box sliding and turning, a ball swinging (Bonn moving_box-like).
    MovingBox,
    /// One person walking across (TUM walking_xyz-like).
    WalkingHuman,
    /// Two people and a box.
    Crowd,
    /// One person walking, the camera on a half sphere around the room's middle (TUM
    /// walking_halfsphere-like).
    WalkingHalfsphere,
    /// The camera following a walking person (Bonn person_tracking-like).
    PersonTracking,
}

impl std::str::FromStr for ScenePreset {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "static_room" => Ok(Self::StaticRoom),
            "moving_box" => Ok(Self::MovingBox),
            "walking_human" => Ok(Self::WalkingHuman),
            "crowd" => Ok(Self::Crowd),
            "walking_halfsphere" => Ok(Self::WalkingHalfsphere),
            "person_tracking" => Ok(Self::PersonTracking),
            o => Err(format!(
                "unknown preset {o:?} (static_room, moving_box, walking_human, crowd, \
                 walking_halfsphere, person_tracking)"
            )),
        }
    }
}

impl Scene {
    /// The scene of a preset; `seed` varies textures and motion phases.
    pub fn preset(p: ScenePreset, seed: u64) -> Self {
        let mut rng = fastrand::Rng::with_seed(seed);
        let mut tex = |f: f64, a: [f32; 3], b: [f32; 3]| SolidTexture {
            seed: rng.u64(..),
            frequency: f,
            palette: [a, b],
        };
        let room_texture = tex(3.0, [0.25, 0.22, 0.18], [0.85, 0.8, 0.7]);
        let box_item = |t: SolidTexture, phase: f64| Item {
            mesh: Mesh::cuboid(DVec3::new(0.25, 0.2, 0.2), 2),
            motion: ItemMotion {
                centre: DVec3::new(0.3, 0.9, 2.6),
                axis: DVec3::new(0.5, 0.05, 0.2 * phase.cos()),
                frequency: 0.15,
                spin: DVec3::new(0.0, 0.6, 0.1),
            },
            texture: t,
        };
        let walk = |from: [f64; 3], to: [f64; 3], speed: f64| Walk {
            from: DVec3::from_array(from),
            to: DVec3::from_array(to),
            speed,
            cadence: 1.8,
        };
        let (mut items, mut humans) = (Vec::new(), Vec::new());
        match p {
            ScenePreset::StaticRoom => {}
            ScenePreset::MovingBox => {
                items.push(box_item(tex(8.0, [0.7, 0.2, 0.1], [0.95, 0.75, 0.3]), 0.3));
                items.push(Item {
                    mesh: Mesh::sphere(0.18, 12, 18),
                    motion: ItemMotion {
                        centre: DVec3::new(-0.8, 1.4, 3.0),
                        axis: DVec3::new(0.0, 0.3, 0.3),
                        frequency: 0.25,
                        spin: DVec3::new(0.3, 0.0, 0.4),
                    },
                    texture: tex(10.0, [0.1, 0.3, 0.7], [0.6, 0.85, 0.95]),
                });
            }
            ScenePreset::WalkingHuman
            | ScenePreset::WalkingHalfsphere
            | ScenePreset::PersonTracking => {
                humans.push(Human {
                    walk: walk([-1.6, 0.0, 3.2], [1.6, 0.0, 2.6], 0.5),
                    texture: tex(6.0, [0.2, 0.25, 0.45], [0.8, 0.6, 0.5]),
                });
            }
            ScenePreset::Crowd => {
                humans.push(Human {
                    walk: walk([-1.8, 0.0, 3.4], [1.5, 0.0, 2.4], 0.45),
                    texture: tex(6.0, [0.2, 0.25, 0.45], [0.8, 0.6, 0.5]),
                });
                humans.push(Human {
                    walk: walk([1.8, 0.0, 3.8], [-1.2, 0.0, 3.9], 0.4),
                    texture: tex(6.0, [0.45, 0.15, 0.15], [0.9, 0.8, 0.6]),
                });
                items.push(box_item(tex(8.0, [0.7, 0.2, 0.1], [0.95, 0.75, 0.3]), 1.1));
            }
        }
        let camera = match p {
            ScenePreset::WalkingHalfsphere => CameraMotion::HalfSphere {
                centre: DVec3::new(0.0, 1.0, 3.3),
                radius: 2.0,
                period_s: 12.0,
            },
            ScenePreset::PersonTracking => CameraMotion::Follow {
                human: 0,
                distance: 1.8,
                height: 1.5,
            },
            _ => CameraMotion::Handheld(CameraPath {
                centre: DVec3::new(0.0, 1.45, 0.9),
                drift: DVec3::new(0.35, 0.05, 0.25),
                target: DVec3::new(0.0, 1.1, 4.0),
                shake: 0.004,
            }),
        };
        Self {
            room: room(),
            room_texture,
            items,
            humans,
            body: open_body(),
            camera,
        }
    }
}
