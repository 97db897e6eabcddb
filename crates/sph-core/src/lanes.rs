//! The vectors the neighbour loops run on: eight f32 lanes on every machine
//! (the lanes' width fixes the order of every sum, so it is not left to the
//! processor), and the two implementations of [`Lane`] that the selected
//! path ([`crate::simd`]) picks between.
//!
//! Guarantee: both implementations give the same bits for the same inputs.
//! Every operation is one IEEE-754 operation per lane, rounded once: sums,
//! products, quotients, square roots, fused multiply-adds (fused in both),
//! and a maximum; 1/√x is a square root and a division, not the hardware's
//! estimate, whose bits differ between processor makers
//! ([`Lane::twice_inverse_sqrt`]).

use std::ops::{Add, Div, Mul, Sub};

/// The vector of the candidate-in-lanes walk ([`crate::windows`]) and of the
/// passes written for `wide` directly; its operations there are additions,
/// products, divisions, square roots and comparisons, exact in every
/// backend of `wide`, so they give the same bits on every build.
pub(crate) use wide::f32x8 as Lanes;

/// Lanes of every vector; columns the loops read are padded by this many.
pub(crate) const LANES: usize = 8;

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

/// Bit `k` set where lane `k` of the comparison result `mask` is true.
#[inline(always)]
pub(crate) fn lane_mask(mask: Lanes) -> u32 {
    mask.to_bitmask()
}

/// Eight lanes of f32 as the WCSPH row loops use them.
pub(crate) trait Lane:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    /// Every lane `v`.
    fn splat(v: f32) -> Self;
    /// The vector `col[j..j + LANES]`.
    fn load(col: &[f32], j: usize) -> Self;
    fn to_array(self) -> [f32; LANES];
    /// `self * m + a`, rounded once.
    fn mul_add(self, m: Self, a: Self) -> Self;
    /// `a - self * m`, rounded once.
    fn mul_neg_add(self, m: Self, a: Self) -> Self;
    /// Lane by lane `self` where it is greater than `b`, else `b` (for
    /// operands that are never NaN).
    fn max_of(self, b: Self) -> Self;
    /// The square root, correctly rounded.
    fn sqrt(self) -> Self;

    /// 2/√x for positive finite `x`, each of the two operations correctly
    /// rounded, so the same bits on every processor (the hardware's estimate
    /// of 1/√x is not). Twice 1/√x, because the force loop works with 2/r
    /// and 2 (h - r): its constants carry the powers of two. (A square root
    /// and a division took as long as the estimate and its Newton step in a
    /// loop shaped like the force loop's, and fewer instructions.)
    #[inline(always)]
    fn twice_inverse_sqrt(self) -> Self {
        Self::splat(2.0) / self.sqrt()
    }
}

/// The scalar path's lanes: plain Rust, one lane at a time.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub(crate) struct Plain([f32; LANES]);

impl Plain {
    #[inline(always)]
    fn zip(self, b: Self, f: impl Fn(f32, f32) -> f32) -> Self {
        Plain(std::array::from_fn(|k| f(self.0[k], b.0[k])))
    }
}

impl Add for Plain {
    type Output = Self;
    #[inline(always)]
    fn add(self, b: Self) -> Self {
        self.zip(b, |a, b| a + b)
    }
}

impl Sub for Plain {
    type Output = Self;
    #[inline(always)]
    fn sub(self, b: Self) -> Self {
        self.zip(b, |a, b| a - b)
    }
}

impl Mul for Plain {
    type Output = Self;
    #[inline(always)]
    fn mul(self, b: Self) -> Self {
        self.zip(b, |a, b| a * b)
    }
}

impl Div for Plain {
    type Output = Self;
    #[inline(always)]
    fn div(self, b: Self) -> Self {
        self.zip(b, |a, b| a / b)
    }
}

impl Lane for Plain {
    #[inline(always)]
    fn splat(v: f32) -> Self {
        Plain([v; LANES])
    }
    #[inline(always)]
    fn load(col: &[f32], j: usize) -> Self {
        Plain(col[j..j + LANES].try_into().expect("padded column"))
    }
    #[inline(always)]
    fn to_array(self) -> [f32; LANES] {
        self.0
    }
    #[inline(always)]
    fn mul_add(self, m: Self, a: Self) -> Self {
        Plain(std::array::from_fn(|k| self.0[k].mul_add(m.0[k], a.0[k])))
    }
    #[inline(always)]
    fn mul_neg_add(self, m: Self, a: Self) -> Self {
        Plain(std::array::from_fn(|k| {
            (-self.0[k]).mul_add(m.0[k], a.0[k])
        }))
    }
    #[inline(always)]
    fn max_of(self, b: Self) -> Self {
        self.zip(b, |a, b| if a > b { a } else { b })
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Plain(self.0.map(f32::sqrt))
    }
}

