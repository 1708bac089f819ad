//! The number type the model is written in: `f64` for one run, [`Lanes`] for [`LANES`] runs
//! side by side (structure of arrays; the loops below compile to SIMD instructions).
//!
//! Both use the same [`sin_cos`]: Cody–Waite reduction to [−π/4, π/4] and Taylor polynomials
//! of degree 17/18, the algorithm of `shaders/prelude_f64.wgsl`. Unlike libm's it vectorizes,
//! and it is within about one ulp of it (a test checks 2 ulp).
//!
//! Here the traits ([`Real`], [`LaneVec`], [`JointValues`]) and `f64`'s [`Real`]; in
//! `trig.rs` the sine and cosine, in `lanes.rs` the lane vectors ([`Lanes`], 8 × f64, and
//! [`Lanes32`], 16 × f32), in [`counting`] a number that counts its operations.

pub mod counting;
mod lanes;
mod trig;

use std::ops::{Add, Div, Mul, Neg, Sub};

pub use lanes::{Lanes, Lanes32, Sums32, LANES, LANES32};
pub use trig::{sin_cos, SIN_COS_FLOPS};

/// Arithmetic the model needs.
pub trait Real:
    Copy
    + Default
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// `x` in every lane (the value itself for `f64`).
    fn splat(x: f64) -> Self;
    /// (sin, cos) of the value, by [`sin_cos`] in every lane.
    fn sin_cos(self) -> (Self, Self);
    /// The square root.
    fn sqrt(self) -> Self;
    /// sgn with sgn(0) = 0.
    fn sgn(self) -> Self;
    /// The value clamped to [−limit, limit] (NaN stays NaN): the torque a limited joint
    /// receives.
    fn clamp_abs(self, limit: Self) -> Self;
    /// |x|.
    fn abs(self) -> Self;
    /// The larger of the two (the first if either is NaN).
    fn max_of(self, o: Self) -> Self;
    /// This rate of ν, or 0 where τ is clamped and the rate would push it further into the
    /// limit (|τ| > L and τ·rate > 0: τ > L and rate > 0, or τ < −L and rate < 0):
    /// conditional anti-windup.
    fn unless_winding(self, tau: Self, limit: Self) -> Self;
    /// 1 where |x| < limit, 0 elsewhere (NaN included): whether a commanded torque is inside
    /// its limit, as MuJoCo asks before it takes an actuator's kv implicitly.
    fn inside(self, limit: Self) -> Self;
}

// Written as selects without short-circuits, so that the lane loops vectorize.
#[inline(always)]
fn clamp_abs(x: f64, l: f64) -> f64 {
    let y = if x > l { l } else { x };
    if x < -l {
        -l
    } else {
        y
    }
}

#[inline(always)]
fn max_of(a: f64, b: f64) -> f64 {
    if b > a {
        b
    } else {
        a
    }
}

#[inline(always)]
fn inside(x: f64, l: f64) -> f64 {
    if x.abs() < l {
        1.0
    } else {
        0.0
    }
}

#[inline(always)]
fn unless_winding(rate: f64, tau: f64, l: f64) -> f64 {
    let hold = (tau.abs() > l) & (tau * rate > 0.0);
    if hold {
        0.0
    } else {
        rate
    }
}

impl Real for f64 {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        sin_cos(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn sgn(self) -> Self {
        if self > 0.0 {
            1.0
        } else if self < 0.0 {
            -1.0
        } else {
            0.0
        }
    }
    #[inline(always)]
    fn clamp_abs(self, limit: Self) -> Self {
        clamp_abs(self, limit)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn max_of(self, o: Self) -> Self {
        max_of(self, o)
    }
    #[inline(always)]
    fn unless_winding(self, tau: Self, limit: Self) -> Self {
        unless_winding(self, tau, limit)
    }
    #[inline(always)]
    fn inside(self, limit: Self) -> Self {
        inside(self, limit)
    }
}

/// `[f(0), f(1), …]` by a plain loop (which, unlike `std::array::from_fn`, is always inlined
/// into the vectorized kernel).
#[inline(always)]
pub fn each<T: Copy + Default, const N: usize>(f: impl Fn(usize) -> T) -> [T; N] {
    let mut out = [T::default(); N];
    for (i, o) in out.iter_mut().enumerate() {
        *o = f(i);
    }
    out
}

/// A vector of runs side by side, the number type of the batched loop (`sim::group`): its
/// width and its lanes one at a time, as f64.
pub trait LaneVec: Real + PartialEq + Send + Sync + 'static {
    /// Runs per value.
    const WIDTH: usize;
    /// One f64 per lane: where the loop sums the MRSE, in f64 whatever the lanes' type.
    type Sums: Copy + Default + std::ops::IndexMut<usize, Output = f64>;
    /// Lane l, as f64.
    fn get(&self, l: usize) -> f64;
    /// Sets lane l (rounded to the lane's type).
    fn set(&mut self, l: usize, v: f64);
    /// Lane l from `f(l)`.
    fn from_fn(f: impl Fn(usize) -> f64) -> Self;
}

/// A gain's value at each joint: [`Same`] for a gain the joints share (the paper's), an array
/// `[T; N]` for one gain per joint. The laws are written once over it; `Same` compiles to the
/// scalar it holds.
pub trait JointValues<T>: Copy {
    /// The value at joint `j`.
    fn at(&self, j: usize) -> T;
    /// The values `f(j)` of joints 0.. (`Same`: `f(0)`).
    fn from_fn(f: impl FnMut(usize) -> T) -> Self;
}

/// One value for every joint.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Same<T>(pub T);

impl<T: Copy> JointValues<T> for Same<T> {
    #[inline(always)]
    fn at(&self, _: usize) -> T {
        self.0
    }
    fn from_fn(mut f: impl FnMut(usize) -> T) -> Self {
        Same(f(0))
    }
}

impl<T: Copy, const N: usize> JointValues<T> for [T; N] {
    #[inline(always)]
    fn at(&self, j: usize) -> T {
        self[j]
    }
    fn from_fn(f: impl FnMut(usize) -> T) -> Self {
        std::array::from_fn(f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sign_of_zero_is_zero() {
        assert_eq!(0.0f64.sgn(), 0.0);
        assert_eq!((-0.0f64).sgn(), 0.0);
        assert_eq!(1e-300f64.sgn(), 1.0);
        assert_eq!((-2.0f64).sgn(), -1.0);
    }
}
