//! SIMD lanes, and a switch that runs the vote kernel with AVX2 when the processor has it.
//!
//! [`Simd`] is what the kernels need of a vector of f64 lanes; [`Lanes3`] is a 3-vector per
//! lane on top of it. Lanes never interact (except in [`Simd4::reduce_add`], in a fixed
//! order), so each lane's result is the same whichever lane it is computed in.
//!
//! The `wide` crate's vectors fix their instructions when the library is compiled, and a
//! library compiled for more than the x86-64 baseline (SSE2, two f64 per instruction) would
//! crash on processors without those instructions. So [`fastest`] runs a piece of [`Work`]
//! with [`Avx4`] (four f64 per AVX instruction) after checking that the processor has AVX2,
//! else with `wide`'s `f64x4`. Both execute the same IEEE operations in the same order (no
//! fused multiply-add), so they give the same results to the last bit; only the speed
//! differs. Measured on a 1M-point plane, two threads: the ball pass 1.66 s -> 1.08 s when the
//! whole library was compiled for AVX2.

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
    fn simd_le(self, o: Self) -> Self::Mask;
    fn simd_gt(self, o: Self) -> Self::Mask;
    /// Per lane: `if_true` where `mask` is set, else `if_false`.
    fn select(mask: Self::Mask, if_true: Self, if_false: Self) -> Self;
    fn any(mask: Self::Mask) -> bool;
}

/// Four lanes, to and from arrays.
pub(crate) trait Simd4: Simd {
    fn from_array(values: [f64; 4]) -> Self;
    fn to_array(self) -> [f64; 4];
    /// The sum of the lanes, as `(a + b) + (c + d)` whatever the instructions.
    #[inline(always)]
    fn reduce_add(self) -> f64 {
        let [a, b, c, d] = self.to_array();
        (a + b) + (c + d)
    }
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
            fn simd_le(self, o: Self) -> Self {
                <$wide>::simd_le(self, o)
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
        }
    };
}

simd_by_wide!(f64x4);
simd_by_wide!(f64x8);

impl Simd4 for f64x4 {
    #[inline(always)]
    fn from_array(values: [f64; 4]) -> Self {
        f64x4::new(values)
    }
    #[inline(always)]
    fn to_array(self) -> [f64; 4] {
        f64x4::to_array(self)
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
/// `#[inline(always)]`, as is everything `run` calls (only code inlined into the AVX2 entry
/// point is compiled with AVX2).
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

    use super::{Simd, Simd4, Work};

    #[derive(Clone, Copy)]
    pub(crate) struct Avx4(__m256d);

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
            impl $assign for Avx4 {
                #[inline(always)]
                fn $assign_method(&mut self, o: Avx4) {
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

    impl Simd for Avx4 {
        type Mask = AvxMask;
        #[inline(always)]
        fn splat(v: f64) -> Avx4 {
            // SAFETY: see the module docs.
            Avx4(unsafe { _mm256_set1_pd(v) })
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
            // SAFETY: see the module docs.
            unsafe { _mm256_movemask_pd(mask.0) != 0 }
        }
    }

    impl Simd4 for Avx4 {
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
