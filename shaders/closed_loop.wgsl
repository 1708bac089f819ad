// One invocation = one gain set's whole closed loop: the RISE law (eqs. 5-8), the arm's
// dynamics (eq. 1), classic RK4, and the MRSE (eq. 10) accumulated in registers.
//
// This is the twin of src/sim.rs (and src/model/*.rs): the same functions in the same order
// with the same names, and the same RK4 on x = [q, q̇, ν] with the same stage points. One
// difference, for f32: the state is *stored* as its deviation from the reference,
// e1 = q_d − q and ė1 = q̇_d − q̇, and advanced as
//     e1(t + c·h) = e1(t) + [q_d(t + c·h) − q_d(t)] − c·h·k_q,
// with the bracket computed in f64 on the host (`table`). In exact arithmetic this is RK4 on q;
// in f32 it rounds the small tracking error instead of q ≈ 1. q itself (for the trigonometry)
// is q_d − e1.
//
// A precision prelude (prelude_f32.wgsl or prelude_f64.wgsl) is prepended: it defines `real`,
// the constants ZERO, HALF, ONE, TWO, SIX and sin_cos(x).
//
// Long horizons are split over several dispatches: each runs `segment.steps` RK4 steps from
// step `segment.step0` and keeps the state in `state` between dispatches.

struct Params {
    d1234: vec4<real>,          // d1..d4 (eq. 3)
    d56_gc12: vec4<real>,       // d5, d6, gc1, gc2 (G(q) coefficients)
    gc3_alpha1_dt_bound: vec4<real>,
    e1_0_inv_n: vec4<real>,     // e1(0), 1/N
    e1_dot_0: vec4<real>,       // ė1(0)
}

struct Segment {
    step0: u32,       // first step of this dispatch
    steps: u32,       // steps in this dispatch
    first: u32,       // 1: start from x(0)
    last: u32,        // 1: write the fitness
    count: u32,       // gain sets in this chunk
    table_step0: u32, // the step at which `table` starts
    pad0: u32,
    pad1: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<uniform> segment: Segment;
// (ks, beta1, alpha2, unused) per gain set.
@group(0) @binding(2) var<storage, read> gains: array<vec4<real>>;
// Per step n (from segment.table_step0), eight vec4, the same for every particle:
// q_d(t_n), q̇_d(t_n), τ_d(t_n), τ_d(t_n + h/2), q_d(t_n + h/2) − q_d(t_n),
// q̇_d(t_n + h/2) − q̇_d(t_n), q_d(t_n+1) − q_d(t_n), q̇_d(t_n+1) − q̇_d(t_n).
@group(0) @binding(3) var<storage, read> table: array<vec4<real>>;
// Per gain set: (e1, sum), (ė1, sum compensation), (ν, alive), (e2(0), unused).
@group(0) @binding(4) var<storage, read_write> state: array<vec4<real>>;
// MRSE per gain set; −1 marks a diverged run (+∞ on the host).
@group(0) @binding(5) var<storage, read_write> fitness: array<real>;

// What the controller and plant need from the reference over one RK4 step.
struct StepReference {
    qd: vec3<real>,
    qd_dot: vec3<real>,
    tau_d0: vec3<real>,
    tau_dh: vec3<real>,
    tau_d1: vec3<real>,
    dqd_h: vec3<real>,
    dqd_dot_h: vec3<real>,
    dqd_1: vec3<real>,
    dqd_dot_1: vec3<real>,
}

fn step_reference(n: u32) -> StepReference {
    let b = 8u * n;
    return StepReference(
        table[b].xyz, table[b + 1u].xyz, table[b + 2u].xyz, table[b + 3u].xyz,
        table[b + 10u].xyz, table[b + 4u].xyz, table[b + 5u].xyz, table[b + 6u].xyz,
        table[b + 7u].xyz,
    );
}

// ---- model/robot.rs ---------------------------------------------------------------------

struct Trig {
    c1: real, s2: real, c2: real, s3: real, c3: real,
    s23: real, c23: real, c12: real, c123: real,
}

fn trig(q: vec3<real>) -> Trig {
    let sc1 = sin_cos(q.x);
    let sc2 = sin_cos(q.y);
    let sc3 = sin_cos(q.z);
    let s1 = sc1.x; let c1 = sc1.y;
    let s2 = sc2.x; let c2 = sc2.y;
    let s3 = sc3.x; let c3 = sc3.y;
    let s12 = s1 * c2 + c1 * s2;
    let c12 = c1 * c2 - s1 * s2;
    let s23 = s2 * c3 + c2 * s3;
    let c23 = c2 * c3 - s2 * s3;
    let c123 = c12 * c3 - s12 * s3;
    return Trig(c1, s2, c2, s3, c3, s23, c23, c12, c123);
}

struct Inertia { m11: real, m12: real, m13: real, m22: real, m23: real, m33: real }

fn inertia(t: Trig) -> Inertia {
    let d1 = params.d1234.x; let d2 = params.d1234.y; let d3 = params.d1234.z;
    let d4 = params.d1234.w; let d5 = params.d56_gc12.x; let d6 = params.d56_gc12.y;
    return Inertia(
        TWO * (d1 + d2 + d3) + TWO * d4 * t.c2 + TWO * d5 * t.c23 + TWO * d6 * t.c3,
        TWO * (d2 + d3) + d4 * t.c2 + d5 * t.c23 + TWO * d6 * t.c3,
        TWO * d3 + d5 * t.c23 + d6 * t.c3,
        TWO * (d2 + d3) + TWO * d6 * t.c3,
        TWO * d3 + d6 * t.c3,
        TWO * d3,
    );
}

fn coriolis_times_qdot(t: Trig, qdot: vec3<real>) -> vec3<real> {
    let d4 = params.d1234.w; let d5 = params.d56_gc12.x; let d6 = params.d56_gc12.y;
    let w1 = qdot.x; let w2 = qdot.y; let w3 = qdot.z;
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
        c11 * w1 + c12 * w2 + c13 * w3,
        c21 * w1 + c22 * w2 + c23 * w3,
        c31 * w1 + c32 * w2,
    );
}

