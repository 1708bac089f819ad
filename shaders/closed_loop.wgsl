// One invocation = one gain set's whole closed loop: the RISE law (eqs. 5-8), the arm's
// dynamics (eq. 1), classic RK4, and the MRSE (eq. 10) accumulated in registers.
//
// The twin of src/sim.rs and src/model/*.rs: the same functions in the same order with the
// same names, and the same RK4 on x = [q, q̇, ν] with the same stage points. One difference,
// so that f32 is accurate: every large quantity is carried as its deviation from the reference
// trajectory, which is the same for every particle and is computed once, in f64, on the host
// (`table`):
//   e1 = q_d − q and ė1 = q̇_d − q̇ instead of q and q̇;
//   μ = ν − (ks+1) e2(0) − τ_nom(t) instead of ν, with τ_nom the reference's inverse dynamics
//   M(q_d)q̈_d + C(q_d,q̇_d)q̇_d + G(q_d) + τ_d (what ν learns: ≈ 20 N·m);
//   M, C and G as changes from their values on the reference, by angle-difference identities;
//   sin/cos of q from those of q_d and of e1/2.
// An RK4 stage x + c·h·k of q-RK4 becomes, for e1,
//   e1 + c·h·ė1(k) + D,   D = [q_d(t + c·h) − q_d(t)] − c·h·q̇_d(t_k),
// where t_k is the time of the stage that gave k and D, the reference's own stage defect, is
// computed on the host; the same for ė1 (with q̇_d, q̈_d) and μ (with τ_nom). In exact
// arithmetic this is RK4 on [q, q̇, ν]; in f32 it rounds small numbers instead of q ≈ 1 and
// ν ≈ τ_nom ≈ 20. The stored deviations are accumulated with Kahan compensation.
//
// A precision prelude (prelude_f32.wgsl or prelude_f64.wgsl) is prepended: it defines `real`,
// the constants ZERO, HALF, ONE, TWO, SIX and sin_cos(x).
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
// Two entry points: `closed_loop`, one closed loop per invocation (GPUs), and
// `closed_loop_x4`, four side by side (CPU adapters such as lavapipe); both step each loop
// with `advance`, so they give the same bits.

struct Params {
    dt_bound_inv_n: vec4<real>, // dt, divergence bound, 1/N, unused
}

// One plant of the ensemble (robot.rs's Plant and the scenario's initial state).
struct PlantParams {
    d1234: vec4<real>,    // d1..d4 (eq. 3)
    d56_gc12: vec4<real>, // d5, d6, gc1, gc2 (G(q) coefficients)
    gc3: vec4<real>,      // gc3, unused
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
    groups_per_plant: u32, // workgroups per plant: ceil(gain_count / WORKGROUP_SIZE)
    table_len: u32,   // steps + 1 that `tau_nom_table` holds per plant
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<uniform> segment: Segment;
// (ks, beta1, alpha2, alpha1) per gain set: alpha1 is the controller's unless it is tuned.
@group(0) @binding(2) var<storage, read> gains: array<vec4<real>>;
// Per step n (from segment.table_step0), RECORD vec4, the same for every particle and plant;
// see `step_reference`. Written by `fill_table` in src/eval/gpu.rs.
@group(0) @binding(3) var<storage, read> table: array<vec4<real>>;
// Per closed loop, eight vec4: (e1, sum), (ė1, sum compensation), (μ, alive), (e2(0), _),
// and the Kahan compensations of e1, ė1 and μ.
@group(0) @binding(4) var<storage, read_write> state: array<vec4<real>>;
// MRSE per closed loop; −1 marks a diverged run (+∞ on the host).
@group(0) @binding(5) var<storage, read_write> fitness: array<real>;
@group(0) @binding(6) var<storage, read> plants: array<PlantParams>;
// Per plant and step n, TAU_NOM_RECORD vec4: τ_nom(t_n), τ_nom(t_n + h/2) − τ_nom(t_n),
// τ_nom(t_n+1) − τ_nom(t_n), with τ_nom the plant's inverse dynamics on the reference.
@group(0) @binding(7) var<storage, read> tau_nom_table: array<vec4<real>>;

const RECORD: u32 = 17u;
const TAU_NOM_RECORD: u32 = 3u;

// This invocation's plant, and where its records start in `tau_nom_table`.
var<private> plant: PlantParams;
var<private> tau_nom_base: u32;

// sin and cos of q_d at one stage time.
struct RefTrig { s: vec3<real>, c: vec3<real> }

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
}

