// One invocation = whole closed loops of one, or four, gain sets: the RISE law (eqs. 5-8), the
// arm's dynamics (eq. 1), classic RK4, and the MRSE (eq. 10) accumulated in registers.
//
// The twin of src/sim.rs and src/model/*.rs: the same functions in the same order with the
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
// A precision prelude (prelude_f32.wgsl or prelude_f64.wgsl) and a lane file (lanes1.wgsl or
// lanes2.wgsl) are prepended: they define `real`, the constants ZERO, HALF, ONE, TWO, SIX,
// sin_cos(x), and `lane`, `lane_bool`, LANES, GROUPS, gather() and lane_get().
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

// sin and cos of q_d at one stage time.
struct RefTrig { s: vec3<real>, c: vec3<real> }

// The reference at one node t_n, where one RK4 step ends and the next begins.
struct Node { qd_dot: vec3<real>, qd_ddot: vec3<real>, trig: RefTrig }

// Four vec3 from three vec4 (a, b, c in xyz, d in the w's).
struct Vec3x4 { a: vec3<real>, b: vec3<real>, c: vec3<real>, d: vec3<real> }

fn vec3x4(i: u32) -> Vec3x4 {
    let x = table[i];
    let y = table[i + 1u];
    let z = table[i + 2u];
    return Vec3x4(x.xyz, y.xyz, z.xyz, vec3<real>(x.w, y.w, z.w));
}

// Record n's node t_n: (sin q_d, cos q_d, q̈_d | q̇_d).
fn node_at(n: u32) -> Node {
    let v = vec3x4(RECORD * n);
    return Node(v.d, v.c, RefTrig(v.a, v.b));
}

// The reference over one RK4 step, t_n to t_n+1 = t_n + h (record n, and record n + 1 for t_n+1).
struct StepReference {
    qd_dot0: vec3<real>,   // q̇_d at t_n, t_n + h/2, t_n+1
    qd_doth: vec3<real>,
    qd_dot1: vec3<real>,
    qd_ddot0: vec3<real>,  // q̈_d at the same times
    qd_ddoth: vec3<real>,
    qd_ddot1: vec3<real>,
    trig0: RefTrig,
    trigh: RefTrig,
    trig1: RefTrig,
    dtau_nom_h: vec3<real>, // τ_nom(t_n + h/2) − τ_nom(t_n), τ_nom the inverse dynamics on q_d
    dtau_nom_1: vec3<real>, // τ_nom(t_n+1) − τ_nom(t_n)
    // Stage defects of q_d (for e1) and of q̇_d (for ė1) for stages 2, 3, 4 and the update.
    de2: vec3<real>, de3: vec3<real>, de4: vec3<real>, de5: vec3<real>,
    dd2: vec3<real>, dd3: vec3<real>, dd4: vec3<real>, dd5: vec3<real>,
    qd1: vec3<real>,       // q_d(t_n+1) and τ_nom(t_n+1), for the divergence test
    tau_nom1: vec3<real>,
    node1: Node,           // t_n+1, the next step's node0
}

