//! Four f64 lanes with element-wise arithmetic, compares and selects: the pair loops of the
//! density and force passes (four partners at a time) and the gravity far field (four source
//! nodes at a time, fmm::add_sources). An AVX register where the build targets it (each
//! operation one 256-bit instruction), otherwise a plain array; either way each lane rounds
//! exactly as the scalar operation would.

use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

pub const LANES: usize = 4;

/// Four lanes: an AVX register where the build targets AVX (x86-64-v3, .cargo/config.toml),
/// otherwise an array the compiler may vectorise as it can.
#[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
#[derive(Clone, Copy, Debug)]
pub struct F4(std::arch::x86_64::__m256d);

#[cfg(not(all(target_arch = "x86_64", target_feature = "avx")))]
#[derive(Clone, Copy, Debug)]
pub struct F4([f64; LANES]);

/// A lane mask (the result of a comparison).
#[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
#[derive(Clone, Copy, Debug)]
pub struct M4(std::arch::x86_64::__m256d);

#[cfg(not(all(target_arch = "x86_64", target_feature = "avx")))]
#[derive(Clone, Copy, Debug)]
pub struct M4([bool; LANES]);

#[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
mod imp {
    use super::{F4, LANES, M4};
    use std::arch::x86_64::*;
    // SAFETY (every block below): the build enables AVX, checked by the cfg above
    impl F4 {
        #[inline(always)]
        pub fn splat(x: f64) -> F4 {
            F4(unsafe { _mm256_set1_pd(x) })
        }
        #[inline(always)]
        pub fn new(a: [f64; LANES]) -> F4 {
            F4(unsafe { _mm256_loadu_pd(a.as_ptr()) })
        }
        #[inline(always)]
        pub fn to_array(self) -> [f64; LANES] {
            let mut a = [0.0; LANES];
            unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
            a
        }
        #[inline(always)]
        pub fn sqrt(self) -> F4 {
            F4(unsafe { _mm256_sqrt_pd(self.0) })
        }
        #[inline(always)]
        pub(super) fn add_(self, o: F4) -> F4 {
            F4(unsafe { _mm256_add_pd(self.0, o.0) })
        }
        #[inline(always)]
        pub(super) fn sub_(self, o: F4) -> F4 {
            F4(unsafe { _mm256_sub_pd(self.0, o.0) })
        }
        #[inline(always)]
        pub(super) fn mul_(self, o: F4) -> F4 {
            F4(unsafe { _mm256_mul_pd(self.0, o.0) })
        }
        #[inline(always)]
        pub(super) fn div_(self, o: F4) -> F4 {
            F4(unsafe { _mm256_div_pd(self.0, o.0) })
        }
        /// Lane-wise self < o.
        #[inline(always)]
        pub fn lt(self, o: F4) -> M4 {
            M4(unsafe { _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0) })
        }
        /// Lane-wise self ≤ o.
        #[inline(always)]
        pub fn le(self, o: F4) -> M4 {
            M4(unsafe { _mm256_cmp_pd::<_CMP_LE_OQ>(self.0, o.0) })
        }
        /// Lane-wise maximum (of two numbers; as f64::max where neither is NaN).
        #[inline(always)]
        pub fn max(self, o: F4) -> F4 {
            F4(unsafe { _mm256_max_pd(self.0, o.0) })
        }
        /// Lane-wise minimum (of two numbers; as f64::min where neither is NaN).
        #[inline(always)]
        pub fn min(self, o: F4) -> F4 {
            F4(unsafe { _mm256_min_pd(self.0, o.0) })
        }
    }
    impl M4 {
        /// `a` where the mask is set, `b` elsewhere.
        #[inline(always)]
        pub fn select(self, a: F4, b: F4) -> F4 {
            F4(unsafe { _mm256_blendv_pd(b.0, a.0, self.0) })
        }
        /// Set where both masks are.
        #[inline(always)]
        pub fn and(self, o: M4) -> M4 {
            M4(unsafe { _mm256_and_pd(self.0, o.0) })
        }
        /// Set in any lane.
        #[inline(always)]
        pub fn any(self) -> bool {
            unsafe { _mm256_movemask_pd(self.0) != 0 }
        }
        /// Set where either mask is.
        #[inline(always)]
        pub fn or(self, o: M4) -> M4 {
            M4(unsafe { _mm256_or_pd(self.0, o.0) })
        }
        /// The lanes set, as bits (lane l → bit l).
        #[inline(always)]
        pub fn bits(self) -> u32 {
            unsafe { _mm256_movemask_pd(self.0) as u32 }
        }
    }
}