fn step_reference(n: u32) -> StepReference {
    let b = RECORD * n;
    let nx = b + RECORD;
    let p = tau_nom_base + TAU_NOM_RECORD * n;
    return StepReference(
        table[b + 1u].xyz, table[b + 2u].xyz, table[nx + 1u].xyz,
        table[b + 3u].xyz, table[b + 4u].xyz, table[nx + 3u].xyz,
        RefTrig(table[b + 5u].xyz, table[b + 6u].xyz),
        RefTrig(table[b + 7u].xyz, table[b + 8u].xyz),
        RefTrig(table[nx + 5u].xyz, table[nx + 6u].xyz),
        tau_nom_table[p + 1u].xyz, tau_nom_table[p + 2u].xyz,
        table[b + 9u].xyz, table[b + 10u].xyz, table[b + 11u].xyz, table[b + 12u].xyz,
        table[b + 13u].xyz, table[b + 14u].xyz, table[b + 15u].xyz, table[b + 16u].xyz,
        table[nx].xyz, tau_nom_table[p + TAU_NOM_RECORD].xyz,
    );
}

// τ_nom(t_n) of record n.
fn tau_nom_at(n: u32) -> vec3<real> {
    return tau_nom_table[tau_nom_base + TAU_NOM_RECORD * n].xyz;
}

// ---- model/robot.rs ---------------------------------------------------------------------

// The sines and cosines M and C need (the rest of robot.rs's Trig serves G, here ΔG).
struct Trig { s2: real, c2: real, s3: real, c3: real, s23: real, c23: real }

struct Inertia { m11: real, m12: real, m13: real, m22: real, m23: real, m33: real }

fn inertia(t: Trig) -> Inertia {
    let d1 = plant.d1234.x; let d2 = plant.d1234.y; let d3 = plant.d1234.z;
    let d4 = plant.d1234.w; let d5 = plant.d56_gc12.x; let d6 = plant.d56_gc12.y;
    return Inertia(
        TWO * (d1 + d2 + d3) + TWO * d4 * t.c2 + TWO * d5 * t.c23 + TWO * d6 * t.c3,
        TWO * (d2 + d3) + d4 * t.c2 + d5 * t.c23 + TWO * d6 * t.c3,
        TWO * d3 + d5 * t.c23 + d6 * t.c3,
        TWO * (d2 + d3) + TWO * d6 * t.c3,
        TWO * d3 + d6 * t.c3,
        TWO * d3,
    );
}

// C(q, w) v with C_ij as printed (C is linear in its velocity argument w);
// coriolis_times_qdot of robot.rs is coriolis(t, q̇, q̇).
fn coriolis(t: Trig, w: vec3<real>, v: vec3<real>) -> vec3<real> {
    let d4 = plant.d1234.w; let d5 = plant.d56_gc12.x; let d6 = plant.d56_gc12.y;
    let w1 = w.x; let w2 = w.y; let w3 = w.z;
    let w12 = w1 + w2;
    let w123 = w12 + w3;
    let c11 = -w2 * d4 * t.s2 - d5 * t.s23 * (w2 + w3) - d6 * t.s3 * w3;
    let c12 = -d4 * t.s2 * w12 - d5 * t.s23 * w123 - d6 * t.s3 * w3;
    let c13 = -(d5 * t.s23 + d6 * t.s3) * w123;
    let c21 = (d4 * t.s2 + d5 * t.s23) * w1 - d6 * t.s3 * w3;
    let c22 = -d6 * t.s3 * w3;
    let c23 = -d6 * t.s3 * w123;
    let c31 = d5 * t.s23 * w1 + d6 * t.s3 * w12;
    let c32 = d6 * t.s3 * w12;
    return vec3<real>(
        c11 * v.x + c12 * v.y + c13 * v.z,
        c21 * v.x + c22 * v.y + c23 * v.z,
        c31 * v.x + c32 * v.y,
    );
}