// Step n, given its first node (the previous step's node1, or node_at(n) for the first step
// of a dispatch): record n's half-step values, defects and q_d(t_n+1), and record n + 1's node.
// The defects of stages 3 and 4 follow from those of stage 2 and of the update:
//   D3 = D2 + (h/2)(q̇_d(t_n) − q̇_d(t_n + h/2)),  D4 = D5 + h (S − q̇_d(t_n + h/2)),
// S = (q̇_d(t_n) + 4 q̇_d(t_n + h/2) + q̇_d(t_n+1)) / 6, and the same for q̇_d with q̈_d. Their
// rounding only moves the points where stages 3 and 4 are evaluated (by ~1e-11 in f32), not
// what the update adds up.
fn step_reference(n: u32, node0: Node) -> StepReference {
    let b = RECORD * n;
    let half = vec3x4(b + 3u);
    let d = vec3x4(b + 6u);   // D2 and D5 of q_d (a, b), of q̇_d (c, d)
    let q = table[b + 9u];
    let qd1 = q.xyz;
    let node1 = node_at(n + 1u);
    let h = params.dt_bound_inv_n.x;
    let hh = HALF * h;
    let de3 = d.a + hh * (node0.qd_dot - half.d);
    let de4 = d.b + h * ((node0.qd_dot + 4.0 * half.d + node1.qd_dot) / SIX - half.d);
    let dd3 = d.c + hh * (node0.qd_ddot - half.c);
    let dd4 = d.d + h * ((node0.qd_ddot + 4.0 * half.c + node1.qd_ddot) / SIX - half.c);
    let p = tau_nom_base + TAU_NOM_RECORD * n;
    let t0 = tau_nom_table[p];
    let t1 = tau_nom_table[p + 1u];
    let t2 = tau_nom_table[p + 2u].x;
    return StepReference(
        node0.qd_dot, half.d, node1.qd_dot,
        node0.qd_ddot, half.c, node1.qd_ddot,
        node0.trig, RefTrig(half.a, half.b), node1.trig,
        t0.xyz, t1.xyz,
        d.a, de3, de4, d.b, d.c, dd3, dd4, d.d,
        qd1, vec3<real>(t0.w, t1.w, t2),
        node1,
    );
}

// A joint-space vector, one `lane` per joint: joint j of each of the invocation's loops.
struct J3 { x: lane, y: lane, z: lane }

// The same vector in every lane.
fn j3(v: vec3<real>) -> J3 {
    return J3(lane(v.x), lane(v.y), lane(v.z));
}
fn add(a: J3, b: J3) -> J3 {
    return J3(a.x + b.x, a.y + b.y, a.z + b.z);
}
fn sub(a: J3, b: J3) -> J3 {
    return J3(a.x - b.x, a.y - b.y, a.z - b.z);
}
// A reference vector minus a lane vector, and plus one.
fn ref_sub(a: vec3<real>, b: J3) -> J3 {
    return J3(a.x - b.x, a.y - b.y, a.z - b.z);
}
fn ref_add(a: vec3<real>, b: J3) -> J3 {
    return J3(a.x + b.x, a.y + b.y, a.z + b.z);
}
fn sub_ref(a: J3, b: vec3<real>) -> J3 {
    return J3(a.x - b.x, a.y - b.y, a.z - b.z);
}
// c·a, with c the same for every joint.
fn scale(c: lane, a: J3) -> J3 {
    return J3(c * a.x, c * a.y, c * a.z);
}

// ---- model/robot.rs ---------------------------------------------------------------------

// The sines and cosines M and C need (the rest of robot.rs's Trig serves G, here ΔG).
struct Trig { s2: lane, c2: lane, s3: lane, c3: lane, s23: lane, c23: lane }

struct Inertia { m11: lane, m12: lane, m13: lane, m22: lane, m23: lane, m33: lane }

fn inertia(t: Trig) -> Inertia {
    let d1 = plant.d1234.x; let d2 = plant.d1234.y; let d3 = plant.d1234.z;
    let d4 = plant.d1234.w; let d5 = plant.d56_gc12.x; let d6 = plant.d56_gc12.y;
    return Inertia(
        TWO * (d1 + d2 + d3) + TWO * d4 * t.c2 + TWO * d5 * t.c23 + TWO * d6 * t.c3,
        TWO * (d2 + d3) + d4 * t.c2 + d5 * t.c23 + TWO * d6 * t.c3,
        TWO * d3 + d5 * t.c23 + d6 * t.c3,
        TWO * (d2 + d3) + TWO * d6 * t.c3,
        TWO * d3 + d6 * t.c3,
        lane(TWO * d3),
    );
}

