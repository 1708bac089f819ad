//! Runs side by side, structure of arrays: [`Lanes`] (8 × f64, the reference) and [`Lanes32`]
//! (16 × f32, the CPU's f32 path of a URDF robot); each operation is a plain loop over the
//! lanes that compiles to SIMD instructions.

use std::ops::{Add, Div, Mul, Neg, Sub};

use super::{clamp_abs, inside, max_of, sin_cos, unless_winding, LaneVec, Real};

/// Runs integrated side by side: 8 × f64 fills an AVX-512 register.
pub const LANES: usize = 8;

/// One f64 per run.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[repr(align(64))]
pub struct Lanes(pub [f64; LANES]);

impl Lanes {
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Lanes {
        let mut r = [0.0; LANES];
        for l in 0..LANES {
            r[l] = f(self.0[l]);
        }
        Lanes(r)
    }
    #[inline(always)]
    fn zip(self, o: Lanes, f: impl Fn(f64, f64) -> f64) -> Lanes {
        let mut r = [0.0; LANES];
        for l in 0..LANES {
            r[l] = f(self.0[l], o.0[l]);
        }
        Lanes(r)
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for Lanes {
            type Output = Lanes;
            #[inline(always)]
            fn $f(self, o: Lanes) -> Lanes {
                self.zip(o, |a, b| a $op b)
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl Neg for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn neg(self) -> Lanes {
        self.map(|a| -a)
    }
}

impl Real for Lanes {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Lanes([x; LANES])
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let mut s = [0.0; LANES];
        let mut c = [0.0; LANES];
        for l in 0..LANES {
            (s[l], c[l]) = sin_cos(self.0[l]);
        }
        (Lanes(s), Lanes(c))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn sgn(self) -> Self {
        self.map(<f64 as Real>::sgn)
    }
    #[inline(always)]
    fn clamp_abs(self, limit: Self) -> Self {
        self.zip(limit, clamp_abs)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.map(f64::abs)
    }
    #[inline(always)]
    fn max_of(self, o: Self) -> Self {
        self.zip(o, max_of)
    }
    #[inline(always)]
    fn unless_winding(self, tau: Self, limit: Self) -> Self {
        let mut r = [0.0; LANES];
        for l in 0..LANES {
            r[l] = unless_winding(self.0[l], tau.0[l], limit.0[l]);
        }
        Lanes(r)
    }
    #[inline(always)]
    fn inside(self, limit: Self) -> Self {
        let mut r = [0.0; LANES];
        for l in 0..LANES {
            r[l] = inside(self.0[l], limit.0[l]);
        }
        Lanes(r)
    }
}

impl std::ops::Index<usize> for Lanes {
    type Output = f64;
    #[inline(always)]
    fn index(&self, l: usize) -> &f64 {
        &self.0[l]
    }
}

impl std::ops::IndexMut<usize> for Lanes {
    #[inline(always)]
    fn index_mut(&mut self, l: usize) -> &mut f64 {
        &mut self.0[l]
    }
}

impl LaneVec for Lanes {
    const WIDTH: usize = LANES;
    type Sums = Lanes;
    #[inline(always)]
    fn get(&self, l: usize) -> f64 {
        self.0[l]
    }
    #[inline(always)]
    fn set(&mut self, l: usize, v: f64) {
        self.0[l] = v;
    }
    #[inline(always)]
    fn from_fn(f: impl Fn(usize) -> f64) -> Self {
        let mut r = [0.0; LANES];
        for (l, x) in r.iter_mut().enumerate() {
            *x = f(l);
        }
        Lanes(r)
    }
}

/// Runs of [`Lanes32`] side by side: 16 × f32 fills an AVX-512 register (two AVX2 ones), as
/// 8 × f64 does.
pub const LANES32: usize = 16;

/// One f32 per run: the CPU's f32 path of a URDF robot. Each operation is the IEEE f32
/// operation in every lane (Rust never contracts a·b + c into an FMA); `sin_cos` is the f64
/// [`sin_cos`] of the lane's value, rounded to f32.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[repr(align(64))]
pub struct Lanes32(pub [f32; LANES32]);

impl Lanes32 {
    #[inline(always)]
    fn map(self, f: impl Fn(f32) -> f32) -> Lanes32 {
        let mut r = [0.0; LANES32];
        for l in 0..LANES32 {
            r[l] = f(self.0[l]);
        }
        Lanes32(r)
    }
    #[inline(always)]
    fn zip(self, o: Lanes32, f: impl Fn(f32, f32) -> f32) -> Lanes32 {
        let mut r = [0.0; LANES32];
        for l in 0..LANES32 {
            r[l] = f(self.0[l], o.0[l]);
        }
        Lanes32(r)
    }
}

macro_rules! lane32_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for Lanes32 {
            type Output = Lanes32;
            #[inline(always)]
            fn $f(self, o: Lanes32) -> Lanes32 {
                self.zip(o, |a, b| a $op b)
            }
        }
    };
}
lane32_op!(Add, add, +);
lane32_op!(Sub, sub, -);
lane32_op!(Mul, mul, *);
lane32_op!(Div, div, /);

impl Neg for Lanes32 {
    type Output = Lanes32;
    #[inline(always)]
    fn neg(self) -> Lanes32 {
        self.map(|a| -a)
    }
}

impl Real for Lanes32 {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Lanes32([x as f32; LANES32])
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let mut s = [0.0; LANES32];
        let mut c = [0.0; LANES32];
        for l in 0..LANES32 {
            let (a, b) = sin_cos(f64::from(self.0[l]));
            (s[l], c[l]) = (a as f32, b as f32);
        }
        (Lanes32(s), Lanes32(c))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f32::sqrt)
    }
    #[inline(always)]
    fn sgn(self) -> Self {
        self.map(|x| {
            if x > 0.0 {
                1.0
            } else if x < 0.0 {
                -1.0
            } else {
                0.0
            }
        })
    }
    #[inline(always)]
    fn clamp_abs(self, limit: Self) -> Self {
        self.zip(limit, |x, l| {
            let y = if x > l { l } else { x };
            if x < -l {
                -l
            } else {
                y
            }
        })
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.map(f32::abs)
    }
    #[inline(always)]
    fn max_of(self, o: Self) -> Self {
        self.zip(o, |a, b| if b > a { b } else { a })
    }
    #[inline(always)]
    fn unless_winding(self, tau: Self, limit: Self) -> Self {
        let mut r = [0.0; LANES32];
        for l in 0..LANES32 {
            let hold = (tau.0[l].abs() > limit.0[l]) & (tau.0[l] * self.0[l] > 0.0);
            r[l] = if hold { 0.0 } else { self.0[l] };
        }
        Lanes32(r)
    }
    #[inline(always)]
    fn inside(self, limit: Self) -> Self {
        let mut r = [0.0; LANES32];
        for l in 0..LANES32 {
            r[l] = if self.0[l].abs() < limit.0[l] {
                1.0
            } else {
                0.0
            };
        }
        Lanes32(r)
    }
}