fn solve_inertia(m: Inertia, b: vec3<real>) -> vec3<real> {
    let a11 = m.m22 * m.m33 - m.m23 * m.m23;
    let a12 = m.m13 * m.m23 - m.m12 * m.m33;
    let a13 = m.m12 * m.m23 - m.m13 * m.m22;
    let a22 = m.m11 * m.m33 - m.m13 * m.m13;
    let a23 = m.m12 * m.m13 - m.m11 * m.m23;
    let a33 = m.m11 * m.m22 - m.m12 * m.m12;
    let inv_det = ONE / (m.m11 * a11 + m.m12 * a12 + m.m13 * a13);
    return vec3<real>(
        (a11 * b.x + a12 * b.y + a13 * b.z) * inv_det,
        (a12 * b.x + a22 * b.y + a23 * b.z) * inv_det,
        (a13 * b.x + a23 * b.y + a33 * b.z) * inv_det,
    );
}

// ---- the dynamics as deviations from the reference ---------------------------------------

// sin E and vers E = 1 − cos E, accurate relative to E however small.
struct SinVers { s: real, v: real }

fn sin_vers(e: real) -> SinVers {
    let h = sin_cos(HALF * e);
    return SinVers(TWO * h.x * h.y, TWO * h.x * h.x);
}

// Of a sum of angles.
fn sin_vers_sum(a: SinVers, b: SinVers) -> SinVers {
    return SinVers(a.s + b.s - a.s * b.v - a.v * b.s, a.v + b.v - a.v * b.v + a.s * b.s);
}