// C(q, q̇) q̇: coriolis_times_qdot of robot.rs, the same vector with its products grouped
// (25 operations against the 54 of C's entries as printed times q̇). With A = d4 s2,
// B = d5 s23, D = d6 s3, w12 = q̇1 + q̇2, w123 = w12 + q̇3:
//   h1 = −A q̇2 (q̇1 + w12) − B (q̇2 + q̇3)(q̇1 + w123) − D q̇3 (w12 + w123),
//   h2 = (A + B) q̇1² − D q̇3 (w12 + w123),
//   h3 = B q̇1² + D w12².
// (`shader_groupings_match_printed` in robot.rs checks the grouping.)
fn coriolis_times_qdot(t: Trig, w: J3) -> J3 {
    let d4 = plant.d1234.w; let d5 = plant.d56_gc12.x; let d6 = plant.d56_gc12.y;
    let a = d4 * t.s2;
    let b = d5 * t.s23;
    let d = d6 * t.s3;
    let w12 = w.x + w.y;
    let w123 = w12 + w.z;
    let p = d * (w.z * (w12 + w123));
    let w11 = w.x * w.x;
    return J3(
        -(a * (w.y * (w.x + w12)) + b * ((w.y + w.z) * (w.x + w123)) + p),
        (a + b) * w11 - p,
        b * w11 + d * (w12 * w12),
    );
}

fn solve_inertia(m: Inertia, b: J3) -> J3 {
    let a11 = m.m22 * m.m33 - m.m23 * m.m23;
    let a12 = m.m13 * m.m23 - m.m12 * m.m33;
    let a13 = m.m12 * m.m23 - m.m13 * m.m22;
    let a22 = m.m11 * m.m33 - m.m13 * m.m13;
    let a23 = m.m12 * m.m13 - m.m11 * m.m23;
    let a33 = m.m11 * m.m22 - m.m12 * m.m12;
    let inv_det = ONE / (m.m11 * a11 + m.m12 * a12 + m.m13 * a13);
    return J3(
        (a11 * b.x + a12 * b.y + a13 * b.z) * inv_det,
        (a12 * b.x + a22 * b.y + a23 * b.z) * inv_det,
        (a13 * b.x + a23 * b.y + a33 * b.z) * inv_det,
    );
}

// ---- the dynamics as deviations from the reference ---------------------------------------

// sin E and vers E = 1 − cos E, accurate relative to E however small.
struct SinVers { s: lane, v: lane }

fn sin_vers(e: lane) -> SinVers {
    let h = sin_cos(HALF * e);
    return SinVers(TWO * h.s * h.c, TWO * h.s * h.s);
}

// Of a sum of angles.
fn sin_vers_sum(a: SinVers, b: SinVers) -> SinVers {
    return SinVers(a.s + b.s - a.s * b.v - a.v * b.s, a.v + b.v - a.v * b.v + a.s * b.s);
}

// sin(A − E) − sin A and cos(A − E) − cos A: small when E is.
fn sin_drop(sa: real, ca: real, e: SinVers) -> lane {
    return -sa * e.v - ca * e.s;
}
fn cos_drop(sa: real, ca: real, e: SinVers) -> lane {
    return sa * e.s - ca * e.v;
}

// Sine and cosine of q_d's joint 2, 3 and 2+3 angles, and of 1, 1+2, 1+2+3 (for G).
struct RefAngles {
    s2: real, c2: real, s3: real, c3: real, s23: real, c23: real,
    s1: real, c1: real, s12: real, c12: real, s123: real, c123: real,
}

fn ref_angles(r: RefTrig) -> RefAngles {
    let s12 = r.s.x * r.c.y + r.c.x * r.s.y;
    let c12 = r.c.x * r.c.y - r.s.x * r.s.y;
    return RefAngles(
        r.s.y, r.c.y, r.s.z, r.c.z,
        r.s.y * r.c.z + r.c.y * r.s.z, r.c.y * r.c.z - r.s.y * r.s.z,
        r.s.x, r.c.x, s12, c12, s12 * r.c.z + c12 * r.s.z, c12 * r.c.z - s12 * r.s.z,
    );
}

// At q = q_d − e1: the trig of q, its deviation from the reference's, and G(q) − G(q_d).
struct Kinematics { t: Trig, td: Trig, dt: Trig, dg: J3 }

