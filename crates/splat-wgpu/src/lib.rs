//! GPU backend of the pgslam Gaussian rasterizer: WGSL compute kernels run through wgpu, in parity with splat-core.
//!
//! Status: not built yet (issue: splat-wgpu). Scope: projection, tile binning, GPU radix sort,
//! forward rasterisation (colour, depth, alpha, top-K contributors) and backward (per-Gaussian and pose
//! gradients) as WGSL kernels in the workspace's `shaders/`, implementing splat-core's rasterizer
//! interface, validated against the CPU reference on Mesa's lavapipe.
