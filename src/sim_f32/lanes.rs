//! The lane types of the f32 twin: a [`Lane`] holds one f32 per closed loop, for W loops side
//! by side (the shader's `lane`). [`L16`] is one AVX-512 register (16 loops), [`L8`] one AVX
//! register (8 loops), [`L1`] a plain f32 (one loop; machines without either, and tests).
//! Every operation is one vector instruction, the same IEEE operation in every lane: no FMA
//! (the shader has none, and Rust never contracts a·b + c), so every width gives the same
//! bits, and so does a lane of the shader that does the same operations in the same order.
//!
//! Also the f32 `sin_cos` of `shaders/prelude_f32.wgsl`, constant for constant.

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Sub};

/// W closed loops' f32 values, and the operations the shader applies to a `lane`.
pub trait Lane:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f32, Output = Self>
    + Sub<f32, Output = Self>
    + Mul<f32, Output = Self>
{
    /// One bool per loop (`lane_bool`).
    type Mask: Copy + BitAnd<Output = Self::Mask> + BitOr<Output = Self::Mask>;
    /// Loops per value.
    const WIDTH: usize;
    /// `lane(x)`: x in every loop.
    fn splat(x: f32) -> Self;
    /// Loop l's value from `f(l)`.
    fn from_fn(f: impl FnMut(usize) -> f32) -> Self;
    /// Loop l's value.
    fn get(self, l: usize) -> f32;
    /// `abs`.
    fn abs(self) -> Self;
    /// `sqrt`, correctly rounded.
    fn sqrt(self) -> Self;
    /// `floor`.
    fn floor(self) -> Self;
    /// `max` of two finite values (only metrics of live runs pass through it).
    fn max(self, o: Self) -> Self;
    /// `>`, `<`, `<=`, `>=`, `==`: false where either side is NaN.
    fn gt(self, o: Self) -> Self::Mask;
    /// See [`Lane::gt`].
    fn lt(self, o: Self) -> Self::Mask;
    /// See [`Lane::gt`].
    fn le(self, o: Self) -> Self::Mask;
    /// See [`Lane::gt`].
    fn ge(self, o: Self) -> Self::Mask;
    /// See [`Lane::gt`].
    fn eq(self, o: Self) -> Self::Mask;
    /// `select(f, t, c)`: t where c holds, f elsewhere.
    fn select(f: Self, t: Self, c: Self::Mask) -> Self;
    /// `any(c)`.
    fn any(c: Self::Mask) -> bool;
}

/// WGSL's `select(f, t, c)`.
#[inline(always)]
pub fn select<L: Lane>(f: L, t: L, c: L::Mask) -> L {
    L::select(f, t, c)
}

/// One loop: a plain f32.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct L1(pub f32);

macro_rules! scalar_ops {
    ($t:ident, $($tr:ident $f:ident $op:tt),*) => {$(
        impl $tr for $t {
            type Output = $t;
            #[inline(always)]
            fn $f(self, o: $t) -> $t {
                $t(self.0 $op o.0)
            }
        }
        impl $tr<f32> for $t {
            type Output = $t;
            #[inline(always)]
            fn $f(self, o: f32) -> $t {
                $t(self.0 $op o)
            }
        }
    )*};
}
scalar_ops!(L1, Add add +, Sub sub -, Mul mul *, Div div /);

impl Neg for L1 {
    type Output = L1;
    #[inline(always)]
    fn neg(self) -> L1 {
        L1(-self.0)
    }
}

