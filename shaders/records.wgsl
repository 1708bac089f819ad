// Module `records` (assembled by src/eval/gpu/shader.rs). The records and bindings every
// closed-loop kernel reads: Params, PlantParams (one plant of the ensemble: robot.rs's Plant
// and the scenario's initial state) and Segment, generated from the Pod types of
// src/sim/records.rs with the constants RECORD and TAU_NOM_RECORD; the tables, state and
// fitness.

#import paper_records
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

// This invocation's plant, and where its records start in `tau_nom_table`.
var<private> plant: PlantParams;
var<private> tau_nom_base: u32;
