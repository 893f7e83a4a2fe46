//! SIMD lanes, and a switch that runs the vote kernel and the eigensolver with AVX2 when the
//! processor has it.
//!
//! [`Simd`] is what the kernels need of a vector of f64 lanes; [`Lanes3`] is a 3-vector per
//! lane on top of it. Lanes never interact (except in [`Simd4::reduce_add`], in a fixed
//! order), so each lane's result is the same whichever lane it is computed in.
//!
//! The `wide` crate's vectors fix their instructions when the library is compiled, and a
//! library compiled for more than the x86-64 baseline (SSE2, two f64 per instruction) would
//! crash on processors without those instructions. So [`fastest`] runs a piece of [`Work`]
//! with `Avx4` (four f64 per AVX instruction) after checking that the processor has AVX2,
//! else with `wide`'s `f64x4`. Both execute the same IEEE operations in the same order (no
//! fused multiply-add), so they give the same results to the last bit (the tests compare
//! them); only the speed differs. On a 1M-point plane, two threads, the ball pass takes 1.09 s
//! with AVX2 against 1.66 s with SSE2 (as fast as the whole library compiled for AVX2).

use std::ops::{Add, AddAssign, BitAnd, Div, Mul, Neg, Sub, SubAssign};

use glam::DVec3;
use wide::{f64x4, f64x8};

/// What the kernels need of a vector of f64 lanes.
pub(crate) trait Simd:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Mul<f64, Output = Self>
    + Div<Output = Self>
    + AddAssign
    + SubAssign
    + Neg<Output = Self>
{
    /// One flag per lane.
    type Mask: Copy + BitAnd<Output = Self::Mask>;
    fn splat(v: f64) -> Self;
    fn abs(self) -> Self;
    fn sqrt(self) -> Self;
    /// `self > o ? self : o`, and `self` where `o` is NaN (`wide`'s max).
    fn max(self, o: Self) -> Self;
    /// `self < o ? self : o`, and `self` where `o` is NaN (`wide`'s min).
    fn min(self, o: Self) -> Self;
    fn simd_lt(self, o: Self) -> Self::Mask;
    fn simd_le(self, o: Self) -> Self::Mask;
    fn simd_gt(self, o: Self) -> Self::Mask;
    fn is_finite(self) -> Self::Mask;
    /// Per lane: `if_true` where `mask` is set, else `if_false`.
    fn select(mask: Self::Mask, if_true: Self, if_false: Self) -> Self;
    fn any(mask: Self::Mask) -> bool;
    /// Bit `i` set where lane `i` of `mask` is.
    fn to_bitmask(mask: Self::Mask) -> u32;
}

/// Four lanes, to and from arrays.
pub(crate) trait Simd4: Simd {
    /// Eight lanes of the same kind (the eigensolver's width).
    type Pair: Simd8;
    fn from_array(values: [f64; 4]) -> Self;
    fn to_array(self) -> [f64; 4];
    /// The sum of the lanes, as `(a + b) + (c + d)` whatever the instructions.
    #[inline(always)]
    fn reduce_add(self) -> f64 {
        let [a, b, c, d] = self.to_array();
        (a + b) + (c + d)
    }
}

/// Eight lanes, to and from arrays.
pub(crate) trait Simd8: Simd {
    fn from_array(values: [f64; 8]) -> Self;
    fn to_array(self) -> [f64; 8];
}

macro_rules! simd_by_wide {
    ($wide:ty) => {
        impl Simd for $wide {
            type Mask = $wide;
            #[inline(always)]
            fn splat(v: f64) -> Self {
                <$wide>::splat(v)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$wide>::abs(self)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$wide>::sqrt(self)
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                <$wide>::max(self, o)
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                <$wide>::min(self, o)
            }
            #[inline(always)]
            fn simd_lt(self, o: Self) -> Self {
                <$wide>::simd_lt(self, o)
            }
            #[inline(always)]
            fn simd_le(self, o: Self) -> Self {
                <$wide>::simd_le(self, o)
            }
            #[inline(always)]
            fn is_finite(self) -> Self {
                <$wide>::is_finite(self)
            }
            #[inline(always)]
            fn simd_gt(self, o: Self) -> Self {
                <$wide>::simd_gt(self, o)
            }
            #[inline(always)]
            fn select(mask: Self, if_true: Self, if_false: Self) -> Self {
                mask.select(if_true, if_false)
            }
            #[inline(always)]
            fn any(mask: Self) -> bool {
                mask.any()
            }
            #[inline(always)]
            fn to_bitmask(mask: Self) -> u32 {
                mask.to_bitmask()
            }
        }
    };
}

