// Precision prelude for f64 (needs SHADER_F64). The `prelude` module takes it with F64
// (sin_cos works on the `lane` of the lane file).
//
// Vulkan's built-in sin/cos are 32-bit only (on lavapipe they silently return NaN for f64), so
// sin_cos is computed here: Cody–Waite reduction x = k·π/2 + r with π/2 split in three parts
// (33 + 33 + 53 bits, so k·P1 and k·P2 are exact for |k| < 2^20), then the Taylor series of sin
// and cos on |r| ≤ π/4 to degree 17 and 18 (truncation below 1e-19).
alias real = f64;

const ZERO: real = 0.0lf;
const HALF: real = 0.5lf;
const ONE: real = 1.0lf;
const TWO: real = 2.0lf;
const SIX: real = 6.0lf;

const TWO_OVER_PI: real = 0.6366197723675814lf;
const PIO2_1: real = 1.57079632673412561417lf;
const PIO2_2: real = 6.07710050630396597660e-11lf;
const PIO2_3: real = 2.02226624879595063154e-21lf;

struct SinCos { s: lane, c: lane }

fn sin_cos(x: lane) -> SinCos {
    let k = floor(x * TWO_OVER_PI + HALF);
    let r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3;
    let r2 = r * r;
    let s = r + r * r2 * (-0.16666666666666666lf + r2 * (0.008333333333333333lf
        + r2 * (-0.0001984126984126984lf + r2 * (2.7557319223985893e-06lf
        + r2 * (-2.505210838544172e-08lf + r2 * (1.6059043836821613e-10lf
        + r2 * (-7.647163731819816e-13lf + r2 * 2.8114572543455206e-15lf)))))));
    let c = ONE + r2 * (-0.5lf + r2 * (0.041666666666666664lf + r2 * (-0.001388888888888889lf
        + r2 * (2.48015873015873e-05lf + r2 * (-2.755731922398589e-07lf
        + r2 * (2.08767569878681e-09lf + r2 * (-1.1470745597729725e-11lf
        + r2 * (4.779477332387385e-14lf + r2 * -1.5619206968586225e-16lf))))))));
    // Quadrant k mod 4 (exact in f64 for |k| < 2^52), chosen without branches: (s, c),
    // (c, −s), (−s, −c), (−c, s).
    let q = k - 4.0lf * floor(k * 0.25lf);
    let swap = (q == lane(1.0lf)) | (q == lane(3.0lf));
    let sv = select(s, c, swap);
    let cv = select(c, s, swap);
    return SinCos(select(sv, -sv, q >= lane(2.0lf)), select(cv, -cv, (q == lane(1.0lf)) | (q == lane(2.0lf))));
}
