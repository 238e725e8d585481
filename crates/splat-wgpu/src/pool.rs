//! Device buffers that persist across renders: each named buffer is allocated once and grows
//! (to the next power of two) only when a render needs more, so an optimisation loop over the
//! same scene allocates nothing after its first step.

use std::collections::HashMap;

use crate::Error;

/// Usage of the buffers the kernels read and write.
pub(crate) const STORAGE: wgpu::BufferUsages = wgpu::BufferUsages::STORAGE
    .union(wgpu::BufferUsages::COPY_SRC)
    .union(wgpu::BufferUsages::COPY_DST);
/// Usage of kernel parameters.
pub(crate) const UNIFORM: wgpu::BufferUsages =
    wgpu::BufferUsages::UNIFORM.union(wgpu::BufferUsages::COPY_DST);
/// Usage of the readback buffer.
pub(crate) const READBACK: wgpu::BufferUsages =
    wgpu::BufferUsages::MAP_READ.union(wgpu::BufferUsages::COPY_DST);

/// Named buffers; `(name, index)` tells apart several of one kind (e.g. one parameter block
/// per prefix-sum level), since a queue write lands before the whole submission runs.
#[derive(Default)]
pub(crate) struct Pool {
    buffers: HashMap<(&'static str, u32), wgpu::Buffer>,
    /// Bytes allocated so far (all buffers, including regrown ones).
    pub allocated: u64,
}

impl Pool {
    /// The buffer `(name, index)` as it is, if it was ever allocated.
    pub fn existing(&self, key: (&'static str, u32)) -> Option<wgpu::Buffer> {
        self.buffers.get(&key).cloned()
    }

    /// The buffer `(name, index)` with room for `size` bytes.
    ///
    /// # Errors
    /// [`Error::Limit`] when a storage buffer would exceed the device's binding limit.
    pub fn get(
        &mut self,
        device: &wgpu::Device,
        max_binding: u64,
        (name, index): (&'static str, u32),
        size: u64,
        usage: wgpu::BufferUsages,
    ) -> Result<wgpu::Buffer, Error> {
        if let Some(b) = self.buffers.get(&(name, index)) {
            if b.size() >= size {
                return Ok(b.clone());
            }
        }
        let storage = usage.contains(wgpu::BufferUsages::STORAGE);
        if storage && size > max_binding {
            return Err(Error::Limit(format!(
                "buffer '{name}' needs {size} bytes; the device binds at most {max_binding}"
            )));
        }
        let grown = size.max(256).next_power_of_two();
        let size = if storage {
            grown.min(max_binding & !3)
        } else {
            grown
        };
        let b = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(name),
            size,
            usage,
            mapped_at_creation: false,
        });
        self.allocated += size;
        self.buffers.insert((name, index), b.clone());
        Ok(b)
    }
}
