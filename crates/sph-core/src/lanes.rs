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

/// The lane sums of four vectors at once, in a fixed order (so the same
/// bits on every run): with AVX, neighbouring lanes are added across the four
/// vectors together, three whole-vector additions where one vector at a
/// time takes three each.
#[inline(always)]
pub(crate) fn lane_sums(v: [Lanes; 4]) -> [f32; 4] {
    #[cfg(target_feature = "avx512f")]
    let v = v.map(|v| {
        let [lo, hi]: [wide::f32x8; 2] = bytemuck::cast(v);
        lo + hi
    });
    #[cfg(target_feature = "avx")]
    {
        avx::sums(v)
    }
    #[cfg(not(target_feature = "avx"))]
    v.map(|v| v.reduce_add())
}

/// `out[k]` = the lane sum of `acc[k]`, four vectors at a time
/// ([`lane_sums`]) and the last one to three one at a time ([`lane_sum`]).
#[inline(always)]
pub(crate) fn lane_sums_into(acc: &[Lanes], out: &mut [f32]) {
    for (out, acc) in out.chunks_mut(4).zip(acc.chunks(4)) {
        if let &[a, b, c, d] = acc {
            out.copy_from_slice(&lane_sums([a, b, c, d]));
        } else {
            for (out, a) in out.iter_mut().zip(acc) {
                *out = lane_sum(*a);
            }
        }
    }
}

/// Bit `k` set where lane `k` of the comparison result `mask` is true.
#[inline(always)]
pub(crate) fn lane_mask(mask: Lanes) -> u32 {
    #[cfg(target_feature = "avx512f")]
    {
        let [lo, hi]: [wide::f32x8; 2] = bytemuck::cast(mask);
        lo.to_bitmask() | hi.to_bitmask() << 8
    }
    #[cfg(not(target_feature = "avx512f"))]
    mask.to_bitmask()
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

/// 2/√x for positive finite `x`, far cheaper than a square root and a
/// division: the hardware's estimate y of 1/√x (14 bits with AVX-512, 12
/// with AVX) and one Newton step, y (3 - x y²), within ~2e-7 of the exact
/// value. Twice 1/√x, because the step's usual form, y (1.5 - x y² / 2),
/// takes one multiplication more; as the factor is a power of two, its
/// results are exactly twice that form's, and a caller that folds 1/2 into
/// its constants gets the same bits. (The estimate alone is not enough:
/// with it a settled WCSPH tank stayed ~1,000x more agitated. It is the
/// same for any thread count, but not specified bit for bit across
/// processor makers.)
#[inline(always)]
pub(crate) fn twice_inverse_sqrt(x: Lanes) -> Lanes {
    #[cfg(target_feature = "avx512f")]
    let y = avx512::rsqrt14(x);
    #[cfg(not(target_feature = "avx512f"))]
    let y = x.recip_sqrt();
    y * (x * y).mul_neg_add(y, Lanes::splat(3.0))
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

/// The AVX instructions for [`lane_sums`] (`wide` 0.8 has no horizontal
/// addition of two vectors).
#[cfg(target_feature = "avx")]
#[allow(unsafe_code)]
mod avx {
    use core::arch::x86_64::{
        __m128, __m256, _mm_add_ps, _mm256_castps256_ps128, _mm256_extractf128_ps, _mm256_hadd_ps,
    };
    use std::mem::transmute;
    use wide::f32x8;

    // SAFETY: this module is compiled only when the whole build enables avx
    // (the cfg above), so the instructions exist on the machine that runs
    // it; `f32x8` is eight f32 in 32 aligned bytes, as `__m256` is, four f32
    // are 16 bytes as `__m128` is, and every bit pattern is a valid value of
    // each.
    #[inline(always)]
    pub(super) fn sums(v: [f32x8; 4]) -> [f32; 4] {
        // [a0+a1, a2+a3, b0+b1, b2+b3 | a4+a5, ...], then [Σa0..3, Σb0..3,
        // Σc0..3, Σd0..3 | Σa4..7, ...]: the halves added give the four sums.
        unsafe {
            let [a, b, c, d] = v.map(|v| transmute::<f32x8, __m256>(v));
            let quarters = _mm256_hadd_ps(_mm256_hadd_ps(a, b), _mm256_hadd_ps(c, d));
            let low = _mm256_castps256_ps128(quarters);
            let high = _mm256_extractf128_ps::<1>(quarters);
            transmute::<__m128, [f32; 4]>(_mm_add_ps(low, high))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The four sums at once are the four lane sums, to rounding (they add
    /// in another order), for vectors of mixed signs and sizes.
    #[test]
    fn four_sums_at_once_are_the_lane_sums() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            ((seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 10f32.powi((seed % 5) as i32)
        };
        for _ in 0..200 {
            let v: [Lanes; 4] = std::array::from_fn(|_| {
                Lanes::from(std::array::from_fn::<f32, LANES, _>(|_| next()))
            });
            let got = lane_sums(v);
            for (k, v) in v.iter().enumerate() {
                let lanes = v.to_array();
                let exact: f64 = lanes.iter().map(|&x| x as f64).sum();
                let size: f64 = lanes.iter().map(|&x| (x as f64).abs()).sum();
                // Each of the LANES - 1 additions rounds by half an ulp of
                // at most the sum of magnitudes.
                let bound = size * f32::EPSILON as f64 * LANES as f64;
                assert!(
                    (got[k] as f64 - exact).abs() <= bound,
                    "sum {k}: {} against {exact} (bound {bound:e})",
                    got[k]
                );
                assert!((lane_sum(*v) as f64 - exact).abs() <= bound);
            }
        }
    }
}
