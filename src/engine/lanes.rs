//! f64 lanes, for the pair law over several pairs at once.
//!
//! Each operation is written lane by lane, so the compiler chooses the instructions for the
//! processor the calling function is compiled for: two SSE2 instructions per operation on any
//! x86-64, one AVX instruction in a function compiled for AVX2 (`Batch::evaluate` is compiled
//! both ways). Every lane's operation is the scalar IEEE operation (correctly rounded, never
//! fused or reassociated), so the lanes are bitwise the scalar law on any instruction set; a
//! crate with its width fixed when it is built (`wide`) could not follow the caller.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// `N` numbers side by side.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(64))]
pub(super) struct Lanes<const N: usize>([f64; N]);

/// A comparison's outcome per lane.
#[derive(Debug, Clone, Copy)]
pub(super) struct Mask<const N: usize>([bool; N]);

impl<const N: usize> Lanes<N> {
    #[inline(always)]
    pub fn new(lanes: [f64; N]) -> Self {
        Lanes(lanes)
    }

    #[inline(always)]
    pub fn splat(x: f64) -> Self {
        Lanes([x; N])
    }

    #[inline(always)]
    pub fn to_array(self) -> [f64; N] {
        self.0
    }

    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        Lanes(std::array::from_fn(|l| f(self.0[l])))
    }

    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        Lanes(std::array::from_fn(|l| f(self.0[l], o.0[l])))
    }

    #[inline(always)]
    pub fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }

    #[inline(always)]
    pub fn abs(self) -> Self {
        self.map(f64::abs)
    }

    /// self > o, lane by lane.
    #[inline(always)]
    pub fn cmp_gt(self, o: Self) -> Mask<N> {
        Mask(std::array::from_fn(|l| self.0[l] > o.0[l]))
    }
}

impl<const N: usize> Mask<N> {
    /// `t` in the lanes where the mask is set, `f` elsewhere.
    #[inline(always)]
    pub fn blend(self, t: Lanes<N>, f: Lanes<N>) -> Lanes<N> {
        Lanes(std::array::from_fn(
            |l| if self.0[l] { t.0[l] } else { f.0[l] },
        ))
    }

    #[inline(always)]
    pub fn any(self) -> bool {
        self.0.iter().fold(false, |any, &m| any | m)
    }
}

macro_rules! lane_by_lane {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const N: usize> $trait for Lanes<N> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, o: Self) -> Self {
                self.zip(o, |a, b| a $op b)
            }
        }
    };
}

lane_by_lane!(Add, add, +);
lane_by_lane!(Sub, sub, -);
lane_by_lane!(Mul, mul, *);
lane_by_lane!(Div, div, /);

impl<const N: usize> Neg for Lanes<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every operation is the scalar one in each lane, to the bit (signed zeros, infinities
    /// and NaN's sign aside, which the law never makes).
    #[test]
    fn each_lane_is_the_scalar_operation() {
        let a = [1.5, -0.0, 3.0e-300, 7.25];
        let b = [0.1, 2.0, -1.0e10, 7.25];
        let (x, y) = (Lanes::<4>::new(a), Lanes::<4>::new(b));
        let bits = |v: Lanes<4>| v.to_array().map(f64::to_bits);
        let each =
            |f: fn(f64, f64) -> f64| std::array::from_fn::<_, 4, _>(|l| f(a[l], b[l]).to_bits());
        assert_eq!(bits(x + y), each(|a, b| a + b));
        assert_eq!(bits(x - y), each(|a, b| a - b));
        assert_eq!(bits(x * y), each(|a, b| a * b));
        assert_eq!(bits(x / y), each(|a, b| a / b));
        assert_eq!(bits(-x), a.map(|a| (-a).to_bits()));
        assert_eq!(bits(x.abs().sqrt()), a.map(|a| a.abs().sqrt().to_bits()));
        let gt = x.cmp_gt(y);
        let larger = std::array::from_fn(|l| if a[l] > b[l] { a[l] } else { b[l] }.to_bits());
        assert_eq!(bits(gt.blend(x, y)), larger);
        assert!(gt.any());
        assert!(!Lanes::<4>::splat(1.0).cmp_gt(Lanes::<4>::splat(1.0)).any());
    }
}
