//! The projection stage: camera and Gaussians uploaded, `project.wgsl` recorded.

use glam::Mat3;
use splat_core::{Camera, GaussianCloud, PixelRect, RenderOptions, ScreenSplat};

use crate::bytes::{from_f32, from_u32, to_f32};
use crate::pool::{READBACK, STORAGE, UNIFORM};
use crate::{Error, GpuRasterizer};

/// Screen-space dilation and Jacobian clamp margin: the values splat-core's projection uses.
const DILATION: f32 = 0.3;
const FOV_MARGIN: f32 = 0.3;
/// Invocations per workgroup of the per-Gaussian kernels.
pub(crate) const WORKGROUP: u32 = 64;
/// Bytes per screen splat (four vec4) and per uploaded Gaussian (four vec4).
pub(crate) const SPLAT_BYTES: u64 = 64;

/// The `Camera` uniform of `projection.wgsl`.
pub(crate) fn camera_uniform(
    camera: &Camera,
    opts: &RenderOptions,
    region: PixelRect,
    n: usize,
) -> Vec<u8> {
    let k = camera.intrinsics;
    let pose = camera.camera_from_world;
    let rot = Mat3::from_quat(pose.rotation.as_quat());
    let t = pose.translation.as_vec3();
    let (w, h) = (k.width as f32, k.height as f32);
    let (tan_x, tan_y) = (0.5 * w / k.fx, 0.5 * h / k.fy);
    let mut bytes = from_f32(&[
        rot.x_axis.x,
        rot.x_axis.y,
        rot.x_axis.z,
        0.0,
        rot.y_axis.x,
        rot.y_axis.y,
        rot.y_axis.z,
        0.0,
        rot.z_axis.x,
        rot.z_axis.y,
        rot.z_axis.z,
        0.0,
        t.x,
        t.y,
        t.z,
        0.0,
        k.fx,
        k.fy,
        k.cx,
        k.cy,
        k.cx / k.fx + FOV_MARGIN * tan_x,
        (w - k.cx) / k.fx + FOV_MARGIN * tan_x,
        k.cy / k.fy + FOV_MARGIN * tan_y,
        (h - k.cy) / k.fy + FOV_MARGIN * tan_y,
        opts.near_m,
        opts.far_m,
        opts.min_alpha,
        DILATION,
    ]);
    bytes.extend(from_u32(&[
        region.x,
        region.y,
        region.width,
        region.height,
        n as u32,
        0,
        0,
        0,
    ]));
    bytes
}

/// The `Gaussian` array of `projection.wgsl`.
pub(crate) fn gaussian_bytes(cloud: &GaussianCloud) -> Vec<u8> {
    let mut v = Vec::with_capacity(cloud.len() * 16);
    for i in 0..cloud.len() {
        let (m, s, q, c) = (
            cloud.means[i],
            cloud.log_scales[i],
            cloud.rotations[i],
            cloud.sh_dc[i],
        );
        v.extend_from_slice(&[
            m.x,
            m.y,
            m.z,
            0.0,
            s.x,
            s.y,
            s.z,
            0.0,
            q.x,
            q.y,
            q.z,
            q.w,
            cloud.opacity_logits[i],
            c.x,
            c.y,
            c.z,
        ]);
    }
    from_f32(&v)
}

impl GpuRasterizer {
    /// Uploads `cloud` and the camera uniform (kept for the backward pass).
    pub(crate) fn upload_scene(
        &mut self,
        cloud: &GaussianCloud,
        camera_uniform: &[u8],
    ) -> Result<(wgpu::Buffer, wgpu::Buffer), Error> {
        let camera = self.upload(("camera", 0), camera_uniform, UNIFORM)?;
        let gaussians = self.upload(("gaussians", 0), &gaussian_bytes(cloud), STORAGE)?;
        Ok((camera, gaussians))
    }

    /// Records the projection of every Gaussian into the (returned) `splats` buffer.
    pub(crate) fn encode_projection(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        cloud: &GaussianCloud,
        camera_uniform: &[u8],
    ) -> Result<wgpu::Buffer, Error> {
        let n = cloud.len() as u64;
        let (camera, gaussians) = self.upload_scene(cloud, camera_uniform)?;
        let splats = self.buffer(("splats", 0), n * SPLAT_BYTES, STORAGE)?;
        self.gpu.pass(
            enc,
            &self.gpu.kernels.project,
            &[(0, &camera), (1, &gaussians), (2, &splats)],
            self.gpu.grid((n as u32).div_ceil(WORKGROUP)),
        );
        Ok(splats)
    }

    /// Projects every Gaussian as [`splat_core::project_splats`] does, on the GPU (for parity
    /// checks; rendering does not read splats back). Ends the backward pass of the last view.
    ///
    /// # Errors
    /// The same input errors as splat-core, or a device failure.
    pub fn project(
        &mut self,
        cloud: &GaussianCloud,
        camera: &Camera,
        opts: &RenderOptions,
    ) -> Result<Vec<Option<ScreenSplat>>, Error> {
        let region = splat_core::render::check_inputs(cloud, camera, opts)?;
        self.last = None;
        let n = cloud.len();
        if n == 0 {
            return Ok(Vec::new());
        }
        let uniform = camera_uniform(camera, opts, region, n);
        let mut enc = self.encoder();
        let splats = self.encode_projection(&mut enc, cloud, &uniform)?;
        let size = n as u64 * SPLAT_BYTES;
        let staging = self.buffer(("staging", 0), size, READBACK)?;
        let bytes = self.gpu.read(enc, &staging, &[(&splats, 0, size)])?;
        let v = to_f32(&bytes[0]);
        Ok(v.chunks_exact(16)
            .map(|s| {
                (s[7] == 1.0).then(|| ScreenSplat {
                    mean: [s[0], s[1]],
                    conic: [s[4], s[5], s[6]],
                    opacity: s[3],
                    color: [s[8], s[9], s[10]],
                    depth: s[2],
                    footprint: std::array::from_fn(|k| s[12 + k].to_bits() as i32),
                })
            })
            .collect())
    }
}
