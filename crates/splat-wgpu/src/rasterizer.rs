//! [`GpuRasterizer`]: splat-core's [`Rasterizer`] on the device. A render is two submissions
//! — projection and tile counts (then one 8-byte readback: intersections and visible count),
//! and binning, sorting and blending (then the images) — and a backward pass one more (then
//! the gradients). Its state stays on the device for the backward pass of the latest view.

use std::sync::atomic::{AtomicU64, Ordering};

use splat_core::render::RenderStats;
use splat_core::{
    Camera, Contributors, GaussianCloud, Gradients, Image, ImageGrads, Mask, PixelRect, Rasterizer,
    Render, RenderOptions, Twist,
};

use crate::bin::Bins;
use crate::bytes::{from_f32, from_u32, to_f32, to_u32};
use crate::pool::{Pool, READBACK, STORAGE, UNIFORM};
use crate::project::{WORKGROUP, camera_uniform};
use crate::{Error, Gpu};

/// Tile edge (the blend kernels' workgroup size).
const TILE: u32 = 16;
/// Floats per Gaussian written by `project_backward.wgsl`.
const GRAD_FLOATS: usize = 24;
/// Screen-space gradient slots per splat.
const SPLAT_SLOTS: u64 = 10;

/// Tags of views, unique across rasterizers in the process.
static NEXT_TAG: AtomicU64 = AtomicU64::new(1);

/// What the backward pass of the latest view needs besides the pooled buffers.
pub(crate) struct LastView {
    tag: u64,
    n: usize,
    region: PixelRect,
    tiles: (u32, u32),
    camera_uniform: Vec<u8>,
    values: wgpu::Buffer,
    ranges: wgpu::Buffer,
    /// The intersections, and for the backward's fixed-order sums: each Gaussian's first key
    /// in emission order (`n + 1` entries) and where each key was sorted to.
    intersections: u32,
    offsets: wgpu::Buffer,
    sorted_at: wgpu::Buffer,
}

/// What the first submission of a render leaves on the device, and the counts it read back.
struct Projected {
    n: u32,
    splats: wgpu::Buffer,
    grid: wgpu::Buffer,
    active: wgpu::Buffer,
    offsets: wgpu::Buffer,
    intersections: u32,
    visible: u32,
}

/// The bytes the second submission of a render reads back.
struct Blended {
    color_alpha: Vec<u8>,
    depth: Vec<u8>,
    counters: Vec<u8>,
    top_ids: Vec<u8>,
    top_weights: Vec<u8>,
}

/// The GPU rasterizer: forward and backward kernels with buffers that persist across calls.
pub struct GpuRasterizer {
    pub(crate) gpu: Gpu,
    pool: Pool,
    pub(crate) last: Option<LastView>,
}

impl GpuRasterizer {
    /// A rasterizer on `gpu`.
    pub fn new(gpu: Gpu) -> Self {
        Self {
            gpu,
            pool: Pool::default(),
            last: None,
        }
    }

    /// The device it runs on.
    pub fn gpu(&self) -> &Gpu {
        &self.gpu
    }

    /// Device bytes allocated so far: constant over an optimisation loop once the first step
    /// has sized the buffers.
    pub fn allocated_bytes(&self) -> u64 {
        self.pool.allocated
    }

