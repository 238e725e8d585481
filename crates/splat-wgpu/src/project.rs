//! The projection kernel: uploads the cloud and camera, runs `shaders/project.wgsl`, reads
//! the splats back.

use glam::Mat3;
use splat_core::{Camera, GaussianCloud, RenderOptions, ScreenSplat};
use wgpu::util::DeviceExt;

use crate::{Error, Gpu, shaders};

/// Screen-space dilation and Jacobian clamp margin: the values splat-core's projection uses.
const DILATION: f32 = 0.3;
const FOV_MARGIN: f32 = 0.3;
/// Invocations per workgroup (the shader's `@workgroup_size`).
const WORKGROUP: u32 = 64;
/// Bytes per output splat (four vec4).
const SPLAT_BYTES: u64 = 64;

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

impl Gpu {
    /// Projects every Gaussian as [`splat_core::project_splats`] does, on the GPU.
    ///
    /// # Errors
    /// The same input errors as splat-core, or a readback failure.
    pub fn project(
        &self,
        cloud: &GaussianCloud,
        camera: &Camera,
        opts: &RenderOptions,
    ) -> Result<Vec<Option<ScreenSplat>>, Error> {
        // The CPU checks define what is valid input; run them, not a copy of them.
        splat_core::project_splats(&GaussianCloud::new(), camera, opts)?;
        cloud.validate()?;
        let n = cloud.len();
        if n == 0 {
            return Ok(Vec::new());
        }
        let k = camera.intrinsics;
        let pose = camera.camera_from_world;
        let rot = Mat3::from_quat(pose.rotation.as_quat());
        let t = pose.translation.as_vec3();
        let (w, h) = (k.width as f32, k.height as f32);
        let (tan_x, tan_y) = (0.5 * w / k.fx, 0.5 * h / k.fy);
        let region = opts.region.unwrap_or(splat_core::PixelRect {
            x: 0,
            y: 0,
            width: k.width,
            height: k.height,
        });
        if (region.x, region.y, region.width, region.height) != (0, 0, k.width, k.height) {
            return Err(Error::Unsupported(
                "a render region (the GPU projection covers the whole image)",
            ));
        }
        let mut uniform = f32_bytes(&[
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
        for v in [k.width, k.height, n as u32, 0] {
            uniform.extend(v.to_le_bytes());
        }
        let mut gaussians = Vec::with_capacity(n * 16);
        for i in 0..n {
            let (m, s, q) = (cloud.means[i], cloud.log_scales[i], cloud.rotations[i]);
            let c = cloud.sh_dc[i];
            gaussians.extend_from_slice(&[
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
        let dev = &self.device;
        let camera_buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("camera"),
            contents: &uniform,
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let gauss_buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("gaussians"),
            contents: &f32_bytes(&gaussians),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let out_size = n as u64 * SPLAT_BYTES;
        let out_buf = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("splats"),
            size: out_size,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        self.dispatch(
            "project.wgsl",
            shaders::PROJECT,
            &[&camera_buf, &gauss_buf, &out_buf],
            ((n as u32).div_ceil(WORKGROUP), 1),
        );
        let bytes = self.read(&out_buf, out_size)?;
        let word = |o: usize| [bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]];
        let f = |o: usize| f32::from_le_bytes(word(o));
        let int = |o: usize| i32::from_le_bytes(word(o));
        Ok((0..n)
            .map(|i| {
                let o = i * SPLAT_BYTES as usize;
                (f(o + 28) == 1.0).then(|| ScreenSplat {
                    mean: [f(o), f(o + 4)],
                    conic: [f(o + 16), f(o + 20), f(o + 24)],
                    opacity: f(o + 12),
                    color: [f(o + 32), f(o + 36), f(o + 40)],
                    depth: f(o + 8),
                    footprint: [int(o + 48), int(o + 52), int(o + 56), int(o + 60)],
                })
            })
            .collect())
    }
}
