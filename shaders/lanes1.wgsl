// One closed loop per invocation (GPUs): a lane is one real, one group of lanes. The `lanes`
// module takes it without LANES4.
alias lane = real;
alias lane_bool = bool;
const LANES: u32 = 1u;
const GROUPS: u32 = 1u;

// The lane of the first value (the others are for lanes2.wgsl).
fn gather(a: real, b: real, c: real, d: real) -> lane {
    return a;
}
fn lane_get(x: lane, j: u32) -> real {
    return x;
}
