// Four closed loops per invocation (CPU adapters such as lavapipe): two groups, stepped one
// after the other, of two lanes each, a lane being a vec2<real> with one component per loop.
// The `lanes` module takes it with LANES4. (On lavapipe, four separate loops give fewer
// particle-steps/s, and so do four lanes in one vec4, which spill more registers.)
alias lane = vec2<real>;
alias lane_bool = vec2<bool>;
const LANES: u32 = 2u;
const GROUPS: u32 = 2u;

// The lane of the first two values.
fn gather(a: real, b: real, c: real, d: real) -> lane {
    return lane(a, b);
}
fn lane_get(x: lane, j: u32) -> real {
    return x[j];
}
