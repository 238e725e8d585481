// Gradient accumulation where the adapter lacks f32 atomics: the f32 lives in an atomic u32,
// updated by a compare-and-swap loop. One of the two accumulation variants appended to
// rasterize_backward.wgsl.

@group(0) @binding(8) var<storage, read_write> grads: array<atomic<u32>>;

fn accumulate(i: u32, v: f32) {
    var old = atomicLoad(&grads[i]);
    loop {
        let r = atomicCompareExchangeWeak(&grads[i], old, bitcast<u32>(bitcast<f32>(old) + v));
        if (r.exchanged) {
            break;
        }
        old = r.old_value;
    }
}
