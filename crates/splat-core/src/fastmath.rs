//! A vectorisable `exp` for the blend loops.
//!
//! `f32::exp` is a libm call that the auto-vectoriser cannot widen; this polynomial version is
//! branch-free, so the 16-lane row loops become SIMD. Forward and backward both call it, so the
//! α-threshold decisions they make agree bit for bit.

/// `a·b + c`, fused where the target has FMA (x86-64-v3, which the workspace builds for, and
/// aarch64); elsewhere `f32::mul_add` would be a slow libm call, so it is a plain multiply-add.
#[inline(always)]
pub(crate) fn fma(a: f32, b: f32, c: f32) -> f32 {
    #[cfg(any(target_feature = "fma", target_arch = "aarch64"))]
    {
        a.mul_add(b, c)
    }
    #[cfg(not(any(target_feature = "fma", target_arch = "aarch64")))]
    {
        a * b + c
    }
}

/// `exp(x)` for `x ≤ 0` (inputs are clamped to [−87, 0]; NaN maps to `exp(−87)`), with a
/// relative error below 3·10⁻⁷.
#[inline(always)]
pub(crate) fn exp_nonpositive(x: f32) -> f32 {
    // exp(x) = 2^n · e^r with n = round(x·log2 e) and r = x − n·ln 2 ∈ [−ln2/2, ln2/2].
    // ln 2 is split in two (Cody–Waite) so n·LN2_HI is exact and r keeps full precision.
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    // Not `clamp`: max/min map NaN to the bound, where clamp would keep the NaN.
    #[allow(clippy::manual_clamp)]
    let x = x.max(-87.0).min(0.0);
    let n = (x * std::f32::consts::LOG2_E + 0.5).floor();
    let r = fma(-n, LN2_LO, fma(-n, LN2_HI, x));
    // Taylor series of e^r to degree 6: truncation error < 1.3·10⁻⁷ for |r| ≤ ln2/2.
    const C2: f32 = 1.0 / 2.0;
    const C3: f32 = 1.0 / 6.0;
    const C4: f32 = 1.0 / 24.0;
    const C5: f32 = 1.0 / 120.0;
    const C6: f32 = 1.0 / 720.0;
    let p = fma(
        fma(fma(fma(fma(fma(C6, r, C5), r, C4), r, C3), r, C2), r, 1.0),
        r,
        1.0,
    );
    // n ∈ [−126, 0], so 2^n is a normal float built straight from its exponent bits. Adding
    // 2^23 puts the integer n + 127 in the low mantissa bits; this avoids `as i32`, whose
    // saturating semantics do not vectorise.
    let biased = (n + (127.0 + 8_388_608.0)).to_bits() - 0x4B00_0000;
    let scale = f32::from_bits(biased << 23);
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
        assert!(worst < 3e-7, "worst relative error {worst}");
    }

    #[test]
    fn clamps_out_of_domain_inputs() {
        assert_eq!(exp_nonpositive(3.0), 1.0);
        assert!(exp_nonpositive(f32::NEG_INFINITY) > 0.0);
        assert!(exp_nonpositive(f32::NAN).is_finite());
    }
}