/// One f64 per lane of a [`Lanes32`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(align(64))]
pub struct Sums32(pub [f64; LANES32]);

impl Default for Sums32 {
    fn default() -> Self {
        Sums32([0.0; LANES32])
    }
}

impl std::ops::Index<usize> for Sums32 {
    type Output = f64;
    #[inline(always)]
    fn index(&self, l: usize) -> &f64 {
        &self.0[l]
    }
}

impl std::ops::IndexMut<usize> for Sums32 {
    #[inline(always)]
    fn index_mut(&mut self, l: usize) -> &mut f64 {
        &mut self.0[l]
    }
}

impl LaneVec for Lanes32 {
    const WIDTH: usize = LANES32;
    type Sums = Sums32;
    #[inline(always)]
    fn get(&self, l: usize) -> f64 {
        f64::from(self.0[l])
    }
    #[inline(always)]
    fn set(&mut self, l: usize, v: f64) {
        self.0[l] = v as f32;
    }
    #[inline(always)]
    fn from_fn(f: impl Fn(usize) -> f64) -> Self {
        let mut r = [0.0; LANES32];
        for (l, x) in r.iter_mut().enumerate() {
            *x = f(l) as f32;
        }
        Lanes32(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_equal_scalar() {
        let x = Lanes(std::array::from_fn(|l| l as f64 * 0.7 - 2.0));
        let (s, c) = x.sin_cos();
        for l in 0..LANES {
            assert_eq!((s.0[l], c.0[l]), sin_cos(x.0[l]));
        }
        assert_eq!(Lanes::splat(-3.0).sgn(), Lanes::splat(-1.0));
        assert_eq!(Lanes::splat(0.0).sgn(), Lanes::splat(0.0));
    }
}
