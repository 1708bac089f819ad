//! The branch-free sin and cos of every [`Real`](super::Real): Cody–Waite reduction to
//! [−π/4, π/4] and Taylor polynomials of degree 17/18, as `shaders/prelude_f64.wgsl`.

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
}