simd_by_wide!(f64x4);
simd_by_wide!(f64x8);

impl Simd4 for f64x4 {
    type Pair = f64x8;
    #[inline(always)]
    fn from_array(values: [f64; 4]) -> Self {
        f64x4::new(values)
    }
    #[inline(always)]
    fn to_array(self) -> [f64; 4] {
        f64x4::to_array(self)
    }
}

impl Simd8 for f64x8 {
    #[inline(always)]
    fn from_array(values: [f64; 8]) -> Self {
        f64x8::new(values)
    }
    #[inline(always)]
    fn to_array(self) -> [f64; 8] {
        f64x8::to_array(self)
    }
}

/// `N` 3-vectors, one SIMD vector per coordinate.
#[derive(Clone, Copy)]
pub(crate) struct Lanes3<F> {
    pub x: F,
    pub y: F,
    pub z: F,
}

impl<F: Simd> Lanes3<F> {
    #[inline(always)]
    pub(crate) fn splat(v: DVec3) -> Self {
        Lanes3 { x: F::splat(v.x), y: F::splat(v.y), z: F::splat(v.z) }
    }
    #[inline(always)]
    pub(crate) fn add(self, o: Self) -> Self {
        Lanes3 { x: self.x + o.x, y: self.y + o.y, z: self.z + o.z }
    }
    #[inline(always)]
    pub(crate) fn sub(self, o: Self) -> Self {
        Lanes3 { x: self.x - o.x, y: self.y - o.y, z: self.z - o.z }
    }
    #[inline(always)]
    pub(crate) fn scale(self, s: F) -> Self {
        Lanes3 { x: self.x * s, y: self.y * s, z: self.z * s }
    }
    /// `self + o · s`.
    #[inline(always)]
    pub(crate) fn add_scaled(self, o: Self, s: F) -> Self {
        self.add(o.scale(s))
    }
    #[inline(always)]
    pub(crate) fn dot(self, o: Self) -> F {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    #[inline(always)]
    pub(crate) fn cross(self, o: Self) -> Self {
        Lanes3 {
            x: self.y * o.z - o.y * self.z,
            y: self.z * o.x - o.z * self.x,
            z: self.x * o.y - o.x * self.y,
        }
    }
    /// Per lane: `if_true` where `mask` is set, else `self`.
    #[inline(always)]
    pub(crate) fn replace_where(self, mask: F::Mask, if_true: Self) -> Self {
        Lanes3 {
            x: F::select(mask, if_true.x, self.x),
            y: F::select(mask, if_true.y, self.y),
            z: F::select(mask, if_true.z, self.z),
        }
    }
}

impl<F: Simd4> Lanes3<F> {
    #[inline(always)]
    pub(crate) fn from_array(v: [DVec3; 4]) -> Self {
        Lanes3 {
            x: F::from_array(v.map(|v| v.x)),
            y: F::from_array(v.map(|v| v.y)),
            z: F::from_array(v.map(|v| v.z)),
        }
    }
}

/// A piece of hot work for [`fastest`]: a struct of its inputs whose `run` is
/// `#[inline(always)]`, as is everything `run` calls. Only code inlined into the AVX2 entry
/// point is compiled with AVX2, and a closure is not inlined there: lane arithmetic inside
/// one becomes a call per operation.
pub(crate) trait Work {
    type Output;
    fn run<F: Simd4>(self) -> Self::Output;
}

/// Runs `work` with [`Avx4`] lanes when this processor has AVX2, else with `f64x4`.
#[inline(always)]
pub(crate) fn fastest<W: Work>(work: W) -> W::Output {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor supports AVX2, checked on the line above.
        #[allow(unsafe_code)]
        return unsafe { avx::with_avx2(work) };
    }
    work.run::<f64x4>()
}