fn kinematics(r: RefTrig, e1: J3) -> Kinematics {
    let a = ref_angles(r);
    let e_1 = sin_vers(e1.x);
    let e_2 = sin_vers(e1.y);
    let e_3 = sin_vers(e1.z);
    let e_23 = sin_vers_sum(e_2, e_3);
    let e_12 = sin_vers_sum(e_1, e_2);
    let e_123 = sin_vers_sum(e_12, e_3);
    let td = Trig(lane(a.s2), lane(a.c2), lane(a.s3), lane(a.c3), lane(a.s23), lane(a.c23));
    let dt = Trig(
        sin_drop(a.s2, a.c2, e_2), cos_drop(a.s2, a.c2, e_2),
        sin_drop(a.s3, a.c3, e_3), cos_drop(a.s3, a.c3, e_3),
        sin_drop(a.s23, a.c23, e_23), cos_drop(a.s23, a.c23, e_23),
    );
    let t = Trig(a.s2 + dt.s2, a.c2 + dt.c2, a.s3 + dt.s3, a.c3 + dt.c3, a.s23 + dt.s23, a.c23 + dt.c23);
    // G is gc-weighted cosines of q1, q1 + q2, q1 + q2 + q3 (robot.rs's gravity).
    let dc1 = cos_drop(a.s1, a.c1, e_1);
    let dc12 = cos_drop(a.s12, a.c12, e_12);
    let dc123 = cos_drop(a.s123, a.c123, e_123);
    let gc1 = plant.d56_gc12.z; let gc2 = plant.d56_gc12.w; let gc3 = plant.gc3_tau0.x;
    let dg = J3(
        gc1 * dc1 + gc2 * dc12 + gc3 * dc123,
        gc2 * dc12 + gc3 * dc123,
        gc3 * dc123,
    );
    return Kinematics(t, td, dt, dg);
}

// [M(q) − M(q_d)] v: M is affine in c2, c3, c23, so this is Δc2·u2 + Δc23·u23 + Δc3·u3 with
// u2 = d4 (2v1 + v2, v1, 0), u23 = d5 (2v1 + v2 + v3, v1, v1), u3 = d6 (w, w, v1 + v2),
// w = 2v1 + 2v2 + v3: vectors of the reference alone (v = q̈_d), the same for every loop
// (`shader_groupings_match_printed` in robot.rs checks the grouping).
fn inertia_change_times(dt: Trig, v: vec3<real>) -> J3 {
    let d4 = plant.d1234.w; let d5 = plant.d56_gc12.x; let d6 = plant.d56_gc12.y;
    let s = TWO * v.x + v.y;   // 2v1 + v2
    let w = s + v.y + v.z;
    let u2x = d4 * s; let u2y = d4 * v.x;
    let u23x = d5 * (s + v.z); let u23y = d5 * v.x;
    let u3x = d6 * w; let u3z = d6 * (v.x + v.y);
    return J3(
        dt.c2 * u2x + dt.c23 * u23x + dt.c3 * u3x,
        dt.c2 * u2y + dt.c23 * u23y + dt.c3 * u3x,
        dt.c23 * u23y + dt.c3 * u3z,
    );
}

// ë1 = q̈_d − q̈ from eq. (1): M(q) ë1 = M(q) q̈_d + C(q,q̇)q̇ + G(q) + τ_d − τ, every term taken
// as a change from the reference's inverse dynamics τ_nom = M(q_d)q̈_d + C(q_d,q̇_d)q̇_d +
// G(q_d) + τ_d:
//   M(q) ë1 = [M(q) − M(q_d)] q̈_d + [C(q,q̇)q̇ − C(q_d,q̇_d)q̇_d] + [G(q) − G(q_d)] − (τ − τ_nom),
// The Coriolis change is the difference of the two products themselves: they are small
// (d4..d6 times squared velocities) against G and τ, whose changes have to be formed from
// small numbers to keep f32's rounding at the size of the tracking error.
fn error_dynamics(k: Kinematics, qdot: J3, qd_dot: vec3<real>, qd_ddot: vec3<real>,
                  tau_minus_nom: J3) -> J3 {
    let dcq = sub(coriolis_times_qdot(k.t, qdot), coriolis_times_qdot(k.td, j3(qd_dot)));
    let b = sub(add(add(inertia_change_times(k.dt, qd_ddot), dcq), k.dg), tau_minus_nom);
    return solve_inertia(inertia(k.t), b);
}

