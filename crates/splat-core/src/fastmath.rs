//! A vectorisable `exp` for the blend loops.
//!
//! `f32::exp` is a libm call that the auto-vectoriser cannot widen; this polynomial version is
//! branch-free, so the 16-lane row loops become SIMD. Forward and backward both call it, so the
//! α-threshold decisions they make agree bit for bit.

/// `exp(x)` for `x ≤ 0` (inputs are clamped to [−87, 0]; NaN maps to `exp(−87)`), with a
/// relative error below 2·10⁻⁷.
#[inline(always)]
pub(crate) fn exp_nonpositive(x: f32) -> f32 {
    // exp(x) = 2^n · 2^f with n = round(x·log2 e) and f ∈ [−½, ½].
    let y = x.max(-87.0).min(0.0) * std::f32::consts::LOG2_E;
    let n = (y + 0.5).floor();
    let f = y - n;
    // Taylor series of 2^f = e^(f ln 2) to degree 7: truncation error < 2e-8 on [−½, ½].
    const C1: f32 = std::f32::consts::LN_2;
    const C2: f32 = C1 * C1 / 2.0;
    const C3: f32 = C2 * C1 / 3.0;
    const C4: f32 = C3 * C1 / 4.0;
    const C5: f32 = C4 * C1 / 5.0;
    const C6: f32 = C5 * C1 / 6.0;
    const C7: f32 = C6 * C1 / 7.0;
    let p = 1.0 + f * (C1 + f * (C2 + f * (C3 + f * (C4 + f * (C5 + f * (C6 + f * C7))))));
    // n ∈ [−126, 0], so 2^n is a normal float built straight from its exponent bits.
    let scale = f32::from_bits(((n as i32 + 127) as u32) << 23);
    p * scale
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_libm_exp_to_two_ulp_scale() {
        let mut worst = 0.0f64;
        for i in 0..=200_000 {
            let x = -87.0 * i as f32 / 200_000.0;
            let exact = (x as f64).exp();
            let rel = ((exp_nonpositive(x) as f64 - exact) / exact).abs();
            worst = worst.max(rel);
        }
        assert!(worst < 2e-7, "worst relative error {worst}");
    }

    #[test]
    fn clamps_out_of_domain_inputs() {
        assert_eq!(exp_nonpositive(3.0), 1.0);
        assert!(exp_nonpositive(f32::NEG_INFINITY) > 0.0);
        assert!(exp_nonpositive(f32::NAN).is_finite());
    }
}
