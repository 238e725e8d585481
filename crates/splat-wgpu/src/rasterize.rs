//! Forward rendering on the GPU: projection kernel, tile binning (on the host for now — the
//! GPU sort comes next), and the rasterisation kernel `shaders/rasterize.wgsl`.

use splat_core::{Camera, DepthImage, GaussianCloud, Image, RenderOptions, RgbImage, ScreenSplat};
use wgpu::util::DeviceExt;

use crate::{Error, Gpu, shaders};

/// Tile edge (the shader's workgroup size).
const TILE: u32 = 16;

/// Colour, depth and alpha as [`splat_core::Render`] defines them.
pub struct GpuRender {
    /// Colour plus T_N·background.
    pub color: RgbImage,
    /// d_p = Σ d_i α_i T_i (not normalised).
    pub depth: DepthImage,
    /// 1 − T_N.
    pub alpha: Image<f32>,
}

/// (tile, depth, id) keys of every splat–tile intersection, sorted front to back per tile
/// with ties broken by id (splat-core's order), flattened into ids and per-tile ranges.
fn bin(splats: &[Option<ScreenSplat>], tiles_x: u32, tiles_y: u32) -> (Vec<u32>, Vec<u32>) {
    let mut keys: Vec<(u32, u32, u32)> = Vec::new();
    for (i, s) in splats.iter().enumerate() {
        let Some(s) = s else { continue };
        let [x0, y0, x1, y1] = s.footprint;
        if x1 < x0 || y1 < y0 {
            continue;
        }
        for ty in (y0 as u32 / TILE)..=(y1 as u32 / TILE).min(tiles_y - 1) {
            for tx in (x0 as u32 / TILE)..=(x1 as u32 / TILE).min(tiles_x - 1) {
                // Positive depths order like their IEEE bits.
                keys.push((ty * tiles_x + tx, s.depth.to_bits(), i as u32));
            }
        }
    }
    keys.sort_unstable();
    let mut ranges = vec![0u32; 2 * (tiles_x * tiles_y) as usize];
    for (k, (tile, _, _)) in keys.iter().enumerate() {
        let t = *tile as usize;
        if ranges[2 * t + 1] == 0 {
            ranges[2 * t] = k as u32;
        }
        ranges[2 * t + 1] = k as u32 + 1;
    }
    (keys.into_iter().map(|k| k.2).collect(), ranges)
}

fn bytes_f32(v: impl IntoIterator<Item = f32>) -> Vec<u8> {
    v.into_iter().flat_map(f32::to_le_bytes).collect()
}

impl Gpu {
    /// Renders colour, depth and alpha as [`splat_core::render`] does.
    ///
    /// # Errors
    /// The same input errors as splat-core, an option the GPU backend lacks (a region, a mask,
    /// top-K contributors), or a readback failure.
    pub fn render(
        &self,
        cloud: &GaussianCloud,
        camera: &Camera,
        opts: &RenderOptions,
    ) -> Result<GpuRender, Error> {
        if opts.mask.is_some() || opts.top_k > 0 {
            return Err(Error::Unsupported("masks and top-K contributors"));
        }
        let splats = self.project(cloud, camera, opts)?;
        let k = camera.intrinsics;
        let (w, h) = (k.width, k.height);
        let (tiles_x, tiles_y) = (w.div_ceil(TILE), h.div_ceil(TILE));
        let (ids, ranges) = bin(&splats, tiles_x, tiles_y);
        let splat_bytes: Vec<u8> = splats
            .iter()
            .flat_map(|s| {
                let s = s.unwrap_or(ScreenSplat {
                    mean: [0.0; 2],
                    conic: [0.0; 3],
                    opacity: 0.0,
                    color: [0.0; 3],
                    depth: 0.0,
                    footprint: [0, 0, -1, -1],
                });
                let mut b = bytes_f32([
                    s.mean[0], s.mean[1], s.depth, s.opacity, s.conic[0], s.conic[1], s.conic[2],
                    1.0, s.color[0], s.color[1], s.color[2], 0.0,
                ]);
                b.extend(s.footprint.iter().flat_map(|v| v.to_le_bytes()));
                b
            })
            .collect();
        let mut params: Vec<u8> = [w, h, tiles_x, 0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        params.extend(bytes_f32([
            opts.background[0],
            opts.background[1],
            opts.background[2],
            opts.min_alpha,
        ]));
        let dev = &self.device;
        let storage = |label: &str, contents: &[u8]| {
            // wgpu refuses zero-sized bindings; an empty list still gets one word.
            let contents = if contents.is_empty() {
                &[0u8; 4][..]
            } else {
                contents
            };
            dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage: wgpu::BufferUsages::STORAGE,
            })
        };
        let params_buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: &params,
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let splat_buf = storage("splats", &splat_bytes);
        let ids_buf = storage(
            "ids",
            &ids.iter()
                .flat_map(|v| v.to_le_bytes())
                .collect::<Vec<u8>>(),
        );
        let ranges_buf = storage(
            "ranges",
            &ranges
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect::<Vec<u8>>(),
        );
        let n = u64::from(w) * u64::from(h);
        let output = |label: &str, size: u64| {
            dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            })
        };
        let (color_buf, depth_buf) = (output("color_alpha", 16 * n), output("depth", 4 * n));
        self.dispatch(
            "rasterize.wgsl",
            shaders::RASTERIZE,
            &[
                &params_buf,
                &splat_buf,
                &ids_buf,
                &ranges_buf,
                &color_buf,
                &depth_buf,
            ],
            (tiles_x, tiles_y),
        );
        let ca = self.read(&color_buf, 16 * n)?;
        let dp = self.read(&depth_buf, 4 * n)?;
        let f = |b: &[u8], o: usize| f32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
        let px = n as usize;
        let color = (0..px)
            .map(|i| [f(&ca, 16 * i), f(&ca, 16 * i + 4), f(&ca, 16 * i + 8)])
            .collect();
        let alpha = (0..px).map(|i| f(&ca, 16 * i + 12)).collect();
        let depth = (0..px).map(|i| f(&dp, 4 * i)).collect();
        Ok(GpuRender {
            color: Image::from_vec(w, h, color)?,
            depth: Image::from_vec(w, h, depth)?,
            alpha: Image::from_vec(w, h, alpha)?,
        })
    }
}
