//! An independent triangle rasteriser for the synthetic sequences — deliberately not the splat
//! renderer, so the test data is not made by what it tests: near-plane clipping, a z-buffer,
//! perspective-correct interpolation, and per pixel the surface, face and barycentric
//! coordinates of what it sees (from which exact flow follows).

use glam::DVec3;
use splat_core::{Intrinsics, Pose};

/// Anything drawn: triangles in the world frame with a colour function.
pub struct Surface<'a> {
    /// Vertices in the world frame.
    pub vertices: &'a [DVec3],
    /// Triangles.
    pub faces: &'a [[u32; 3]],
    /// Positions the texture is evaluated at (object space), one per vertex.
    pub texture_coords: &'a [DVec3],
    /// Albedo at a texture position.
    pub albedo: &'a (dyn Fn(DVec3) -> [f32; 3] + Sync),
    /// Instance id written to the mask (0 = background).
    pub instance: u16,
}

/// What one pixel sees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Index of the surface in the list rendered.
    pub surface: u16,
    /// Face of that surface.
    pub face: u32,
    /// Perspective-correct barycentric coordinates on the face.
    pub bary: [f64; 3],
}

/// A rendered view.
pub struct Raster {
    /// Width, height.
    pub width: usize,
    /// See `width`.
    pub height: usize,
    /// Camera-frame z (m); +∞ where nothing is hit.
    pub depth: Vec<f64>,
    /// Linear RGB in [0, 1].
    pub color: Vec<[f32; 3]>,
    /// Instance id per pixel.
    pub instance: Vec<u16>,
    /// Surface point per pixel.
    pub hit: Vec<Option<Hit>>,
}

/// Nearest depth drawn; closer geometry is clipped.
const NEAR: f64 = 0.05;
/// Light direction (camera-independent, world frame) for simple Lambert shading.
const LIGHT: DVec3 = DVec3::new(0.3, 0.8, -0.5);

/// A vertex in camera space with its barycentric weights on the original triangle.
#[derive(Clone, Copy)]
struct ClipVertex {
    p: DVec3,
    w: [f64; 3],
}

/// Clips a camera-space triangle to z ≥ NEAR (Sutherland–Hodgman).
fn clip(tri: [ClipVertex; 3]) -> Vec<ClipVertex> {
    let mut out = Vec::with_capacity(4);
    for i in 0..3 {
        let (a, b) = (tri[i], tri[(i + 1) % 3]);
        let (ina, inb) = (a.p.z >= NEAR, b.p.z >= NEAR);
        if ina {
            out.push(a);
        }
        if ina != inb {
            let t = (NEAR - a.p.z) / (b.p.z - a.p.z);
            out.push(ClipVertex {
                p: a.p + (b.p - a.p) * t,
                w: std::array::from_fn(|k| a.w[k] + (b.w[k] - a.w[k]) * t),
            });
        }
    }
    out
}