    pub(crate) fn encoder(&self) -> wgpu::CommandEncoder {
        self.gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor::default())
    }

    pub(crate) fn buffer(
        &mut self,
        key: (&'static str, u32),
        size: u64,
        usage: wgpu::BufferUsages,
    ) -> Result<wgpu::Buffer, Error> {
        self.pool
            .get(&self.gpu.device, self.gpu.max_binding, key, size, usage)
    }

    /// A pooled buffer holding `bytes` once the next submission runs.
    pub(crate) fn upload(
        &mut self,
        key: (&'static str, u32),
        bytes: &[u8],
        usage: wgpu::BufferUsages,
    ) -> Result<wgpu::Buffer, Error> {
        let b = self.buffer(key, bytes.len() as u64, usage)?;
        if !bytes.is_empty() {
            self.gpu.queue.write_buffer(&b, 0, bytes);
        }
        Ok(b)
    }

    fn forward(
        &mut self,
        cloud: &GaussianCloud,
        camera: &Camera,
        opts: &RenderOptions,
    ) -> Result<Render, Error> {
        let region = splat_core::render::check_inputs(cloud, camera, opts)?;
        self.last = None;
        let n = cloud.len();
        let tiles = (region.width.div_ceil(TILE), region.height.div_ceil(TILE));
        let uniform = camera_uniform(camera, opts, region, n);
        let projected = self.project_and_count(cloud, opts, region, tiles, &uniform)?;
        let (bins, out) = self.blend(&projected, camera, opts, region, tiles)?;
        let (w, h) = (region.width, region.height);
        let ca = to_f32(&out.color_alpha);
        let color = Image::from_vec(
            w,
            h,
            ca.chunks_exact(4).map(|c| [c[0], c[1], c[2]]).collect(),
        )?;
        let alpha = Image::from_vec(w, h, ca.chunks_exact(4).map(|c| c[3]).collect())?;
        let depth = Image::from_vec(w, h, to_f32(&out.depth))?;
        let k = opts.top_k;
        let contributors = (k > 0)
            .then(|| Contributors::new(k, w, to_u32(&out.top_ids), to_f32(&out.top_weights)))
            .transpose()?;
        let tag = NEXT_TAG.fetch_add(1, Ordering::Relaxed);
        self.last = Some(LastView {
            tag,
            n,
            region,
            tiles,
            camera_uniform: uniform,
            values: bins.values,
            ranges: bins.ranges,
            intersections: projected.intersections,
            offsets: projected.offsets.clone(),
            sorted_at: bins.sorted_at,
        });
        let stats = RenderStats {
            visible: projected.visible as usize,
            intersections: projected.intersections as usize,
            fragments: u64::from(to_u32(&out.counters)[0]),
        };
        Ok(Render::from_backend(
            color,
            depth,
            alpha,
            contributors,
            stats,
            tag,
        )?)
    }

    /// Submission 1 of a render: projection and tile counts, read back as the number of
    /// intersections (which sizes the sort) and of visible Gaussians.
    fn project_and_count(
        &mut self,
        cloud: &GaussianCloud,
        opts: &RenderOptions,
        region: PixelRect,
        (tiles_x, tiles_y): (u32, u32),
        uniform: &[u8],
    ) -> Result<Projected, Error> {
        let n = cloud.len();
        let mut enc = self.encoder();
        let splats = self.encode_projection(&mut enc, cloud, uniform)?;
        let grid = self.upload(
            ("grid", 0),
            &from_u32(&[
                region.x,
                region.y,
                region.width,
                region.height,
                tiles_x,
                tiles_y,
                n as u32,
                u32::from(opts.mask.is_some()),
            ]),
            UNIFORM,
        )?;
        let active = match opts.mask {
            Some(mask) => {
                let flags = active_tiles(mask, region, tiles_x, tiles_y);
                self.upload(("active", 0), &from_u32(&flags), STORAGE)?
            }
            None => self.buffer(("active", 0), 4, STORAGE)?,
        };
        let (offsets, stats) = self.encode_counts(&mut enc, (&grid, &active), &splats, n as u32)?;
        let staging = self.buffer(("staging", 0), 8, READBACK)?;
        let counted = self.gpu.read(
            enc,
            &staging,
            &[(&offsets, 4 * n as u64, 4), (&stats, 0, 4)],
        )?;
        Ok(Projected {
            n: n as u32,
            splats,
            grid,
            active,
            offsets,
            intersections: to_u32(&counted[0])[0],
            visible: to_u32(&counted[1])[0],
        })
    }

    /// Submission 2 of a render: keys, sort, tile ranges and blending, read back as images.
    fn blend(
        &mut self,
        p: &Projected,
        camera: &Camera,
        opts: &RenderOptions,
        region: PixelRect,
        (tiles_x, tiles_y): (u32, u32),
    ) -> Result<(Bins, Blended), Error> {
        let mut enc = self.encoder();
        let bins = self.encode_bins(
            &mut enc,
            (&p.grid, &p.active),
            &p.splats,
            &p.offsets,
            (p.n, p.intersections, tiles_x * tiles_y),
        )?;
        let k = opts.top_k as u32;
        let width = camera.intrinsics.width;
        let mut params = from_u32(&[
            region.x,
            region.y,
            region.width,
            region.height,
            tiles_x,
            k,
            u32::from(opts.mask.is_some()),
            width,
        ]);
        params.extend(from_f32(&[
            opts.background[0],
            opts.background[1],
            opts.background[2],
            opts.min_alpha,
        ]));
        let params = self.upload(("raster_params", 0), &params, UNIFORM)?;
        let mask = match opts.mask {
            Some(m) => {
                let v: Vec<u32> = m.as_slice().iter().map(|&b| u32::from(b)).collect();
                self.upload(("mask", 0), &from_u32(&v), STORAGE)?
            }
            None => self.buffer(("mask", 0), 4, STORAGE)?,
        };
        let px = u64::from(region.width) * u64::from(region.height);
        let color_alpha = self.buffer(("color_alpha", 0), 16 * px, STORAGE)?;
        let depth = self.buffer(("depth", 0), 4 * px, STORAGE)?;
        let t_final = self.buffer(("t_final", 0), 4 * px, STORAGE)?;
        let last = self.buffer(("last", 0), 4 * px, STORAGE)?;
        let top_bytes = 4 * px * u64::from(k);
        let top_ids = self.buffer(("top_ids", 0), top_bytes, STORAGE)?;
        let top_weights = self.buffer(("top_weights", 0), top_bytes, STORAGE)?;
        let counters = self.buffer(("counters", 0), 16, STORAGE)?;
        enc.clear_buffer(&counters, 0, None);
        self.gpu.pass(
            &mut enc,
            &self.gpu.kernels.rasterize,
            &[
                (0, &params),
                (1, &p.splats),
                (2, &bins.values),
                (3, &bins.ranges),
                (4, &mask),
                (5, &color_alpha),
                (6, &depth),
                (7, &t_final),
                (8, &last),
                (9, &top_ids),
                (10, &top_weights),
                (11, &counters),
            ],
            (tiles_x, tiles_y),
        );
        let staging = self.buffer(("staging", 0), 24 * px + 2 * top_bytes + 4, READBACK)?;
        let mut out = self
            .gpu
            .read(
                enc,
                &staging,
                &[
                    (&color_alpha, 0, 16 * px),
                    (&depth, 0, 4 * px),
                    (&counters, 0, 4),
                    (&top_ids, 0, top_bytes),
                    (&top_weights, 0, top_bytes),
                ],
            )?
            .into_iter();
        let mut next = || out.next().expect("one readback per buffer");
        let blended = Blended {
            color_alpha: next(),
            depth: next(),
            counters: next(),
            top_ids: next(),
            top_weights: next(),
        };
        Ok((bins, blended))
    }

    fn backward_pass(
        &mut self,
        view: &Render,
        cloud: &GaussianCloud,
        grads: &ImageGrads,
    ) -> Result<Gradients, Error> {
        let stale = || {
            Error::Input(splat_core::Error::Unsupported {
                reason: "backward of a view that is not this GPU rasterizer's latest render \
                         (its device state is gone: render it again)"
                    .into(),
            })
        };
        let last = self.last.as_ref().ok_or_else(stale)?;
        if view.backend_tag() != Some(last.tag) {
            return Err(stale());
        }
        if cloud.len() != last.n {
            return Err(Error::Input(splat_core::Error::SizeMismatch {
                what: "cloud passed to backward".into(),
                expected: format!("{} Gaussians (as rendered)", last.n),
                got: cloud.len().to_string(),
            }));
        }
        let (w, h) = (last.region.width, last.region.height);
        grads.check_size(w, h)?;
        let (n, tiles, uniform) = (last.n, last.tiles, last.camera_uniform.clone());
        let (values, ranges) = (last.values.clone(), last.ranges.clone());
        let (offsets, sorted_at) = (last.offsets.clone(), last.sorted_at.clone());
        let intersections = u64::from(last.intersections);
        let px = w as usize * h as usize;
        let mut v_ca = vec![0.0f32; 4 * px];
        for i in 0..px {
            if let Some(g) = grads.color {
                v_ca[4 * i..4 * i + 3].copy_from_slice(&g.as_slice()[i]);
            }
            if let Some(g) = grads.alpha {
                v_ca[4 * i + 3] = g.as_slice()[i];
            }
        }
        let v_d = grads
            .depth
            .map_or_else(|| vec![0.0; px], |g| g.as_slice().to_vec());

        let (camera, gaussians) = self.upload_scene(cloud, &uniform)?;
        let v_ca = self.upload(("v_color_alpha", 0), &from_f32(&v_ca), STORAGE)?;
        let v_d = self.upload(("v_depth", 0), &from_f32(&v_d), STORAGE)?;
        let partials = self.buffer(
            ("partial_grads", 0),
            4 * SPLAT_SLOTS * intersections,
            STORAGE,
        )?;
        let splat_grads = self.buffer(("splat_grads", 0), 4 * SPLAT_SLOTS * n as u64, STORAGE)?;
        let reduce_params = self.upload(
            ("reduce_params", 0),
            &from_u32(&[n as u32, 0, 0, 0]),
            UNIFORM,
        )?;
        let out_bytes = 4 * (GRAD_FLOATS * n) as u64;
        let out = self.buffer(("gaussian_grads", 0), out_bytes, STORAGE)?;
        let [params, splats, t_final, last_buf] = [
            ("raster_params", 0),
            ("splats", 0),
            ("t_final", 0),
            ("last", 0),
        ]
        .map(|key| self.pool.existing(key));
        let (Some(params), Some(splats), Some(t_final), Some(last_buf)) =
            (params, splats, t_final, last_buf)
        else {
            return Err(stale());
        };
        let mut enc = self.encoder();
        enc.clear_buffer(&partials, 0, None);
        self.gpu.pass(
            &mut enc,
            &self.gpu.kernels.rasterize_backward,
            &[
                (0, &params),
                (1, &splats),
                (2, &values),
                (3, &ranges),
                (4, &t_final),
                (5, &last_buf),
                (6, &v_ca),
                (7, &v_d),
                (8, &partials),
            ],
            tiles,
        );
        self.gpu.pass(
            &mut enc,
            &self.gpu.kernels.reduce_grads,
            &[
                (0, &reduce_params),
                (1, &offsets),
                (2, &sorted_at),
                (3, &partials),
                (4, &splat_grads),
            ],
            self.gpu.grid((n as u32).div_ceil(WORKGROUP)),
        );
        self.gpu.pass(
            &mut enc,
            &self.gpu.kernels.project_backward,
            &[
                (0, &camera),
                (1, &gaussians),
                (2, &splats),
                (3, &splat_grads),
                (4, &out),
            ],
            self.gpu.grid((n as u32).div_ceil(WORKGROUP)),
        );
        let staging = self.buffer(("staging", 0), out_bytes, READBACK)?;
        let bytes = self.gpu.read(enc, &staging, &[(&out, 0, out_bytes)])?;
        Ok(gradients(&to_f32(&bytes[0])))
    }
}

/// Per tile of `region`, 1 where `mask` selects one of its pixels.
fn active_tiles(mask: &Mask, region: PixelRect, tiles_x: u32, tiles_y: u32) -> Vec<u32> {
    let mut flags = vec![0u32; (tiles_x * tiles_y) as usize];
    for y in 0..region.height {
        for x in 0..region.width {
            if *mask.get(region.x + x, region.y + y) {
                flags[((y / TILE) * tiles_x + x / TILE) as usize] = 1;
            }
        }
    }
    flags
}

/// Gradients from `project_backward.wgsl`'s per-Gaussian rows; the pose parts are summed in
/// f64 in index order.
fn gradients(rows: &[f32]) -> Gradients {
    let rows: Vec<&[f32]> = rows.chunks_exact(GRAD_FLOATS).collect();
    let v3 = |r: &[f32], o: usize| glam::Vec3::new(r[o], r[o + 1], r[o + 2]);
    let mut pose = [0.0f64; 6];
    for r in &rows {
        for (k, p) in pose.iter_mut().enumerate() {
            *p += f64::from(r[14 + k]);
        }
    }
    Gradients {
        means: rows.iter().map(|r| v3(r, 0)).collect(),
        log_scales: rows.iter().map(|r| v3(r, 3)).collect(),
        rotations: rows
            .iter()
            .map(|r| glam::Vec4::new(r[6], r[7], r[8], r[9]))
            .collect(),
        opacity_logits: rows.iter().map(|r| r[10]).collect(),
        sh_dc: rows.iter().map(|r| v3(r, 11)).collect(),
        pose: Twist::from_array(pose),
        mean2d_norm: rows.iter().map(|r| r[20]).collect(),
        visible: rows.iter().map(|r| r[21] == 1.0).collect(),
    }
}

impl Rasterizer for GpuRasterizer {
    fn name(&self) -> &'static str {
        "wgpu"
    }

    fn render(
        &mut self,
        cloud: &GaussianCloud,
        camera: &Camera,
        opts: &RenderOptions,
    ) -> splat_core::Result<Render> {
        Ok(self.forward(cloud, camera, opts)?)
    }

    fn backward(
        &mut self,
        view: &Render,
        cloud: &GaussianCloud,
        grads: &ImageGrads,
    ) -> splat_core::Result<Gradients> {
        Ok(self.backward_pass(view, cloud, grads)?)
    }
}