impl Lane for L1 {
    type Mask = bool;
    const WIDTH: usize = 1;
    #[inline(always)]
    fn splat(x: f32) -> Self {
        L1(x)
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f32) -> Self {
        L1(f(0))
    }
    #[inline(always)]
    fn get(self, _l: usize) -> f32 {
        self.0
    }
    #[inline(always)]
    fn abs(self) -> Self {
        L1(self.0.abs())
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        L1(self.0.sqrt())
    }
    #[inline(always)]
    fn floor(self) -> Self {
        L1(self.0.floor())
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        L1(if o.0 > self.0 { o.0 } else { self.0 })
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self.0 > o.0
    }
    #[inline(always)]
    fn lt(self, o: Self) -> bool {
        self.0 < o.0
    }
    #[inline(always)]
    fn le(self, o: Self) -> bool {
        self.0 <= o.0
    }
    #[inline(always)]
    fn ge(self, o: Self) -> bool {
        self.0 >= o.0
    }
    #[inline(always)]
    fn eq(self, o: Self) -> bool {
        self.0 == o.0
    }
    #[inline(always)]
    fn select(f: Self, t: Self, c: bool) -> Self {
        if c {
            t
        } else {
            f
        }
    }
    #[inline(always)]
    fn any(c: bool) -> bool {
        c
    }
}

#[cfg(target_arch = "x86_64")]
pub use x86::{L16, L8};

#[cfg(target_arch = "x86_64")]
mod x86 {
    //! The vector lanes. Their methods are inlined into the kernel, which is compiled with
    //! the features they need (the AVX-512 and AVX2 copies of `run_chunk_lanes` in the parent
    //! module), and called only where those features were detected.
    // SAFETY (every `unsafe` block below): these intrinsics need AVX-512F (L16) or AVX (L8);
    // the lanes are constructed only in code compiled for and run on CPUs with them.
    #![allow(unsafe_code)]

