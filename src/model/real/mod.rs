//! The number type the model is written in: `f64` for one run, [`Lanes`] for [`LANES`] runs
//! side by side (structure of arrays; the loops below compile to SIMD instructions).
//!
//! Both use the same `sin_cos`: Cody–Waite reduction to [−π/4, π/4] and Taylor polynomials of
//! degree 17/18, the algorithm of `shaders/prelude_f64.wgsl`. Unlike libm's it vectorizes, and
//! it is within about one ulp of it (a test checks 2 ulp).

use std::ops::{Add, Div, Mul, Neg, Sub};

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
fn unless_winding(rate: f64, tau: f64, l: f64) -> f64 {
    let hold = (tau.abs() > l) & (tau * rate > 0.0);
    if hold {
        0.0
    } else {
        rate
    }
}

const TWO_OVER_PI: f64 = std::f64::consts::FRAC_2_PI;
// π/2 in three parts of 33, 33 and 53 bits: k·P1 and k·P2 are exact for |k| < 2^20.
const PIO2_1: f64 = 1.570_796_326_734_125_6;
const PIO2_2: f64 = 6.077_100_506_303_966e-11;
const PIO2_3: f64 = 2.022_266_248_795_950_6e-21;
const SIN: [f64; 8] = [
    -1.0 / 6.0,
    1.0 / 120.0,
    -1.0 / 5040.0,
    1.0 / 362_880.0,
    -1.0 / 39_916_800.0,
    1.0 / 6_227_020_800.0,
    -1.0 / 1_307_674_368_000.0,
    1.0 / 355_687_428_096_000.0,
];
const COS: [f64; 9] = [
    -1.0 / 2.0,
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40_320.0,
    -1.0 / 3_628_800.0,
    1.0 / 479_001_600.0,
    -1.0 / 87_178_291_200.0,
    1.0 / 20_922_789_888_000.0,
    -1.0 / 6_402_373_705_728_000.0,
];

/// Floating-point operations of one [`sin_cos`]: 2 to form k, 6 for the reduction, 1 for r²,
/// 17 for the sine polynomial, 18 for the cosine one, 3 for the quadrant, 2 for the signs
/// (floor, comparisons and selects not counted).
pub const SIN_COS_FLOPS: u64 = 49;

/// sin and cos of x, branch-free.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    let k = (x * TWO_OVER_PI + 0.5).floor();
    let r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3;
    let r2 = r * r;
    let mut ps = SIN[7];
    for c in SIN[..7].iter().rev() {
        ps = *c + r2 * ps;
    }
    let s = r + r * r2 * ps;
    let mut pc = COS[8];
    for c in COS[..8].iter().rev() {
        pc = *c + r2 * pc;
    }
    let c = 1.0 + r2 * pc;
    // Quadrant k mod 4: 0 → (s, c), 1 → (c, −s), 2 → (−s, −c), 3 → (−c, s).
    let quadrant = k - 4.0 * (k * 0.25).floor();
    let odd = quadrant == 1.0 || quadrant == 3.0;
    let (a, b) = if odd { (c, s) } else { (s, c) };
    let sin_sign = if quadrant >= 2.0 { -1.0 } else { 1.0 };
    let cos_sign = if quadrant == 1.0 || quadrant == 2.0 {
        -1.0
    } else {
        1.0
    };
    (sin_sign * a, cos_sign * b)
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

/// A number that counts the floating-point operations done on it (`sin_cos` as
/// [`SIN_COS_FLOPS`], `sgn` as none): counts the work of the model's kernel.
pub mod counting {
    use super::*;
    use std::cell::Cell;

    thread_local! {
        static FLOPS: Cell<u64> = const { Cell::new(0) };
    }

    fn add(n: u64) {
        FLOPS.with(|c| c.set(c.get() + n));
    }

    /// Operations counted on this thread since the last call.
    pub fn take() -> u64 {
        FLOPS.with(|c| c.replace(0))
    }

    /// An `f64` whose every arithmetic operation adds to this thread's count (see [`take`]).
    #[derive(Clone, Copy, Debug, Default, PartialEq)]
    pub struct Counted(pub f64);

    macro_rules! counted_op {
        ($tr:ident, $f:ident, $op:tt) => {
            impl $tr for Counted {
                type Output = Counted;
                fn $f(self, o: Counted) -> Counted {
                    add(1);
                    Counted(self.0 $op o.0)
                }
            }
        };
    }
    counted_op!(Add, add, +);
    counted_op!(Sub, sub, -);
    counted_op!(Mul, mul, *);
    counted_op!(Div, div, /);

    impl Neg for Counted {
        type Output = Counted;
        fn neg(self) -> Counted {
            Counted(-self.0)
        }
    }

    impl Real for Counted {
        fn splat(x: f64) -> Self {
            Counted(x)
        }
        fn sin_cos(self) -> (Self, Self) {
            add(SIN_COS_FLOPS);
            let (s, c) = sin_cos(self.0);
            (Counted(s), Counted(c))
        }
        fn sqrt(self) -> Self {
            add(1);
            Counted(self.0.sqrt())
        }
        fn sgn(self) -> Self {
            Counted(self.0.sgn())
        }
        fn clamp_abs(self, limit: Self) -> Self {
            Counted(clamp_abs(self.0, limit.0))
        }
        fn abs(self) -> Self {
            Counted(self.0.abs())
        }
        fn max_of(self, o: Self) -> Self {
            Counted(max_of(self.0, o.0))
        }
        fn unless_winding(self, tau: Self, limit: Self) -> Self {
            Counted(unless_winding(self.0, tau.0, limit.0))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sin_cos_within_two_ulp_of_libm() {
        let mut worst: f64 = 0.0;
        for i in 0..200_001 {
            let x = -100.0 + 0.001 * i as f64 + 1e-7;
            let (s, c) = sin_cos(x);
            let (es, ec) = x.sin_cos();
            let err = (s - es).abs().max((c - ec).abs());
            worst = worst.max(err);
            assert!(
                err <= 2.0 * f64::EPSILON,
                "sin_cos({x}) = ({s}, {c}) vs ({es}, {ec})"
            );
        }
        for x in [
            0.0,
            -0.0,
            1e-300,
            1e5 + 0.25,
            -1e6 + 0.5,
            std::f64::consts::FRAC_PI_4,
        ] {
            let (s, c) = sin_cos(x);
            let (es, ec) = x.sin_cos();
            assert!((s - es).abs() <= 1e-15 * (1.0 + x.abs() * 1e-6), "{x}");
            assert!((c - ec).abs() <= 1e-15 * (1.0 + x.abs() * 1e-6), "{x}");
        }
        assert!(worst > 0.0);
    }

    #[test]
    fn sign_of_zero_is_zero() {
        assert_eq!(0.0f64.sgn(), 0.0);
        assert_eq!((-0.0f64).sgn(), 0.0);
        assert_eq!(1e-300f64.sgn(), 1.0);
        assert_eq!((-2.0f64).sgn(), -1.0);
    }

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