/// The AVX2 path's lanes: `wide`'s eight-lane vector, one AVX instruction an
/// operation (the build targets AVX2 and FMA, so `wide` fuses its
/// multiply-adds and `max` is `vmaxps`, which returns `b` unless `self` is
/// greater, as [`Plain`] does).
#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    target_feature = "fma"
))]
impl Lane for wide::f32x8 {
    #[inline(always)]
    fn splat(v: f32) -> Self {
        wide::f32x8::splat(v)
    }
    #[inline(always)]
    fn load(col: &[f32], j: usize) -> Self {
        load(col, j)
    }
    #[inline(always)]
    fn to_array(self) -> [f32; LANES] {
        wide::f32x8::to_array(self)
    }
    #[inline(always)]
    fn mul_add(self, m: Self, a: Self) -> Self {
        wide::f32x8::mul_add(self, m, a)
    }
    #[inline(always)]
    fn mul_neg_add(self, m: Self, a: Self) -> Self {
        wide::f32x8::mul_neg_add(self, m, a)
    }
    #[inline(always)]
    fn max_of(self, b: Self) -> Self {
        self.fast_max(b)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        wide::f32x8::sqrt(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 2/√x within two roundings (about 1.2e-7) over floats of four binades
    /// and at the ends of the range the force loop uses.
    #[test]
    fn twice_inverse_sqrt_is_within_its_bound() {
        let mut worst = 0.0f64;
        let mut check = |xs: [f32; LANES]| {
            let got = Plain(xs).twice_inverse_sqrt().to_array();
            for (x, y) in xs.iter().zip(got) {
                let exact = 2.0 / (*x as f64).sqrt();
                worst = worst.max(((y as f64 - exact) / exact).abs());
            }
        };
        let (from, to) = (1.0f32.to_bits(), 16.0f32.to_bits());
        let mut xs = [1.0f32; LANES];
        for (k, bits) in (from..to).step_by(3).enumerate() {
            xs[k % LANES] = f32::from_bits(bits);
            if k % LANES == LANES - 1 {
                check(xs);
            }
        }
        check([1e-30, 1e-20, 1e-12, 1e-6, 0.01, 1e6, 1e20, 1e30]);
        assert!(worst <= 1.2e-7, "worst relative error {worst:e}");
    }

    /// The AVX2 lanes give the scalar lanes' bits for every operation, on
    /// values of mixed signs and sizes.
    #[cfg(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma"
    ))]
    #[test]
    fn avx2_lanes_give_the_scalar_lanes_bits() {
        use wide::f32x8;
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            ((seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 10f32.powi((seed % 7) as i32 - 3)
        };
        let bits = |v: [f32; LANES]| v.map(f32::to_bits);
        for _ in 0..2000 {
            let [a, b, c]: [[f32; LANES]; 3] =
                std::array::from_fn(|_| std::array::from_fn(|_| next()));
            let (pa, pb, pc) = (Plain(a), Plain(b), Plain(c));
            let (wa, wb, wc) = (f32x8::from(a), f32x8::from(b), f32x8::from(c));
            let pairs: [([f32; LANES], [f32; LANES]); 8] = [
                ((pa + pb).0, Lane::to_array(wa + wb)),
                ((pa - pb).0, Lane::to_array(wa - wb)),
                ((pa * pb).0, Lane::to_array(wa * wb)),
                ((pa / pb).0, Lane::to_array(wa / wb)),
                (
                    pa.mul_add(pb, pc).0,
                    Lane::to_array(Lane::mul_add(wa, wb, wc)),
                ),
                (
                    pa.mul_neg_add(pb, pc).0,
                    Lane::to_array(Lane::mul_neg_add(wa, wb, wc)),
                ),
                (pa.max_of(pb).0, Lane::to_array(wa.max_of(wb))),
                (
                    (pa * pa).twice_inverse_sqrt().0,
                    Lane::to_array((wa * wa).twice_inverse_sqrt()),
                ),
            ];
            for (k, (p, w)) in pairs.into_iter().enumerate() {
                assert_eq!(bits(p), bits(w), "operation {k} on {a:?}, {b:?}, {c:?}");
            }
        }
    }
}