    use super::Lane;
    use std::arch::x86_64::*;
    use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Sub};

    /// 16 loops in one AVX-512 register.
    #[derive(Clone, Copy, Debug)]
    pub struct L16(__m512);

    /// 8 loops in one AVX register.
    #[derive(Clone, Copy, Debug)]
    pub struct L8(__m256);

    /// L8's mask: all ones where true.
    #[derive(Clone, Copy, Debug)]
    pub struct M8(__m256);

    macro_rules! vector_ops {
        ($t:ident, $splat:ident, $($tr:ident $f:ident $intr:ident),*) => {$(
            impl $tr for $t {
                type Output = $t;
                #[inline(always)]
                fn $f(self, o: $t) -> $t {
                    unsafe { $t($intr(self.0, o.0)) }
                }
            }
            impl $tr<f32> for $t {
                type Output = $t;
                #[inline(always)]
                fn $f(self, o: f32) -> $t {
                    unsafe { $t($intr(self.0, $splat(o))) }
                }
            }
        )*};
    }
    vector_ops!(L16, _mm512_set1_ps, Add add _mm512_add_ps, Sub sub _mm512_sub_ps,
                Mul mul _mm512_mul_ps, Div div _mm512_div_ps);
    vector_ops!(L8, _mm256_set1_ps, Add add _mm256_add_ps, Sub sub _mm256_sub_ps,
                Mul mul _mm256_mul_ps, Div div _mm256_div_ps);

    impl Neg for L16 {
        type Output = L16;
        #[inline(always)]
        fn neg(self) -> L16 {
            // The sign bit flipped (not 0 − x, which differs at ±0).
            unsafe {
                let sign = _mm512_set1_epi32(i32::MIN);
                L16(_mm512_castsi512_ps(_mm512_xor_si512(
                    _mm512_castps_si512(self.0),
                    sign,
                )))
            }
        }
    }
    impl Neg for L8 {
        type Output = L8;
        #[inline(always)]
        fn neg(self) -> L8 {
            unsafe { L8(_mm256_xor_ps(self.0, _mm256_set1_ps(-0.0))) }
        }
    }
    impl BitAnd for M8 {
        type Output = M8;
        #[inline(always)]
        fn bitand(self, o: M8) -> M8 {
            unsafe { M8(_mm256_and_ps(self.0, o.0)) }
        }
    }
    impl BitOr for M8 {
        type Output = M8;
        #[inline(always)]
        fn bitor(self, o: M8) -> M8 {
            unsafe { M8(_mm256_or_ps(self.0, o.0)) }
        }
    }

    impl Lane for L16 {
        type Mask = __mmask16;
        const WIDTH: usize = 16;
        #[inline(always)]
        fn splat(x: f32) -> Self {
            unsafe { L16(_mm512_set1_ps(x)) }
        }
        #[inline(always)]
        fn from_fn(mut f: impl FnMut(usize) -> f32) -> Self {
            let a: [f32; 16] = std::array::from_fn(&mut f);
            unsafe { L16(_mm512_loadu_ps(a.as_ptr())) }
        }
        #[inline(always)]
        fn get(self, l: usize) -> f32 {
            let mut a = [0.0f32; 16];
            unsafe { _mm512_storeu_ps(a.as_mut_ptr(), self.0) };
            a[l]
        }
        #[inline(always)]
        fn abs(self) -> Self {
            unsafe {
                let m = _mm512_set1_epi32(i32::MAX);
                L16(_mm512_castsi512_ps(_mm512_and_si512(
                    _mm512_castps_si512(self.0),
                    m,
                )))
            }
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            unsafe { L16(_mm512_sqrt_ps(self.0)) }
        }
        #[inline(always)]
        fn floor(self) -> Self {
            unsafe {
                L16(_mm512_roundscale_ps::<
                    { _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC },
                >(self.0))
            }
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            // o where o > self, else self (as L1's).
            Self::select(self, o, o.gt(self))
        }
        #[inline(always)]
        fn gt(self, o: Self) -> __mmask16 {
            unsafe { _mm512_cmp_ps_mask::<_CMP_GT_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn lt(self, o: Self) -> __mmask16 {
            unsafe { _mm512_cmp_ps_mask::<_CMP_LT_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn le(self, o: Self) -> __mmask16 {
            unsafe { _mm512_cmp_ps_mask::<_CMP_LE_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn ge(self, o: Self) -> __mmask16 {
            unsafe { _mm512_cmp_ps_mask::<_CMP_GE_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn eq(self, o: Self) -> __mmask16 {
            unsafe { _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn select(f: Self, t: Self, c: __mmask16) -> Self {
            unsafe { L16(_mm512_mask_blend_ps(c, f.0, t.0)) }
        }
        #[inline(always)]
        fn any(c: __mmask16) -> bool {
            c != 0
        }
    }

    impl Lane for L8 {
        type Mask = M8;
        const WIDTH: usize = 8;
        #[inline(always)]
        fn splat(x: f32) -> Self {
            unsafe { L8(_mm256_set1_ps(x)) }
        }
        #[inline(always)]
        fn from_fn(mut f: impl FnMut(usize) -> f32) -> Self {
            let a: [f32; 8] = std::array::from_fn(&mut f);
            unsafe { L8(_mm256_loadu_ps(a.as_ptr())) }
        }
        #[inline(always)]
        fn get(self, l: usize) -> f32 {
            let mut a = [0.0f32; 8];
            unsafe { _mm256_storeu_ps(a.as_mut_ptr(), self.0) };
            a[l]
        }
        #[inline(always)]
        fn abs(self) -> Self {
            unsafe { L8(_mm256_andnot_ps(_mm256_set1_ps(-0.0), self.0)) }
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            unsafe { L8(_mm256_sqrt_ps(self.0)) }
        }
        #[inline(always)]
        fn floor(self) -> Self {
            unsafe { L8(_mm256_floor_ps(self.0)) }
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            Self::select(self, o, o.gt(self))
        }
        #[inline(always)]
        fn gt(self, o: Self) -> M8 {
            unsafe { M8(_mm256_cmp_ps::<_CMP_GT_OQ>(self.0, o.0)) }
        }
        #[inline(always)]
        fn lt(self, o: Self) -> M8 {
            unsafe { M8(_mm256_cmp_ps::<_CMP_LT_OQ>(self.0, o.0)) }
        }
        #[inline(always)]
        fn le(self, o: Self) -> M8 {
            unsafe { M8(_mm256_cmp_ps::<_CMP_LE_OQ>(self.0, o.0)) }
        }
        #[inline(always)]
        fn ge(self, o: Self) -> M8 {
            unsafe { M8(_mm256_cmp_ps::<_CMP_GE_OQ>(self.0, o.0)) }
        }
        #[inline(always)]
        fn eq(self, o: Self) -> M8 {
            unsafe { M8(_mm256_cmp_ps::<_CMP_EQ_OQ>(self.0, o.0)) }
        }
        #[inline(always)]
        fn select(f: Self, t: Self, c: M8) -> Self {
            unsafe { L8(_mm256_blendv_ps(f.0, t.0, c.0)) }
        }
        #[inline(always)]
        fn any(c: M8) -> bool {
            unsafe { _mm256_movemask_ps(c.0) != 0 }
        }
    }
}

/// A WGSL literal as an f32 `real`: an abstract float (f64) first, then rounded, as naga does.
const fn lit(x: f64) -> f32 {
    x as f32
}

/// sin and cos of one lane value.
#[derive(Clone, Copy)]
pub struct SinCos<L> {
    /// sin x.
    pub s: L,
    /// cos x.
    pub c: L,
}

/// `sin_cos` of prelude_f32.wgsl: one shared reduction x = k·π/2 + r (π/2 in three parts,
/// Cody–Waite) and the Cephes single-precision polynomials on |r| ≤ π/4, the quadrant chosen
/// by selects. The constants are the shader's literals, rounded as WGSL rounds them.
#[inline(always)]
#[allow(clippy::excessive_precision, clippy::approx_constant)] // the shader's literals as written
pub fn sin_cos<L: Lane>(x: L) -> SinCos<L> {
    const HALF: f32 = 0.5;
    const ONE: f32 = 1.0;
    const TWO_OVER_PI: f32 = lit(0.63661977236758134);
    const PIO2: [f32; 3] = [
        lit(1.5703125),
        lit(4.837512969970703125e-4),
        lit(7.54978995489188216e-8),
    ];
    const S: [f32; 3] = [
        lit(-1.6666654611e-1),
        lit(8.3321608736e-3),
        lit(-1.9515295891e-4),
    ];
    const C: [f32; 3] = [
        lit(4.166664568298827e-2),
        lit(-1.388731625493765e-3),
        lit(2.443315711809948e-5),
    ];
    let k = (x * TWO_OVER_PI + HALF).floor();
    let r = ((x - k * PIO2[0]) - k * PIO2[1]) - k * PIO2[2];
    let r2 = r * r;
    let s = r + r * r2 * (r2 * (r2 * S[2] + S[1]) + S[0]);
    let c = L::splat(ONE) - r2 * HALF + r2 * r2 * (r2 * (r2 * C[2] + C[1]) + C[0]);
    let q = k - (k * 0.25).floor() * 4.0;
    let (one, two, three) = (L::splat(1.0), L::splat(2.0), L::splat(3.0));
    let swap = q.eq(one) | q.eq(three);
    let sv = select(s, c, swap);
    let cv = select(c, s, swap);
    SinCos {
        s: select(sv, -sv, q.ge(two)),
        c: select(cv, -cv, q.eq(one) | q.eq(two)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sin_cos_is_accurate() {
        for i in 0..4096 {
            let x = -40.0 + i as f32 * 0.0195;
            let sc = sin_cos(L1(x));
            let (s, c) = f64::from(x).sin_cos();
            assert!((f64::from(sc.s.0) - s).abs() < 2e-7, "sin {x}");
            assert!((f64::from(sc.c.0) - c).abs() < 2e-7, "cos {x}");
        }
        // Small arguments keep their relative accuracy (the kernel takes sin of half-angle
        // deviations).
        for e in [1e-3_f32, 1e-5, 1e-7, 1e-9, -3e-6] {
            let s = sin_cos(L1(e)).s.0;
            assert!(((f64::from(s) - f64::from(e).sin()) / f64::from(e)).abs() < 1.2e-7);
        }
    }
}
