// One invocation = whole closed loops of one, or four, gain sets: the RISE law (eqs. 5-8), the
// arm's dynamics (eq. 1), classic RK4, and the MRSE (eq. 10) accumulated in registers.
//
// The twin of src/sim/ and src/model/*.rs: the same functions in the same order with the
// same names, and the same RK4 on x = [q, q̇, ν] with the same stage points. One difference,
// so that f32 is accurate: every large quantity is carried as its deviation from the reference
// trajectory, which is the same for every particle and is computed once, in f64, on the host
// (`table`):
//   e1 = q_d − q and ė1 = q̇_d − q̇ instead of q and q̇;
//   μ = ν − (ks+1) e2(0) − τ_nom(t) instead of ν, with τ_nom the reference's inverse dynamics
//   M(q_d)q̈_d + C(q_d,q̇_d)q̇_d + G(q_d) + τ_d (what ν learns: ≈ 20 N·m);
//   M and G as changes from their values on the reference, by angle-difference identities
//   (C(q,q̇)q̇, small beside G and τ, as the difference of the two products);
//   sin/cos of q from those of q_d and of e1/2.
// An RK4 stage x + c·h·k of q-RK4 becomes, for e1,
//   e1 + c·h·ė1(k) + D,   D = [q_d(t + c·h) − q_d(t)] − c·h·q̇_d(t_k),
// where t_k is the time of the stage that gave k and D, the reference's own stage defect, is
// computed on the host; the same for ė1 (with q̇_d, q̈_d) and μ (with τ_nom). In exact
// arithmetic this is RK4 on [q, q̇, ν]; in f32 it rounds small numbers instead of q ≈ 1 and
// ν ≈ τ_nom ≈ 20. The stored deviations are accumulated with Kahan compensation.
//
// Assembled from named modules by src/eval/gpu/shader.rs (#import, #ifdef): `prelude` (F64:
// prelude_f64.wgsl, else prelude_f32.wgsl) and `lanes` (LANES4: lanes2.wgsl, else lanes1.wgsl)
// define `real`, the constants ZERO, HALF, ONE, TWO, SIX, sin_cos(x), and `lane`, `lane_bool`,
// LANES, GROUPS, gather() and lane_get(); the modules below are the kernel in the order it reads.
//
// A chunk evaluates `segment.gain_count` gain sets on each of M plants (an uncertainty set;
// M = 1 for the nominal arm). Every workgroup serves one plant, so what depends on the plant
// (its d1..d6 and G coefficients, its initial error, its τ_nom) is the same across the
// workgroup. Closed loop (plant m, gain set g) is entry m·gain_count + g of `state` and
// `fitness`.
//
// Long horizons are split over several dispatches: each runs `segment.steps` RK4 steps from
// step `segment.step0` and keeps the state in `state` between dispatches.
//
// Lanes: every per-loop quantity is a `lane`, a joint vector of them a J3; reference data, the
// same for every loop, stay vec3<real>. lanes1.wgsl (GPUs): a lane is one real, one loop per
// invocation. lanes2.wgsl (CPU adapters such as lavapipe, which run invocations as the SIMD
// lanes of a CPU core): a lane is a vec2<real>, two loops whose arithmetic interleaves
// operation by operation, and an invocation steps two such groups, four loops. Each loop gets
// exactly the arithmetic of the one-loop kernel, so both give the same bits.

#import prelude
#import lanes
#import records
#import reference
#import j3
#import planar3r
#import deviation
#import rise
#import rk4
#import state
#import dispatch

@compute @workgroup_size(WORKGROUP_SIZE)
fn closed_loop(@builtin(workgroup_id) wid: vec3<u32>,
               @builtin(local_invocation_index) lid: u32) {
    let per_invocation = GROUPS * LANES;
    let m = wid.x / segment.groups_per_plant;
    let first = (wid.x % segment.groups_per_plant) * per_invocation * WORKGROUP_SIZE;
    let len = min(per_invocation * WORKGROUP_SIZE, segment.gain_count - first);
    let s = (len + per_invocation - 1u) / per_invocation;
    if (lid >= s) {
        return;
    }
    enter_plant(m);
    let end = first + len - 1u;
    let g0 = first + lid;
    let base = m * segment.gain_count;
    // Group 0, and group 1 where the lane file has two (GROUPS is a constant: a one-group
    // shader compiles without it).
    let la = lanes_of(g0, s, end, base, 0u);
    let lb = lanes_of(g0, s, end, base, 1u);
    let ga = lane_gains(la);
    var a = load_loop(la, ga);
    let law_a = rise_law(ga, a);
    var gb = ga;
    var b = a;
    if (GROUPS > 1u) {
        gb = lane_gains(lb);
        b = load_loop(lb, gb);
    }
    let law_b = rise_law(gb, b);
    let n0 = segment.step0 - segment.table_step0;
    // The reference at the step's first node: loaded once, then handed on from step to step.
    var node = node_at(n0);
    for (var k = 0u; k < segment.steps; k++) {
        if (!any(a.alive > lane(HALF)) && (GROUPS == 1u || !any(b.alive > lane(HALF)))) {
            break;
        }
        // A dead run stays dead (advance keeps alive = 0); its other fields are not used again.
        let r = step_reference(n0 + k, node);
        node = r.node1;
        a = advance(law_a, a, r);
        if (GROUPS > 1u) {
            b = advance(law_b, b, r);
        }
    }
    store_loop(la, a);
    if (GROUPS > 1u) {
        store_loop(lb, b);
    }
}