#[cfg(not(all(target_arch = "x86_64", target_feature = "avx")))]
mod imp {
    use super::{F4, LANES, M4};
    impl F4 {
        #[inline(always)]
        pub fn splat(x: f64) -> F4 {
            F4([x; LANES])
        }
        #[inline(always)]
        pub fn new(a: [f64; LANES]) -> F4 {
            F4(a)
        }
        #[inline(always)]
        pub fn to_array(self) -> [f64; LANES] {
            self.0
        }
        #[inline(always)]
        pub fn sqrt(self) -> F4 {
            F4(self.0.map(f64::sqrt))
        }
        #[inline(always)]
        pub(super) fn add_(self, o: F4) -> F4 {
            F4(std::array::from_fn(|l| self.0[l] + o.0[l]))
        }
        #[inline(always)]
        pub(super) fn sub_(self, o: F4) -> F4 {
            F4(std::array::from_fn(|l| self.0[l] - o.0[l]))
        }
        #[inline(always)]
        pub(super) fn mul_(self, o: F4) -> F4 {
            F4(std::array::from_fn(|l| self.0[l] * o.0[l]))
        }
        #[inline(always)]
        pub(super) fn div_(self, o: F4) -> F4 {
            F4(std::array::from_fn(|l| self.0[l] / o.0[l]))
        }
        /// Lane-wise self < o.
        #[inline(always)]
        pub fn lt(self, o: F4) -> M4 {
            M4(std::array::from_fn(|l| self.0[l] < o.0[l]))
        }
        /// Lane-wise self ≤ o.
        #[inline(always)]
        pub fn le(self, o: F4) -> M4 {
            M4(std::array::from_fn(|l| self.0[l] <= o.0[l]))
        }
        /// Lane-wise maximum (of two numbers; as f64::max where neither is NaN).
        #[inline(always)]
        pub fn max(self, o: F4) -> F4 {
            F4(std::array::from_fn(|l| {
                if self.0[l] > o.0[l] {
                    self.0[l]
                } else {
                    o.0[l]
                }
            }))
        }
        /// Lane-wise minimum (of two numbers; as f64::min where neither is NaN).
        #[inline(always)]
        pub fn min(self, o: F4) -> F4 {
            F4(std::array::from_fn(|l| {
                if self.0[l] < o.0[l] {
                    self.0[l]
                } else {
                    o.0[l]
                }
            }))
        }
    }
    impl M4 {
        /// `a` where the mask is set, `b` elsewhere.
        #[inline(always)]
        pub fn select(self, a: F4, b: F4) -> F4 {
            F4(std::array::from_fn(
                |l| if self.0[l] { a.0[l] } else { b.0[l] },
            ))
        }
        /// Set where both masks are.
        #[inline(always)]
        pub fn and(self, o: M4) -> M4 {
            M4(std::array::from_fn(|l| self.0[l] && o.0[l]))
        }
        /// Set in any lane.
        #[inline(always)]
        pub fn any(self) -> bool {
            self.0.iter().any(|&b| b)
        }
        /// Set where either mask is.
        #[inline(always)]
        pub fn or(self, o: M4) -> M4 {
            M4(std::array::from_fn(|l| self.0[l] || o.0[l]))
        }
        /// The lanes set, as bits (lane l → bit l).
        #[inline(always)]
        pub fn bits(self) -> u32 {
            (0..LANES).map(|l| (self.0[l] as u32) << l).sum()
        }
    }
}

impl Default for F4 {
    #[inline(always)]
    fn default() -> F4 {
        F4::splat(0.0)
    }
}

impl F4 {
    #[inline(always)]
    pub fn from_fn(f: impl Fn(usize) -> f64) -> F4 {
        F4::new([f(0), f(1), f(2), f(3)])
    }
    /// The lanes added in a fixed order, (0 + 1) + (2 + 3).
    #[inline(always)]
    pub fn sum(self) -> f64 {
        let a = self.to_array();
        (a[0] + a[1]) + (a[2] + a[3])
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $imp:ident) => {
        impl $tr for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                self.$imp(o)
            }
        }
        impl $tr<f64> for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: f64) -> F4 {
                self.$imp(F4::splat(o))
            }
        }
        impl $tr<F4> for f64 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                F4::splat(self).$imp(o)
            }
        }
    };
}
binop!(Add, add, add_);
binop!(Sub, sub, sub_);
binop!(Mul, mul, mul_);
binop!(Div, div, div_);

impl Neg for F4 {
    type Output = F4;
    #[inline(always)]
    fn neg(self) -> F4 {
        // −0 − x is −x exactly, signed zeros included
        F4::splat(-0.0).sub_(self)
    }
}

impl AddAssign for F4 {
    #[inline(always)]
    fn add_assign(&mut self, o: F4) {
        *self = *self + o;
    }
}

impl SubAssign for F4 {
    #[inline(always)]
    fn sub_assign(&mut self, o: F4) {
        *self = *self - o;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_round_as_scalars() {
        let a = F4::new([1.0, 2.0, 3.0, 0.1]);
        let b = F4::new([3.0, 0.7, -1.0, 0.2]);
        let c = (a * b + 2.0) / (1.0 - b) - a.sqrt() * 3.0 + -a;
        for l in 0..LANES {
            let (x, y) = (a.to_array()[l], b.to_array()[l]);
            assert_eq!(
                c.to_array()[l],
                (x * y + 2.0) / (1.0 - y) - x.sqrt() * 3.0 + -x
            );
        }
        assert_eq!(a.sum(), (1.0 + 2.0) + (3.0 + 0.1));
        let sel = a.lt(b).select(a, F4::splat(-1.0)).to_array();
        assert_eq!(sel, [1.0, -1.0, -1.0, 0.1]);
        assert_eq!(a.max(b).to_array(), [3.0, 2.0, 3.0, 0.2]);
        assert_eq!(
            a.le(F4::splat(2.0)).select(a, b).to_array(),
            [1.0, 2.0, -1.0, 0.1]
        );
    }
}
