// Module `dispatch` (assembled by src/eval/gpu/shader.rs). How an invocation picks its closed
// loops (WORKGROUP_SIZE, lanes_of).

// Set by the host (GpuOptions::workgroup_size).
override WORKGROUP_SIZE: u32 = 64u;

// An invocation steps GROUPS sets of LANES closed loops (the lane file's), K = GROUPS·LANES
// in all. A workgroup takes the next K·WORKGROUP_SIZE gain sets, or what is left of the chunk,
// len of them: s = ⌈len / K⌉ invocations step gain sets lid + j·s (j < K) of those, so a short
// batch is spread over all the loops of few invocations instead of one loop of many. Past the
// end (at most K − 1 in the last invocation) a copy of the last gain set is stepped and not
// stored. A run that has left the bound is carried on (its result discarded) until all the
// invocation's runs have ended.
fn lanes_of(g0: u32, s: u32, end: u32, base: u32, group: u32) -> Lanes {
    let j0 = group * LANES;
    var g = array<u32, 4>(0u, 0u, 0u, 0u);
    var valid = array<bool, 4>(false, false, false, false);
    for (var j = 0u; j < LANES; j++) {
        let gj = g0 + (j0 + j) * s;
        g[j] = min(gj, end);
        valid[j] = gj <= end;
    }
    for (var j = LANES; j < 4u; j++) {
        g[j] = g[0];
    }
    return Lanes(g, valid, base);
}