// ---- model/rise.rs ----------------------------------------------------------------------

struct RiseLaw { ks1: lane, alpha1: lane, alpha2: lane, beta1: lane, e2_0: J3 }

// b·sgn(x) (sgn 0 = 0, NaN too), by selects.
fn times_sgn(b: lane, x: lane) -> lane {
    return select(select(lane(ZERO), b, x > lane(ZERO)), -b, x < lane(ZERO));
}

// τ − τ_nom = (ks+1) e2 + μ   (eq. 8 with ν = μ + (ks+1) e2(0) + τ_nom).
fn torque(law: RiseLaw, e2: J3, mu: J3) -> J3 {
    return add(scale(law.ks1, e2), mu);
}

fn nu_dot(law: RiseLaw, e2: J3) -> J3 {
    let ka = law.ks1 * law.alpha2;
    return J3(ka * e2.x + times_sgn(law.beta1, e2.x), ka * e2.y + times_sgn(law.beta1, e2.y),
              ka * e2.z + times_sgn(law.beta1, e2.z));
}

// ---- sim.rs -----------------------------------------------------------------------------

// x = [q, q̇, ν] at an RK4 stage, as (e1, ė1, μ) plus q̇ itself.
struct Stage { qdot: J3, e1: J3, e1_dot: J3, mu: J3 }
// ẋ = [q̇, q̈, ν̇], carried as (ė1, ë1, ν̇): q̇ = q̇_d − ė1, q̈ = q̈_d − ë1.
struct Rate { e1_dot: J3, e1_ddot: J3, nu: J3 }

fn closed_loop_rhs(law: RiseLaw, r: RefTrig, qd_dot: vec3<real>, qd_ddot: vec3<real>, x: Stage) -> Rate {
    let e2 = add(x.e1_dot, scale(law.alpha1, x.e1));
    let tau = torque(law, e2, x.mu);
    let e1_ddot = error_dynamics(kinematics(r, x.e1), x.qdot, qd_dot, qd_ddot, tau);
    return Rate(x.e1_dot, e1_ddot, nu_dot(law, e2));
}

// Change of the stored deviations over c·h at rate k, with the reference's stage defects.
struct Increment { e1: J3, e1_dot: J3, mu: J3 }

fn increment(ch: real, k: Rate, de: vec3<real>, dd: vec3<real>, dtau_nom: vec3<real>) -> Increment {
    return Increment(ref_add(de, scale(lane(ch), k.e1_dot)), ref_add(dd, scale(lane(ch), k.e1_ddot)),
                     sub_ref(scale(lane(ch), k.nu), dtau_nom));
}

// The stage x + d, at a time where the reference velocity is qd_dot.
fn stage(x: Stage, d: Increment, qd_dot: vec3<real>) -> Stage {
    let e1_dot = add(x.e1_dot, d.e1_dot);
    return Stage(ref_sub(qd_dot, e1_dot), add(x.e1, d.e1), e1_dot, add(x.mu, d.mu));
}

// k1 + 2·k2 + 2·k3 + k4 of one component.
fn rk4_sum(k1: lane, k2: lane, k3: lane, k4: lane) -> lane {
    return k1 + TWO * k2 + TWO * k3 + k4;
}
fn rk4_sum3(k1: J3, k2: J3, k3: J3, k4: J3) -> J3 {
    return J3(rk4_sum(k1.x, k2.x, k3.x, k4.x), rk4_sum(k1.y, k2.y, k3.y, k4.y),
              rk4_sum(k1.z, k2.z, k3.z, k4.z));
}

