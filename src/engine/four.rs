//! Four f64 lanes, for the pair law over four pairs at once.
//!
//! Each operation is written lane by lane, so the compiler chooses the instructions for the
//! processor the calling function is compiled for: two SSE2 instructions per operation on any
//! x86-64, one AVX instruction in a function compiled for AVX2 (`Batch::evaluate` is compiled
//! both ways). Every lane's operation is the scalar IEEE operation (correctly rounded, never
//! fused or reassociated), so the lanes are bitwise the scalar law on any instruction set; a
//! crate with its width fixed when it is built (`wide`) could not follow the caller.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// Four numbers side by side.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(32))]
pub(super) struct F64x4([f64; 4]);

/// A comparison's outcome per lane.
#[derive(Debug, Clone, Copy)]
pub(super) struct Mask4([bool; 4]);

impl F64x4 {
    #[inline(always)]
    pub fn new(lanes: [f64; 4]) -> F64x4 {
        F64x4(lanes)
    }

    #[inline(always)]
    pub fn splat(x: f64) -> F64x4 {
        F64x4([x; 4])
    }

    #[inline(always)]
    pub fn to_array(self) -> [f64; 4] {
        self.0
    }

    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> F64x4 {
        let a = self.0;
        F64x4([f(a[0]), f(a[1]), f(a[2]), f(a[3])])
    }

    #[inline(always)]
    fn zip(self, o: F64x4, f: impl Fn(f64, f64) -> f64) -> F64x4 {
        let (a, b) = (self.0, o.0);
        F64x4([f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2]), f(a[3], b[3])])
    }

    #[inline(always)]
    pub fn sqrt(self) -> F64x4 {
        self.map(f64::sqrt)
    }

    #[inline(always)]
    pub fn abs(self) -> F64x4 {
        self.map(f64::abs)
    }

    /// self > o, lane by lane.
    #[inline(always)]
    pub fn cmp_gt(self, o: F64x4) -> Mask4 {
        let (a, b) = (self.0, o.0);
        Mask4([a[0] > b[0], a[1] > b[1], a[2] > b[2], a[3] > b[3]])
    }
}

impl Mask4 {
    /// `t` in the lanes where the mask is set, `f` elsewhere.
    #[inline(always)]
    pub fn blend(self, t: F64x4, f: F64x4) -> F64x4 {
        let (m, t, f) = (self.0, t.0, f.0);
        F64x4(std::array::from_fn(|l| if m[l] { t[l] } else { f[l] }))
    }

    #[inline(always)]
    pub fn any(self) -> bool {
        let m = self.0;
        m[0] | m[1] | m[2] | m[3]
    }
}

macro_rules! lane_by_lane {
    ($trait:ident, $method:ident, $op:tt) => {
        impl $trait for F64x4 {
            type Output = F64x4;
            #[inline(always)]
            fn $method(self, o: F64x4) -> F64x4 {
                self.zip(o, |a, b| a $op b)
            }
        }
    };
}

lane_by_lane!(Add, add, +);
lane_by_lane!(Sub, sub, -);
lane_by_lane!(Mul, mul, *);
lane_by_lane!(Div, div, /);

impl Neg for F64x4 {
    type Output = F64x4;
    #[inline(always)]
    fn neg(self) -> F64x4 {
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
        let (x, y) = (F64x4::new(a), F64x4::new(b));
        let bits = |v: F64x4| v.to_array().map(f64::to_bits);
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
        assert!(!F64x4::splat(1.0).cmp_gt(F64x4::splat(1.0)).any());
    }
}