/// Renders `surfaces` seen by a camera (`camera_from_world`).
pub fn rasterize(k: &Intrinsics, camera_from_world: &Pose, surfaces: &[Surface<'_>]) -> Raster {
    let (w, h) = (k.width as usize, k.height as usize);
    let mut r = Raster {
        width: w,
        height: h,
        depth: vec![f64::INFINITY; w * h],
        color: vec![[0.0; 3]; w * h],
        instance: vec![0; w * h],
        hit: vec![None; w * h],
    };
    let (fx, fy, cx, cy) = (
        f64::from(k.fx),
        f64::from(k.fy),
        f64::from(k.cx),
        f64::from(k.cy),
    );
    let light = LIGHT.normalize();
    for (si, s) in surfaces.iter().enumerate() {
        for (fi, f) in s.faces.iter().enumerate() {
            let world = f.map(|i| s.vertices[i as usize]);
            let normal = (world[1] - world[0])
                .cross(world[2] - world[0])
                .normalize_or_zero();
            let cam: [ClipVertex; 3] = std::array::from_fn(|i| ClipVertex {
                p: camera_from_world.transform_point(world[i]),
                w: std::array::from_fn(|k| f64::from(u8::from(k == i))),
            });
            let poly = clip(cam);
            if poly.len() < 3 {
                continue;
            }
            let shade = (0.55 + 0.45 * normal.dot(light).abs()) as f32;
            for t in 1..poly.len() - 1 {
                draw(
                    &mut r,
                    [poly[0], poly[t], poly[t + 1]],
                    (fx, fy, cx, cy),
                    |bary| {
                        let tc: DVec3 = (0..3)
                            .map(|i| bary[i] * s.texture_coords[f[i] as usize])
                            .sum();
                        let a = (s.albedo)(tc);
                        (
                            a.map(|c| c * shade),
                            s.instance,
                            Hit {
                                surface: si as u16,
                                face: fi as u32,
                                bary,
                            },
                        )
                    },
                );
            }
        }
    }
    r
}

/// Scan-converts one clipped camera-space triangle; `shade` gets the perspective-correct
/// barycentrics on the original face.
fn draw(
    r: &mut Raster,
    tri: [ClipVertex; 3],
    (fx, fy, cx, cy): (f64, f64, f64, f64),
    shade: impl Fn([f64; 3]) -> ([f32; 3], u16, Hit),
) {
    let s: [(f64, f64); 3] = tri.map(|v| (fx * v.p.x / v.p.z + cx, fy * v.p.y / v.p.z + cy));
    let area = (s[1].0 - s[0].0) * (s[2].1 - s[0].1) - (s[2].0 - s[0].0) * (s[1].1 - s[0].1);
    if area.abs() < 1e-12 {
        return;
    }
    let (w, h) = (r.width as f64, r.height as f64);
    let x0 = s
        .iter()
        .map(|p| p.0)
        .fold(f64::INFINITY, f64::min)
        .floor()
        .max(0.0);
    let x1 = s
        .iter()
        .map(|p| p.0)
        .fold(f64::NEG_INFINITY, f64::max)
        .ceil()
        .min(w - 1.0);
    let y0 = s
        .iter()
        .map(|p| p.1)
        .fold(f64::INFINITY, f64::min)
        .floor()
        .max(0.0);
    let y1 = s
        .iter()
        .map(|p| p.1)
        .fold(f64::NEG_INFINITY, f64::max)
        .ceil()
        .min(h - 1.0);
    if x0 > x1 || y0 > y1 {
        return;
    }
    let inv_z = tri.map(|v| 1.0 / v.p.z);
    for y in y0 as usize..=y1 as usize {
        for x in x0 as usize..=x1 as usize {
            let (px, py) = (x as f64, y as f64);
            let edge =
                |a: (f64, f64), b: (f64, f64)| (b.0 - a.0) * (py - a.1) - (b.1 - a.1) * (px - a.0);
            let l = [
                edge(s[1], s[2]) / area,
                edge(s[2], s[0]) / area,
                edge(s[0], s[1]) / area,
            ];
            if l.iter().any(|v| *v < 0.0) {
                continue;
            }
            // Perspective-correct: interpolate 1/z and attributes / z in screen space.
            let iz: f64 = (0..3).map(|i| l[i] * inv_z[i]).sum();
            let z = 1.0 / iz;
            let i = y * r.width + x;
            if z >= r.depth[i] {
                continue;
            }
            let pc: [f64; 3] = std::array::from_fn(|i| l[i] * inv_z[i] * z);
            // Back to the original face's barycentrics through the clip weights.
            let bary: [f64; 3] = std::array::from_fn(|k| (0..3).map(|i| pc[i] * tri[i].w[k]).sum());
            let (c, inst, hit) = shade(bary);
            r.depth[i] = z;
            r.color[i] = c;
            r.instance[i] = inst;
            r.hit[i] = Some(hit);
        }
    }
}