fn rk4_step(law: RiseLaw, r: StepReference, x: Stage, h: real, sixth: vec2<real>) -> Increment {
    let hh = HALF * h;
    let k1 = closed_loop_rhs(law, r.trig0, r.qd_dot0, r.qd_ddot0, x);
    let x2 = stage(x, increment(hh, k1, r.de2, r.dd2, r.dtau_nom_h), r.qd_doth);
    let k2 = closed_loop_rhs(law, r.trigh, r.qd_doth, r.qd_ddoth, x2);
    let x3 = stage(x, increment(hh, k2, r.de3, r.dd3, r.dtau_nom_h), r.qd_doth);
    let k3 = closed_loop_rhs(law, r.trigh, r.qd_doth, r.qd_ddoth, x3);
    let x4 = stage(x, increment(h, k3, r.de4, r.dd4, r.dtau_nom_1), r.qd_dot1);
    let k4 = closed_loop_rhs(law, r.trig1, r.qd_dot1, r.qd_ddot1, x4);
    let k = Rate(
        rk4_sum3(k1.e1_dot, k2.e1_dot, k3.e1_dot, k4.e1_dot),
        rk4_sum3(k1.e1_ddot, k2.e1_ddot, k3.e1_ddot, k4.e1_ddot),
        rk4_sum3(k1.nu, k2.nu, k3.nu, k4.nu),
    );
    // x + (h/6)(k1 + 2·k2 + 2·k3 + k4) as in sim.rs, h/6 rounded once on the host (hi). For μ
    // its rounding error (lo) is added back: ν̇ is of the size of τ's rate, and one rounding
    // of h/6, the same at every step, would add up in μ over the run.
    let d = increment(sixth.x, k, r.de5, r.dd5, r.dtau_nom_1);
    return Increment(d.e1, d.e1_dot, add(d.mu, scale(lane(sixth.y), k.nu)));
}

// Compensated (Kahan) accumulation: x += d, carrying the rounding error in c.
struct Acc { x: J3, c: J3 }

fn accumulate(s: Acc, d: J3) -> Acc {
    let y = sub(d, s.c);
    let t = add(s.x, y);
    return Acc(t, sub(sub(t, s.x), y));
}

// |x| ≤ b in every joint (NaN fails every comparison).
fn within(x: J3, b: lane) -> lane_bool {
    return (abs(x.x) <= b) & (abs(x.y) <= b) & (abs(x.z) <= b);
}

// The divergence test of sim.rs, on q, q̇ and ν.
fn within_bound(q: J3, qdot: J3, nu: J3, bound: real) -> lane_bool {
    let b = lane(bound);
    return within(q, b) & within(qdot, b) & within(nu, b);
}

// The invocation's closed loops between steps: e1, ė1, μ with their Kahan compensations, the
// MRSE sum and its compensation, whether the run is alive (1) or has left the bound (0), and
// e2(0). Kept in `state` between dispatches.
struct Loop { e1: Acc, e1_dot: Acc, mu: Acc, sum: lane, comp: lane, alive: lane, e2_0: J3 }

// The gain sets of the invocation's lanes: ks, β1, α2 and α1 (the controller's unless tuned).
struct GainLanes { ks: lane, beta1: lane, alpha2: lane, alpha1: lane }

// Which closed loops the invocation's lanes step: gain set g[j] of plant m is closed loop
// m·gain_count + g[j]; the lanes past the chunk's end repeat its last gain set (valid = false).
struct Lanes { g: array<u32, 4>, valid: array<bool, 4>, base: u32 }

fn lane_gains(l: Lanes) -> GainLanes {
    let a = gains[l.g[0]];
    let b = gains[l.g[1]];
    let c = gains[l.g[2]];
    let d = gains[l.g[3]];
    return GainLanes(gather(a.x, b.x, c.x, d.x), gather(a.y, b.y, c.y, d.y),
                     gather(a.z, b.z, c.z, d.z), gather(a.w, b.w, c.w, d.w));
}

// Field f (0..7) of the lanes' stored state, as (x, y, z) and w.
struct StateField { v: J3, w: lane }

fn load_field(l: Lanes, f: u32) -> StateField {
    let a = state[8u * (l.base + l.g[0]) + f];
    let b = state[8u * (l.base + l.g[1]) + f];
    let c = state[8u * (l.base + l.g[2]) + f];
    let d = state[8u * (l.base + l.g[3]) + f];
    return StateField(J3(gather(a.x, b.x, c.x, d.x), gather(a.y, b.y, c.y, d.y),
                         gather(a.z, b.z, c.z, d.z)), gather(a.w, b.w, c.w, d.w));
}