// sin(A − E) − sin A and cos(A − E) − cos A: small when E is.
fn sin_drop(sa: real, ca: real, e: SinVers) -> real {
    return -sa * e.v - ca * e.s;
}
fn cos_drop(sa: real, ca: real, e: SinVers) -> real {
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
struct Kinematics { t: Trig, td: Trig, dt: Trig, dg: vec3<real> }

fn kinematics(r: RefTrig, e1: vec3<real>) -> Kinematics {
    let a = ref_angles(r);
    let e_1 = sin_vers(e1.x);
    let e_2 = sin_vers(e1.y);
    let e_3 = sin_vers(e1.z);
    let e_23 = sin_vers_sum(e_2, e_3);
    let e_12 = sin_vers_sum(e_1, e_2);
    let e_123 = sin_vers_sum(e_12, e_3);
    let td = Trig(a.s2, a.c2, a.s3, a.c3, a.s23, a.c23);
    let dt = Trig(
        sin_drop(a.s2, a.c2, e_2), cos_drop(a.s2, a.c2, e_2),
        sin_drop(a.s3, a.c3, e_3), cos_drop(a.s3, a.c3, e_3),
        sin_drop(a.s23, a.c23, e_23), cos_drop(a.s23, a.c23, e_23),
    );
    let t = Trig(td.s2 + dt.s2, td.c2 + dt.c2, td.s3 + dt.s3, td.c3 + dt.c3, td.s23 + dt.s23, td.c23 + dt.c23);
    // G is gc-weighted cosines of q1, q1 + q2, q1 + q2 + q3 (robot.rs's gravity).
    let dc1 = cos_drop(a.s1, a.c1, e_1);
    let dc12 = cos_drop(a.s12, a.c12, e_12);
    let dc123 = cos_drop(a.s123, a.c123, e_123);
    let gc1 = plant.d56_gc12.z; let gc2 = plant.d56_gc12.w; let gc3 = plant.gc3.x;
    let dg = vec3<real>(
        gc1 * dc1 + gc2 * dc12 + gc3 * dc123,
        gc2 * dc12 + gc3 * dc123,
        gc3 * dc123,
    );
    return Kinematics(t, td, dt, dg);
}

// [M(q) − M(q_d)] v: M is affine in c2, c3, c23.
fn inertia_change_times(dt: Trig, v: vec3<real>) -> vec3<real> {
    let d4 = plant.d1234.w; let d5 = plant.d56_gc12.x; let d6 = plant.d56_gc12.y;
    let m11 = TWO * d4 * dt.c2 + TWO * d5 * dt.c23 + TWO * d6 * dt.c3;
    let m12 = d4 * dt.c2 + d5 * dt.c23 + TWO * d6 * dt.c3;
    let m13 = d5 * dt.c23 + d6 * dt.c3;
    let m22 = TWO * d6 * dt.c3;
    let m23 = d6 * dt.c3;
    return vec3<real>(
        m11 * v.x + m12 * v.y + m13 * v.z,
        m12 * v.x + m22 * v.y + m23 * v.z,
        m13 * v.x + m23 * v.y,
    );
}

// ë1 = q̈_d − q̈ from eq. (1): M(q) ë1 = M(q) q̈_d + C(q,q̇)q̇ + G(q) + τ_d − τ, every term taken
// as a change from the reference's inverse dynamics τ_nom = M(q_d)q̈_d + C(q_d,q̇_d)q̇_d +
// G(q_d) + τ_d:
//   M(q) ë1 = [M(q) − M(q_d)] q̈_d + [C(q,q̇)q̇ − C(q_d,q̇_d)q̇_d] + [G(q) − G(q_d)] − (τ − τ_nom),
// where, with q̇ = q̇_d − ė1 and C linear in its velocity argument,
//   C(q,q̇)q̇ − C(q_d,q̇_d)q̇_d = C_{q−q_d}(q̇)q̇ − C_{q_d}(q̇)ė1 − C_{q_d}(ė1)q̇_d.
fn error_dynamics(k: Kinematics, qdot: vec3<real>, qd_dot: vec3<real>, e1_dot: vec3<real>,
                  qd_ddot: vec3<real>, tau_minus_nom: vec3<real>) -> vec3<real> {
    let dcq = coriolis(k.dt, qdot, qdot) - coriolis(k.td, qdot, e1_dot) - coriolis(k.td, e1_dot, qd_dot);
    let b = inertia_change_times(k.dt, qd_ddot) + dcq + k.dg - tau_minus_nom;
    return solve_inertia(inertia(k.t), b);
}

// ---- model/rise.rs ----------------------------------------------------------------------

struct RiseLaw { ks1: real, alpha1: real, alpha2: real, beta1: real, e2_0: vec3<real> }

fn sgn(x: vec3<real>) -> vec3<real> {
    return select(vec3<real>(ZERO), vec3<real>(ONE), x > vec3<real>(ZERO))
        - select(vec3<real>(ZERO), vec3<real>(ONE), x < vec3<real>(ZERO));
}

// τ − τ_nom = (ks+1) e2 + μ   (eq. 8 with ν = μ + (ks+1) e2(0) + τ_nom).
fn torque(law: RiseLaw, e2: vec3<real>, mu: vec3<real>) -> vec3<real> {
    return law.ks1 * e2 + mu;
}

fn nu_dot(law: RiseLaw, e2: vec3<real>) -> vec3<real> {
    return law.ks1 * law.alpha2 * e2 + law.beta1 * sgn(e2);
}

// ---- sim.rs -----------------------------------------------------------------------------

// x = [q, q̇, ν] at an RK4 stage, as (e1, ė1, μ) plus q̇ itself.
struct Stage { qdot: vec3<real>, e1: vec3<real>, e1_dot: vec3<real>, mu: vec3<real> }
// ẋ = [q̇, q̈, ν̇], carried as (ė1, ë1, ν̇): q̇ = q̇_d − ė1, q̈ = q̈_d − ë1.
struct Rate { e1_dot: vec3<real>, e1_ddot: vec3<real>, nu: vec3<real> }

fn closed_loop_rhs(law: RiseLaw, r: RefTrig, qd_dot: vec3<real>, qd_ddot: vec3<real>, x: Stage) -> Rate {
    let e2 = x.e1_dot + law.alpha1 * x.e1;
    let tau = torque(law, e2, x.mu);
    let e1_ddot = error_dynamics(kinematics(r, x.e1), x.qdot, qd_dot, x.e1_dot, qd_ddot, tau);
    return Rate(x.e1_dot, e1_ddot, nu_dot(law, e2));
}

// Change of the stored deviations over c·h at rate k, with the reference's stage defects.
struct Increment { e1: vec3<real>, e1_dot: vec3<real>, mu: vec3<real> }

fn increment(ch: real, k: Rate, de: vec3<real>, dd: vec3<real>, dtau_nom: vec3<real>) -> Increment {
    return Increment(de + ch * k.e1_dot, dd + ch * k.e1_ddot, ch * k.nu - dtau_nom);
}

// The stage x + d, at a time where the reference velocity is qd_dot.
fn stage(x: Stage, d: Increment, qd_dot: vec3<real>) -> Stage {
    let e1_dot = x.e1_dot + d.e1_dot;
    return Stage(qd_dot - e1_dot, x.e1 + d.e1, e1_dot, x.mu + d.mu);
}

fn rk4_step(law: RiseLaw, r: StepReference, x: Stage, h: real) -> Increment {
    let hh = HALF * h;
    let k1 = closed_loop_rhs(law, r.trig0, r.qd_dot0, r.qd_ddot0, x);
    let x2 = stage(x, increment(hh, k1, r.de2, r.dd2, r.dtau_nom_h), r.qd_doth);
    let k2 = closed_loop_rhs(law, r.trigh, r.qd_doth, r.qd_ddoth, x2);
    let x3 = stage(x, increment(hh, k2, r.de3, r.dd3, r.dtau_nom_h), r.qd_doth);
    let k3 = closed_loop_rhs(law, r.trigh, r.qd_doth, r.qd_ddoth, x3);
    let x4 = stage(x, increment(h, k3, r.de4, r.dd4, r.dtau_nom_1), r.qd_dot1);
    let k4 = closed_loop_rhs(law, r.trig1, r.qd_dot1, r.qd_ddot1, x4);
    let k = Rate(
        (k1.e1_dot + TWO * k2.e1_dot + TWO * k3.e1_dot + k4.e1_dot) / SIX,
        (k1.e1_ddot + TWO * k2.e1_ddot + TWO * k3.e1_ddot + k4.e1_ddot) / SIX,
        (k1.nu + TWO * k2.nu + TWO * k3.nu + k4.nu) / SIX,
    );
    return increment(h, k, r.de5, r.dd5, r.dtau_nom_1);
}

// Compensated (Kahan) accumulation: x += d, carrying the rounding error in c.
struct Acc { x: vec3<real>, c: vec3<real> }

fn accumulate(s: Acc, d: vec3<real>) -> Acc {
    let y = d - s.c;
    let t = s.x + y;
    return Acc(t, (t - s.x) - y);
}

// The divergence test of sim.rs, on q, q̇ and ν (NaN fails every comparison).
fn within_bound(q: vec3<real>, qdot: vec3<real>, nu: vec3<real>, bound: real) -> bool {
    let b = vec3<real>(bound);
    return all(abs(q) <= b) && all(abs(qdot) <= b) && all(abs(nu) <= b);
}

// One closed loop between steps: e1, ė1, μ with their Kahan compensations, the MRSE sum and
// its compensation, whether the run is alive, and e2(0). Kept in `state` between dispatches.
struct Loop { e1: Acc, e1_dot: Acc, mu: Acc, sum: real, comp: real, alive: real, e2_0: vec3<real> }

// Closed loop i (gain set g) at the start of this dispatch.
fn load_loop(i: u32, g: vec4<real>) -> Loop {
    if (segment.first == 1u) {
        let zero = vec3<real>(ZERO);
        let e1 = Acc(plant.e1_0.xyz, zero);
        let e1_dot = Acc(plant.e1_dot_0.xyz, zero);
        let e2_0 = e1_dot.x + g.w * e1.x;
        // ν(0) = 0.
        let mu = Acc(-(g.x + ONE) * e2_0 - tau_nom_at(segment.step0 - segment.table_step0), zero);
        return Loop(e1, e1_dot, mu, ZERO, ZERO, ONE, e2_0);
    }
    let base = 8u * i;
    let s0 = state[base];
    let s1 = state[base + 1u];
    let s2 = state[base + 2u];
    return Loop(
        Acc(s0.xyz, state[base + 4u].xyz), Acc(s1.xyz, state[base + 5u].xyz),
        Acc(s2.xyz, state[base + 6u].xyz), s0.w, s1.w, s2.w, state[base + 3u].xyz,
    );
}

// The fitness of closed loop i after the last dispatch, its state after any other.
fn store_loop(i: u32, s: Loop) {
    if (segment.last == 1u) {
        fitness[i] = select(-ONE, s.sum * params.dt_bound_inv_n.z, s.alive > HALF);
        return;
    }
    let base = 8u * i;
    state[base] = vec4<real>(s.e1.x, s.sum);
    state[base + 1u] = vec4<real>(s.e1_dot.x, s.comp);
    state[base + 2u] = vec4<real>(s.mu.x, s.alive);
    state[base + 3u] = vec4<real>(s.e2_0, ZERO);
    state[base + 4u] = vec4<real>(s.e1.c, ZERO);
    state[base + 5u] = vec4<real>(s.e1_dot.c, ZERO);
    state[base + 6u] = vec4<real>(s.mu.c, ZERO);
}

fn rise_law(g: vec4<real>, s: Loop) -> RiseLaw {
    return RiseLaw(g.x + ONE, g.w, g.z, g.y, s.e2_0);
}

// One RK4 step of sim.rs, the divergence test, and the step's MRSE term. A run that leaves
// the bound comes back with alive = 0 (its other fields are then of no use).
fn advance(law: RiseLaw, s: Loop, r: StepReference) -> Loop {
    let h = params.dt_bound_inv_n.x;
    let x = Stage(r.qd_dot0 - s.e1_dot.x, s.e1.x, s.e1_dot.x, s.mu.x);
    let d = rk4_step(law, r, x, h);
    let e1 = accumulate(s.e1, d.e1);
    let e1_dot = accumulate(s.e1_dot, d.e1_dot);
    let mu = accumulate(s.mu, d.mu);
    let ok = within_bound(r.qd1 - e1.x, r.qd_dot1 - e1_dot.x, mu.x + law.ks1 * law.e2_0 + r.tau_nom1,
                          params.dt_bound_inv_n.y);
    // ‖e1(t_i)‖, summed with Kahan compensation.
    let y = sqrt(dot(e1.x, e1.x)) - s.comp;
    let t = s.sum + y;
    return Loop(e1, e1_dot, mu, t, (t - s.sum) - y, select(ZERO, s.alive, ok), s.e2_0);
}

// This invocation's plant m (every workgroup serves one).
fn enter_plant(m: u32) {
    plant = plants[m];
    tau_nom_base = m * segment.table_len * TAU_NOM_RECORD;
}

// Gain set gi on plant m over this dispatch's steps, alone.
fn run_one(m: u32, gi: u32) {
    let i = m * segment.gain_count + gi;
    let g = gains[gi];
    var s = load_loop(i, g);
    let law = rise_law(g, s);
    if (s.alive > HALF) {
        for (var k = 0u; k < segment.steps; k++) {
            s = advance(law, s, step_reference(segment.step0 + k - segment.table_step0));
            if (s.alive < HALF) {
                break;
            }
        }
    }
    store_loop(i, s);
}

// Set by the host (GpuOptions::workgroup_size).
override WORKGROUP_SIZE: u32 = 64u;

@compute @workgroup_size(WORKGROUP_SIZE)
fn closed_loop(@builtin(workgroup_id) wid: vec3<u32>,
               @builtin(local_invocation_index) lid: u32) {
    let m = wid.x / segment.groups_per_plant;
    let gi = (wid.x % segment.groups_per_plant) * WORKGROUP_SIZE + lid;
    if (gi >= segment.gain_count) {
        return;
    }
    enter_plant(m);
    run_one(m, gi);
}

// Four gain sets per invocation, stepped side by side: four independent chains of arithmetic
// in one loop body. For adapters that run invocations as the SIMD lanes of a CPU (lavapipe),
// where one chain leaves the core waiting on latencies; the host picks it
// (GpuOptions::loops_per_invocation). Each closed loop gets exactly the arithmetic of
// `closed_loop`, so the fitness is the same to the bit. A workgroup takes the next
// 4·WORKGROUP_SIZE gain sets, or what is left of the chunk, len of them: s = ⌈len / 4⌉
// invocations step gain sets lid + j·s (j = 0..3) of those, so a short batch is spread over
// all four loops of few invocations instead of one loop of many. Past the end (at most three
// in the last invocation) a copy of the last gain set is stepped and not stored. A run that
// has left the bound is carried on (its result discarded) until all four have ended.
@compute @workgroup_size(WORKGROUP_SIZE)
fn closed_loop_x4(@builtin(workgroup_id) wid: vec3<u32>,
                  @builtin(local_invocation_index) lid: u32) {
    let m = wid.x / segment.groups_per_plant;
    let first = (wid.x % segment.groups_per_plant) * 4u * WORKGROUP_SIZE;
    let len = min(4u * WORKGROUP_SIZE, segment.gain_count - first);
    let s = (len + 3u) / 4u;
    if (lid >= s) {
        return;
    }
    enter_plant(m);
    let end = first + len - 1u;
    let g0 = first + lid;
    let base = m * segment.gain_count;
    let ga = g0;
    let gb = min(g0 + s, end);
    let gc = min(g0 + 2u * s, end);
    let gd = min(g0 + 3u * s, end);
    let g_a = gains[ga];
    let g_b = gains[gb];
    let g_c = gains[gc];
    let g_d = gains[gd];
    var a = load_loop(base + ga, g_a);
    var b = load_loop(base + gb, g_b);
    var c = load_loop(base + gc, g_c);
    var d = load_loop(base + gd, g_d);
    let law_a = rise_law(g_a, a);
    let law_b = rise_law(g_b, b);
    let law_c = rise_law(g_c, c);
    let law_d = rise_law(g_d, d);
    for (var k = 0u; k < segment.steps; k++) {
        if (max(max(a.alive, b.alive), max(c.alive, d.alive)) < HALF) {
            break;
        }
        let r = step_reference(segment.step0 + k - segment.table_step0);
        // A dead run stays dead (advance keeps alive = 0); its other fields are not used again.
        a = advance(law_a, a, r);
        b = advance(law_b, b, r);
        c = advance(law_c, c, r);
        d = advance(law_d, d, r);
    }
    store_loop(base + ga, a);
    if (g0 + s <= end) {
        store_loop(base + gb, b);
    }
    if (g0 + 2u * s <= end) {
        store_loop(base + gc, c);
    }
    if (g0 + 3u * s <= end) {
        store_loop(base + gd, d);
    }
}
