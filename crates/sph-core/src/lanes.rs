//! The vector the neighbour loops run on: sixteen lanes (`wide::f32x16`, one
//! AVX-512 instruction each) where the build targets AVX-512, eight
//! (`wide::f32x8`, AVX2) elsewhere, and the few operations the loops need
//! that `wide` does not give at full speed for both.
//!
//! Guarantee: the same inputs give the same bits on one build, whatever the
//! thread count; the two widths agree to rounding, not bit for bit.

#[cfg(not(target_feature = "avx512f"))]
pub(crate) use wide::f32x8 as Lanes;
#[cfg(target_feature = "avx512f")]
pub(crate) use wide::f32x16 as Lanes;

/// Lanes of [`Lanes`]; columns the loops read are padded by this many.
pub(crate) const LANES: usize = std::mem::size_of::<Lanes>() / std::mem::size_of::<f32>();

/// The vector `col[j..j + LANES]` (the columns are padded, so `j` may be any
/// position of a particle).
#[inline(always)]
pub(crate) fn load(col: &[f32], j: usize) -> Lanes {
    let lanes: [f32; LANES] = col[j..j + LANES].try_into().expect("padded column");
    Lanes::from(lanes)
}

/// Each lane's own index, as a float: 0, 1, 2, ...
#[inline(always)]
pub(crate) fn lane_index() -> Lanes {
    Lanes::from(std::array::from_fn::<f32, LANES, _>(|k| k as f32))
}

/// Sums the lanes (in a fixed order, so the same bits on every run).
#[inline(always)]
pub(crate) fn lane_sum(v: Lanes) -> f32 {
    #[cfg(target_feature = "avx512f")]
    {
        let [lo, hi]: [wide::f32x8; 2] = bytemuck::cast(v);
        (lo + hi).reduce_add()
    }
    #[cfg(not(target_feature = "avx512f"))]
    v.reduce_add()
}

/// The larger of `a` and `b` lane by lane, for operands that are never NaN
/// (one instruction; `wide`'s `f32x16::max` adds a NaN check).
#[inline(always)]
pub(crate) fn max_of(a: Lanes, b: Lanes) -> Lanes {
    #[cfg(target_feature = "avx512f")]
    {
        avx512::max(a, b)
    }
    #[cfg(not(target_feature = "avx512f"))]
    a.fast_max(b)
}

/// 1/√x for positive finite `x`, far cheaper than a square root and a
/// division: the hardware's estimate (14 bits with AVX-512, 12 with AVX)
/// and one Newton step, within ~2e-7 of the exact value. (The estimate alone
/// is not enough: with it a settled WCSPH tank stayed ~1,000x more agitated.
/// It is the same for any thread count, but not specified bit for bit across
/// processor makers.)
#[inline(always)]
pub(crate) fn inverse_sqrt(x: Lanes) -> Lanes {
    #[cfg(target_feature = "avx512f")]
    let y = avx512::rsqrt14(x);
    #[cfg(not(target_feature = "avx512f"))]
    let y = x.recip_sqrt();
    y * (Lanes::splat(0.5) * x * y).mul_neg_add(y, Lanes::splat(1.5))
}

/// The two AVX-512 instructions `wide` 0.8 does not expose for `f32x16`
/// (it computes 1/√x as a square root and a division, each ~10x dearer).
#[cfg(target_feature = "avx512f")]
#[allow(unsafe_code)]
mod avx512 {
    use core::arch::x86_64::{__m512, _mm512_max_ps, _mm512_rsqrt14_ps};
    use std::mem::transmute;
    use wide::f32x16;

    // SAFETY (both functions): this module is compiled only when the whole
    // build enables avx512f (the cfg above), so the instructions exist on
    // the machine that runs it; `f32x16` is sixteen f32 in 64 aligned bytes,
    // as `__m512` is, and every bit pattern is a valid value of both.

    #[inline(always)]
    pub(super) fn rsqrt14(x: f32x16) -> f32x16 {
        unsafe { transmute::<__m512, f32x16>(_mm512_rsqrt14_ps(transmute::<f32x16, __m512>(x))) }
    }

    #[inline(always)]
    pub(super) fn max(a: f32x16, b: f32x16) -> f32x16 {
        unsafe {
            transmute::<__m512, f32x16>(_mm512_max_ps(
                transmute::<f32x16, __m512>(a),
                transmute::<f32x16, __m512>(b),
            ))
        }
    }
}
