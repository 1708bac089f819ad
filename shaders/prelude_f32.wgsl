// Precision prelude for f32: every GPU has it. The `prelude` module takes it without F64
// (sin_cos works on the `lane` of the lane file).
alias real = f32;

const ZERO: real = 0.0;
const HALF: real = 0.5;
const ONE: real = 1.0;
const TWO: real = 2.0;
const SIX: real = 6.0;

// sin and cos with one shared reduction, x = k·π/2 + r (π/2 in three parts, Cody–Waite), and
// the Cephes single-precision polynomials on |r| ≤ π/4; the quadrant is chosen without
// branches. Not the built-ins: WGSL promises them only an absolute error of 2^-11 on [−π, π],
// and the shader needs sin of small half-angle deviations to a relative accuracy.
struct SinCos { s: lane, c: lane }

fn sin_cos(x: lane) -> SinCos {
    let k = floor(x * 0.63661977236758134 + HALF);
    let r = ((x - k * 1.5703125) - k * 4.837512969970703125e-4) - k * 7.54978995489188216e-8;
    let r2 = r * r;
    let s = r + r * r2 * (-1.6666654611e-1 + r2 * (8.3321608736e-3 + r2 * -1.9515295891e-4));
    let c = ONE - HALF * r2
        + r2 * r2 * (4.166664568298827e-2 + r2 * (-1.388731625493765e-3 + r2 * 2.443315711809948e-5));
    let q = k - 4.0 * floor(k * 0.25);
    let swap = (q == lane(1.0)) | (q == lane(3.0));
    let sv = select(s, c, swap);
    let cv = select(c, s, swap);
    return SinCos(select(sv, -sv, q >= lane(2.0)), select(cv, -cv, (q == lane(1.0)) | (q == lane(2.0))));
}