fn gravity(t: Trig) -> vec3<real> {
    let gc1 = params.d56_gc12.z; let gc2 = params.d56_gc12.w; let gc3 = params.gc3_alpha1_dt_bound.x;
    return vec3<real>(
        gc1 * t.c1 + gc2 * t.c12 + gc3 * t.c123,
        gc2 * t.c12 + gc3 * t.c123,
        gc3 * t.c123,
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

fn forward_dynamics(q: vec3<real>, qdot: vec3<real>, tau: vec3<real>, tau_d: vec3<real>) -> vec3<real> {
    let t = trig(q);
    let m = inertia(t);
    let cq = coriolis_times_qdot(t, qdot);
    let g = gravity(t);
    let b = tau - cq - g - tau_d;
    return solve_inertia(m, b);
}

// ---- model/rise.rs ----------------------------------------------------------------------

struct RiseLaw { ks1: real, alpha1: real, alpha2: real, beta1: real, e2_0: vec3<real> }

fn sgn(x: vec3<real>) -> vec3<real> {
    return select(vec3<real>(ZERO), vec3<real>(ONE), x > vec3<real>(ZERO))
        - select(vec3<real>(ZERO), vec3<real>(ONE), x < vec3<real>(ZERO));
}

fn torque(law: RiseLaw, e2: vec3<real>, nu: vec3<real>) -> vec3<real> {
    return law.ks1 * (e2 - law.e2_0) + nu;
}

fn nu_dot(law: RiseLaw, e2: vec3<real>) -> vec3<real> {
    return law.ks1 * law.alpha2 * e2 + law.beta1 * sgn(e2);
}

// ---- sim.rs -----------------------------------------------------------------------------

// x = [q, q̇, ν] at an RK4 stage, carried with its deviations e1 = q_d − q, ė1 = q̇_d − q̇.
struct Stage { q: vec3<real>, qdot: vec3<real>, e1: vec3<real>, e1_dot: vec3<real>, nu: vec3<real> }
// ẋ = [q̇, q̈, ν̇].
struct Rate { q: vec3<real>, qdot: vec3<real>, nu: vec3<real> }

fn closed_loop_rhs(law: RiseLaw, tau_d: vec3<real>, x: Stage) -> Rate {
    let e2 = x.e1_dot + law.alpha1 * x.e1;
    let tau = torque(law, e2, x.nu);
    let qddot = forward_dynamics(x.q, x.qdot, tau, tau_d);
    return Rate(x.qdot, qddot, nu_dot(law, e2));
}

// x + c·h·k, with the deviations moved by the reference's change over c·h.
fn stage(x: Stage, ch: real, k: Rate, dqd: vec3<real>, dqd_dot: vec3<real>) -> Stage {
    return Stage(
        x.q + ch * k.q,
        x.qdot + ch * k.qdot,
        x.e1 + dqd - ch * k.q,
        x.e1_dot + dqd_dot - ch * k.qdot,
        x.nu + ch * k.nu,
    );
}

fn rk4_step(law: RiseLaw, r: StepReference, x: Stage, h: real) -> Stage {
    let k1 = closed_loop_rhs(law, r.tau_d0, x);
    let k2 = closed_loop_rhs(law, r.tau_dh, stage(x, HALF * h, k1, r.dqd_h, r.dqd_dot_h));
    let k3 = closed_loop_rhs(law, r.tau_dh, stage(x, HALF * h, k2, r.dqd_h, r.dqd_dot_h));
    let k4 = closed_loop_rhs(law, r.tau_d1, stage(x, h, k3, r.dqd_1, r.dqd_dot_1));
    let k = Rate(
        (k1.q + TWO * k2.q + TWO * k3.q + k4.q) / SIX,
        (k1.qdot + TWO * k2.qdot + TWO * k3.qdot + k4.qdot) / SIX,
        (k1.nu + TWO * k2.nu + TWO * k3.nu + k4.nu) / SIX,
    );
    return stage(x, h, k, r.dqd_1, r.dqd_dot_1);
}

// The divergence test of sim.rs, on q, q̇ and ν (NaN fails every comparison).
fn within_bound(x: Stage, bound: real) -> bool {
    let b = vec3<real>(bound);
    return all(abs(x.q) <= b) && all(abs(x.qdot) <= b) && all(abs(x.nu) <= b);
}

@compute @workgroup_size(64)
fn closed_loop(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= segment.count) {
        return;
    }
    let alpha1 = params.gc3_alpha1_dt_bound.y;
    let h = params.gc3_alpha1_dt_bound.z;
    let bound = params.gc3_alpha1_dt_bound.w;
    let g = gains[i];

    // Stored between dispatches: e1, ė1, ν (q and q̇ are rebuilt from the reference).
    var e1: vec3<real>;
    var e1_dot: vec3<real>;
    var nu: vec3<real>;
    var sum: real;
    var comp: real;
    var alive: real;
    var e2_0: vec3<real>;
    if (segment.first == 1u) {
        e1 = params.e1_0_inv_n.xyz;
        e1_dot = params.e1_dot_0.xyz;
        nu = vec3<real>(ZERO);
        sum = ZERO;
        comp = ZERO;
        alive = ONE;
        e2_0 = e1_dot + alpha1 * e1;
    } else {
        let s0 = state[4u * i];
        let s1 = state[4u * i + 1u];
        let s2 = state[4u * i + 2u];
        e1 = s0.xyz;
        e1_dot = s1.xyz;
        nu = s2.xyz;
        sum = s0.w;
        comp = s1.w;
        alive = s2.w;
        e2_0 = state[4u * i + 3u].xyz;
    }
    let law = RiseLaw(g.x + ONE, alpha1, g.z, g.y, e2_0);

    if (alive > HALF) {
        for (var k = 0u; k < segment.steps; k++) {
            let r = step_reference(segment.step0 + k - segment.table_step0);
            let x = Stage(r.qd - e1, r.qd_dot - e1_dot, e1, e1_dot, nu);
            let xn = rk4_step(law, r, x, h);
            if (!within_bound(xn, bound)) {
                alive = ZERO;
                break;
            }
            e1 = xn.e1;
            e1_dot = xn.e1_dot;
            nu = xn.nu;
            // ‖e1(t_i)‖, summed with Kahan compensation.
            let y = sqrt(dot(e1, e1)) - comp;
            let t = sum + y;
            comp = (t - sum) - y;
            sum = t;
        }
    }

    if (segment.last == 1u) {
        fitness[i] = select(-ONE, sum * params.e1_0_inv_n.w, alive > HALF);
    } else {
        state[4u * i] = vec4<real>(e1, sum);
        state[4u * i + 1u] = vec4<real>(e1_dot, comp);
        state[4u * i + 2u] = vec4<real>(nu, alive);
        state[4u * i + 3u] = vec4<real>(e2_0, ZERO);
    }
}
