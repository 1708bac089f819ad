// Module `records` (assembled by src/eval/gpu/shader.rs). The records and bindings every
// closed-loop kernel reads: Params, PlantParams and Segment (mirrored field for field by the
// Pod types of src/sim/records.rs), the tables, state and fitness.

struct Params {
    dt_bound_inv_n: vec4<real>, // dt, divergence bound, 1/N, unused
    sixth: vec4<real>,          // dt/6 rounded to `real` (hi), dt/6 − hi (lo), unused, unused
}

// One plant of the ensemble (robot.rs's Plant and the scenario's initial state).
struct PlantParams {
    d1234: vec4<real>,    // d1..d4 (eq. 3)
    d56_gc12: vec4<real>, // d5, d6, gc1, gc2 (G(q) coefficients)
    gc3_tau0: vec4<real>, // gc3, τ_nom(0)
    e1_0: vec4<real>,     // e1(0) = q_d(0) − q(0)
    e1_dot_0: vec4<real>, // ė1(0)
}

#import segment

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<uniform> segment: Segment;
// (ks, beta1, alpha2, alpha1) per gain set: alpha1 is the controller's unless it is tuned.
@group(0) @binding(2) var<storage, read> gains: array<vec4<real>>;
// Per step n (from segment.table_step0), RECORD vec4, the same for every particle and plant,
// written by `fill_table` in src/eval/gpu/tables.rs: the reference at t_n (q̇_d, q̈_d, sin q_d, cos q_d)
// and at t_n + h/2, the stage defects of q_d and q̇_d, and q_d(t_n+1); see `step_reference`.
// Four vec3 are packed into three vec4 (`vec3x4`): on lavapipe every load from a storage buffer
// is a loop over the SIMD lanes, so what counts is the number of loads.
@group(0) @binding(3) var<storage, read> table: array<vec4<real>>;
// Per closed loop, eight vec4: (e1, sum), (ė1, sum compensation), (μ, alive), (e2(0), _),
// and the Kahan compensations of e1, ė1 and μ.
@group(0) @binding(4) var<storage, read_write> state: array<vec4<real>>;
// MRSE per closed loop; −1 marks a diverged run (+∞ on the host).
@group(0) @binding(5) var<storage, read_write> fitness: array<real>;
@group(0) @binding(6) var<storage, read> plants: array<PlantParams>;
// Per plant and step n, TAU_NOM_RECORD vec4: τ_nom(t_n + h/2) − τ_nom(t_n) and
// τ_nom(t_n+1) − τ_nom(t_n) with τ_nom(t_n+1) in their w and in the third's x, τ_nom being the
// plant's inverse dynamics on the reference (τ_nom(0) is in PlantParams).
@group(0) @binding(7) var<storage, read> tau_nom_table: array<vec4<real>>;

const RECORD: u32 = 10u;
const TAU_NOM_RECORD: u32 = 3u;

// This invocation's plant, and where its records start in `tau_nom_table`.
var<private> plant: PlantParams;
var<private> tau_nom_base: u32;
