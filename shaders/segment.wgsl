// Module `segment` (assembled by src/eval/gpu/shader.rs): what one dispatch of a chunk does,
// mirrored by src/sim/records.rs's Segment; every closed-loop kernel reads it.
struct Segment {
    step0: u32,       // first step of this dispatch
    steps: u32,       // steps in this dispatch
    first: u32,       // 1: start from x(0)
    last: u32,        // 1: write the fitness
    gain_count: u32,  // gain sets in this chunk
    table_step0: u32, // the step at which `table` and `tau_nom_table` start
    groups_per_plant: u32, // workgroups per plant: ceil(gain_count / (GROUPS·LANES·WORKGROUP_SIZE))
    table_len: u32,   // steps + 1 that `tau_nom_table` holds per plant
}