/// Runs `work` with the baseline's lanes, whatever the processor: for the tests that compare
/// the two.
#[cfg(test)]
pub(crate) fn baseline<W: Work>(work: W) -> W::Output {
    work.run::<f64x4>()
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod avx {
    //! Four f64 lanes in one AVX register. Every intrinsic here needs AVX, which is sound
    //! because an [`Avx4`] is only ever made inside [`with_avx2`], which runs only after
    //! [`super::fastest`] has checked that the processor supports AVX2.

    use std::arch::x86_64::*;
    use std::ops::{Add, AddAssign, BitAnd, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

    use super::{Simd, Simd4, Simd8, Work};

    #[derive(Clone, Copy)]
    pub(crate) struct Avx4(__m256d);

    /// Eight lanes: two [`Avx4`], lanes 0-3 and 4-7.
    #[derive(Clone, Copy)]
    pub(crate) struct Avx8([Avx4; 2]);

    /// # Safety
    /// The processor must support AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn with_avx2<W: Work>(work: W) -> W::Output {
        work.run::<Avx4>()
    }

    macro_rules! binary {
        ($op:ident, $method:ident, $assign:ident, $assign_method:ident, $intrinsic:ident) => {
            impl $op for Avx4 {
                type Output = Avx4;
                #[inline(always)]
                fn $method(self, o: Avx4) -> Avx4 {
                    // SAFETY: see the module docs.
                    Avx4(unsafe { $intrinsic(self.0, o.0) })
                }
            }
            impl $op for Avx8 {
                type Output = Avx8;
                #[inline(always)]
                fn $method(self, o: Avx8) -> Avx8 {
                    Avx8([$op::$method(self.0[0], o.0[0]), $op::$method(self.0[1], o.0[1])])
                }
            }
            impl $assign for Avx4 {
                #[inline(always)]
                fn $assign_method(&mut self, o: Avx4) {
                    *self = $op::$method(*self, o);
                }
            }
            impl $assign for Avx8 {
                #[inline(always)]
                fn $assign_method(&mut self, o: Avx8) {
                    *self = $op::$method(*self, o);
                }
            }
        };
    }

    binary!(Add, add, AddAssign, add_assign, _mm256_add_pd);
    binary!(Sub, sub, SubAssign, sub_assign, _mm256_sub_pd);
    binary!(Mul, mul, MulAssign, mul_assign, _mm256_mul_pd);
    binary!(Div, div, DivAssign, div_assign, _mm256_div_pd);

    impl Mul<f64> for Avx4 {
        type Output = Avx4;
        #[inline(always)]
        fn mul(self, o: f64) -> Avx4 {
            self * Avx4::splat(o)
        }
    }

    impl Mul<f64> for Avx8 {
        type Output = Avx8;
        #[inline(always)]
        fn mul(self, o: f64) -> Avx8 {
            self * Avx8::splat(o)
        }
    }

    impl Neg for Avx8 {
        type Output = Avx8;
        #[inline(always)]
        fn neg(self) -> Avx8 {
            Avx8([-self.0[0], -self.0[1]])
        }
    }

    impl Neg for Avx4 {
        type Output = Avx4;
        /// Flips the sign bit, as `wide` does.
        #[inline(always)]
        fn neg(self) -> Avx4 {
            // SAFETY: see the module docs.
            Avx4(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
        }
    }

    /// A comparison's result: all bits set in the lanes where it holds.
    #[derive(Clone, Copy)]
    pub(crate) struct AvxMask(__m256d);

    impl BitAnd for AvxMask {
        type Output = AvxMask;
        #[inline(always)]
        fn bitand(self, o: AvxMask) -> AvxMask {
            // SAFETY: see the module docs.
            AvxMask(unsafe { _mm256_and_pd(self.0, o.0) })
        }
    }

    /// [`Avx8`]'s mask: lanes 0-3 and 4-7.
    #[derive(Clone, Copy)]
    pub(crate) struct AvxMask8([AvxMask; 2]);

    impl BitAnd for AvxMask8 {
        type Output = AvxMask8;
        #[inline(always)]
        fn bitand(self, o: AvxMask8) -> AvxMask8 {
            AvxMask8([self.0[0] & o.0[0], self.0[1] & o.0[1]])
        }
    }

    impl Simd for Avx4 {
        type Mask = AvxMask;
        #[inline(always)]
        fn splat(v: f64) -> Avx4 {
            // SAFETY: see the module docs.
            Avx4(unsafe { _mm256_set1_pd(v) })
        }
        #[inline(always)]
        fn abs(self) -> Avx4 {
            // SAFETY: see the module docs. Clears the sign bit, as `wide` does.
            Avx4(unsafe { _mm256_and_pd(self.0, _mm256_set1_pd(f64::from_bits(i64::MAX as u64))) })
        }
        #[inline(always)]
        fn sqrt(self) -> Avx4 {
            // SAFETY: see the module docs.
            Avx4(unsafe { _mm256_sqrt_pd(self.0) })
        }
        #[inline(always)]
        fn max(self, o: Avx4) -> Avx4 {
            // SAFETY: see the module docs. `_mm256_max_pd` is `self > o ? self : o`.
            let max = Avx4(unsafe { _mm256_max_pd(self.0, o.0) });
            Avx4::select(o.is_nan(), self, max)
        }
        #[inline(always)]
        fn min(self, o: Avx4) -> Avx4 {
            // SAFETY: see the module docs. `_mm256_min_pd` is `self < o ? self : o`.
            let min = Avx4(unsafe { _mm256_min_pd(self.0, o.0) });
            Avx4::select(o.is_nan(), self, min)
        }
        #[inline(always)]
        fn simd_lt(self, o: Avx4) -> AvxMask {
            // SAFETY: see the module docs. Ordered and signalling, as SSE2's `cmplt`.
            AvxMask(unsafe { _mm256_cmp_pd::<_CMP_LT_OS>(self.0, o.0) })
        }
        #[inline(always)]
        fn is_finite(self) -> AvxMask {
            // SAFETY: see the module docs. |x| < ∞ fails for ±∞ and NaN only.
            AvxMask(unsafe { _mm256_cmp_pd::<_CMP_LT_OQ>(self.abs().0, _mm256_set1_pd(f64::INFINITY)) })
        }
        #[inline(always)]
        fn simd_le(self, o: Avx4) -> AvxMask {
            // SAFETY: see the module docs. Ordered and signalling, as SSE2's `cmple`.
            AvxMask(unsafe { _mm256_cmp_pd::<_CMP_LE_OS>(self.0, o.0) })
        }
        #[inline(always)]
        fn simd_gt(self, o: Avx4) -> AvxMask {
            // SAFETY: see the module docs. Ordered and signalling, as SSE2's `cmpgt`.
            AvxMask(unsafe { _mm256_cmp_pd::<_CMP_GT_OS>(self.0, o.0) })
        }
        #[inline(always)]
        fn select(mask: AvxMask, if_true: Avx4, if_false: Avx4) -> Avx4 {
            // SAFETY: see the module docs.
            Avx4(unsafe { _mm256_blendv_pd(if_false.0, if_true.0, mask.0) })
        }
        #[inline(always)]
        fn any(mask: AvxMask) -> bool {
            Avx4::to_bitmask(mask) != 0
        }
        #[inline(always)]
        fn to_bitmask(mask: AvxMask) -> u32 {
            // SAFETY: see the module docs.
            unsafe { _mm256_movemask_pd(mask.0) as u32 }
        }
    }

    impl Avx4 {
        #[inline(always)]
        fn is_nan(self) -> AvxMask {
            // SAFETY: see the module docs.
            AvxMask(unsafe { _mm256_cmp_pd::<_CMP_UNORD_Q>(self.0, self.0) })
        }
    }

    /// Applies an [`Avx4`] operation to both halves.
    macro_rules! halves {
        ($f:expr, $($arg:expr),*) => {
            [$f($($arg.0[0]),*), $f($($arg.0[1]),*)]
        };
    }

    impl Simd for Avx8 {
        type Mask = AvxMask8;
        #[inline(always)]
        fn splat(v: f64) -> Avx8 {
            Avx8([Avx4::splat(v); 2])
        }
        #[inline(always)]
        fn abs(self) -> Avx8 {
            Avx8(halves!(Avx4::abs, self))
        }
        #[inline(always)]
        fn sqrt(self) -> Avx8 {
            Avx8(halves!(Avx4::sqrt, self))
        }
        #[inline(always)]
        fn max(self, o: Avx8) -> Avx8 {
            Avx8(halves!(Avx4::max, self, o))
        }
        #[inline(always)]
        fn min(self, o: Avx8) -> Avx8 {
            Avx8(halves!(Avx4::min, self, o))
        }
        #[inline(always)]
        fn simd_lt(self, o: Avx8) -> AvxMask8 {
            AvxMask8(halves!(Avx4::simd_lt, self, o))
        }
        #[inline(always)]
        fn simd_le(self, o: Avx8) -> AvxMask8 {
            AvxMask8(halves!(Avx4::simd_le, self, o))
        }
        #[inline(always)]
        fn simd_gt(self, o: Avx8) -> AvxMask8 {
            AvxMask8(halves!(Avx4::simd_gt, self, o))
        }
        #[inline(always)]
        fn is_finite(self) -> AvxMask8 {
            AvxMask8(halves!(Avx4::is_finite, self))
        }
        #[inline(always)]
        fn select(mask: AvxMask8, if_true: Avx8, if_false: Avx8) -> Avx8 {
            Avx8(halves!(Avx4::select, mask, if_true, if_false))
        }
        #[inline(always)]
        fn any(mask: AvxMask8) -> bool {
            Avx8::to_bitmask(mask) != 0
        }
        #[inline(always)]
        fn to_bitmask(mask: AvxMask8) -> u32 {
            Avx4::to_bitmask(mask.0[0]) | (Avx4::to_bitmask(mask.0[1]) << 4)
        }
    }

    impl Simd8 for Avx8 {
        #[inline(always)]
        fn from_array(values: [f64; 8]) -> Avx8 {
            let [a, b, c, d, e, f, g, h] = values;
            Avx8([Avx4::from_array([a, b, c, d]), Avx4::from_array([e, f, g, h])])
        }
        #[inline(always)]
        fn to_array(self) -> [f64; 8] {
            let ([a, b, c, d], [e, f, g, h]) = (self.0[0].to_array(), self.0[1].to_array());
            [a, b, c, d, e, f, g, h]
        }
    }

    impl Simd4 for Avx4 {
        type Pair = Avx8;
        #[inline(always)]
        fn from_array(values: [f64; 4]) -> Avx4 {
            // SAFETY: see the module docs; the load reads exactly the array's four values.
            Avx4(unsafe { _mm256_loadu_pd(values.as_ptr()) })
        }
        #[inline(always)]
        fn to_array(self) -> [f64; 4] {
            let mut out = [0.0; 4];
            // SAFETY: see the module docs; the store writes exactly the array's four values.
            unsafe { _mm256_storeu_pd(out.as_mut_ptr(), self.0) };
            out
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every operation of the eight-lane type on awkward values, as bit patterns.
    struct EveryOperation([f64; 8], [f64; 8]);

    impl Work for EveryOperation {
        type Output = Vec<u64>;
        fn run<F: Simd4>(self) -> Vec<u64> {
            let (a, b) = (F::Pair::from_array(self.0), F::Pair::from_array(self.1));
            let mask = |m| F::Pair::to_bitmask(m) as u64;
            let mut out = Vec::new();
            for v in [a + b, a - b, a * b, a / b, a * 3.5, -a, a.abs(), a.sqrt(), a.max(b), a.min(b)] {
                out.extend(v.to_array().map(f64::to_bits));
            }
            out.extend(
                [a.simd_lt(b), a.simd_le(b), a.simd_gt(b), a.is_finite(), a.simd_lt(b) & b.is_finite()]
                    .map(mask),
            );
            out.push(u64::from(F::Pair::any(a.simd_gt(b))));
            out.extend(F::Pair::select(a.simd_gt(b), a, b).to_array().map(f64::to_bits));
            let (lo, hi) = (F::from_array([self.0[0], self.0[1], self.0[2], self.0[3]]), F::splat(-0.0));
            out.push((lo * lo + hi).reduce_add().to_bits());
            out
        }
    }

    #[test]
    fn avx2_lanes_compute_what_the_baseline_computes() {
        let (nan, inf) = (f64::NAN, f64::INFINITY);
        let a = [1.5, -0.0, nan, inf, -inf, 1e-310, -2.0, 3.0];
        let b = [nan, 0.0, 1.0, inf, 2.0, -1e-310, -2.0, -7.25];
        assert_eq!(fastest(EveryOperation(a, b)), baseline(EveryOperation(a, b)));
        assert_eq!(fastest(EveryOperation(b, a)), baseline(EveryOperation(b, a)));
    }
}