fn store_field(l: Lanes, f: u32, v: J3, w: lane) {
    for (var j = 0u; j < LANES; j++) {
        if (l.valid[j]) {
            state[8u * (l.base + l.g[j]) + f] =
                vec4<real>(lane_get(v.x, j), lane_get(v.y, j), lane_get(v.z, j), lane_get(w, j));
        }
    }
}

// The lanes' closed loops at the start of this dispatch.
fn load_loop(l: Lanes, g: GainLanes) -> Loop {
    if (segment.first == 1u) {
        let zero = j3(vec3<real>(ZERO));
        let e1 = Acc(j3(plant.e1_0.xyz), zero);
        let e1_dot = Acc(j3(plant.e1_dot_0.xyz), zero);
        let e2_0 = add(e1_dot.x, scale(g.alpha1, e1.x));
        // ν(0) = 0.
        let mu = Acc(sub_ref(scale(-(g.ks + ONE), e2_0), plant.gc3_tau0.yzw), zero);
        return Loop(e1, e1_dot, mu, lane(ZERO), lane(ZERO), lane(ONE), e2_0);
    }
    let s0 = load_field(l, 0u);
    let s1 = load_field(l, 1u);
    let s2 = load_field(l, 2u);
    return Loop(
        Acc(s0.v, load_field(l, 4u).v), Acc(s1.v, load_field(l, 5u).v),
        Acc(s2.v, load_field(l, 6u).v), s0.w, s1.w, s2.w, load_field(l, 3u).v,
    );
}

// The lanes' fitness after the last dispatch, their state after any other.
fn store_loop(l: Lanes, s: Loop) {
    if (segment.last == 1u) {
        let f = select(lane(-ONE), s.sum * params.dt_bound_inv_n.z, s.alive > lane(HALF));
        for (var j = 0u; j < LANES; j++) {
            if (l.valid[j]) {
                fitness[l.base + l.g[j]] = lane_get(f, j);
            }
        }
        return;
    }
    let zero = lane(ZERO);
    store_field(l, 0u, s.e1.x, s.sum);
    store_field(l, 1u, s.e1_dot.x, s.comp);
    store_field(l, 2u, s.mu.x, s.alive);
    store_field(l, 3u, s.e2_0, zero);
    store_field(l, 4u, s.e1.c, zero);
    store_field(l, 5u, s.e1_dot.c, zero);
    store_field(l, 6u, s.mu.c, zero);
}

fn rise_law(g: GainLanes, s: Loop) -> RiseLaw {
    return RiseLaw(g.ks + ONE, g.alpha1, g.alpha2, g.beta1, s.e2_0);
}

// ‖v‖.
fn norm(v: J3) -> lane {
    return sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
}

// One RK4 step of sim.rs, the divergence test, and the step's MRSE term. A run that leaves
// the bound comes back with alive = 0 (its other fields are then of no use).
fn advance(law: RiseLaw, s: Loop, r: StepReference) -> Loop {
    let h = params.dt_bound_inv_n.x;
    let x = Stage(ref_sub(r.qd_dot0, s.e1_dot.x), s.e1.x, s.e1_dot.x, s.mu.x);
    let d = rk4_step(law, r, x, h, params.sixth.xy);
    let e1 = accumulate(s.e1, d.e1);
    let e1_dot = accumulate(s.e1_dot, d.e1_dot);
    let mu = accumulate(s.mu, d.mu);
    let ok = within_bound(ref_sub(r.qd1, e1.x), ref_sub(r.qd_dot1, e1_dot.x),
                          ref_add(r.tau_nom1, add(mu.x, scale(law.ks1, law.e2_0))),
                          params.dt_bound_inv_n.y);
    // ‖e1(t_i)‖, summed with Kahan compensation.
    let y = norm(e1.x) - s.comp;
    let t = s.sum + y;
    return Loop(e1, e1_dot, mu, t, (t - s.sum) - y, select(lane(ZERO), s.alive, ok), s.e2_0);
}

// This invocation's plant m (every workgroup serves one).
fn enter_plant(m: u32) {
    plant = plants[m];
    tau_nom_base = m * segment.table_len * TAU_NOM_RECORD;
}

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
