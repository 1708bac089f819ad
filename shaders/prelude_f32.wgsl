// Precision prelude for f32: every GPU has it. Prepended to closed_loop.wgsl.
alias real = f32;

const ZERO: real = 0.0;
const HALF: real = 0.5;
const ONE: real = 1.0;
const TWO: real = 2.0;
const SIX: real = 6.0;

fn sin_cos(x: real) -> vec2<real> {
    return vec2<real>(sin(x), cos(x));
}
