// A URDF robot's closed loop: one invocation per (plant, gain set), NJ joints (the host
// prepends `const NJ: u32 = n;`), the articulated-body algorithm of model/chain.rs, the laws
// and limits of sim/step.rs and the batched loop of sim/group/, reduced to the fitness and the
// metrics on the device.
//
// The twin of `Chain::articulated_body`, `rk4`, `semi_implicit`, `sample`, `applied_torque` and
// `run_body`: the same operations in the same order on the same numbers (rows of 3×3 matrices,
// sums left to right), so that with the f64 prelude the results are the CPU reference's to
// rounding. Unlike the paper's kernel (closed_loop.wgsl) nothing is carried as a deviation from
// the reference: the state is x = [q, q̇, ν] itself. With the f32 prelude every update of x and
// every sum is Kahan-compensated (KAHAN), so that f32 rounds the increments, not the accumulated
// state.
//
// Bindings (ChainParams, Segment and ChainCounts generated from src/sim/records.rs; the
// buffers as src/eval/gpu/chain.rs fills them): the numbers, the dispatch's segment, the gain sets (4·NJ slots each,
// defaults filled in by the host), the reference table (per step n: q_d and q̇_d at t_n and at
// t_n + h/2), the state between dispatches, the fitness and metrics, the plants' link tables,
// the plants' disturbance tables (τ_d at t_n and t_n + h/2) and the plants' noise.
//
// Which features are on is fixed per pipeline by the override constants below.

#import prelude
#import lanes

#import chain_records
#import segment

@group(0) @binding(0) var<uniform> params: ChainParams;
@group(0) @binding(1) var<uniform> segment: Segment;
@group(0) @binding(2) var<storage, read> gains: array<real>;
@group(0) @binding(3) var<storage, read> table: array<real>;
@group(0) @binding(4) var<storage, read_write> state: array<real>;
@group(0) @binding(5) var<storage, read_write> fitness: array<real>;
@group(0) @binding(6) var<storage, read> plants: array<real>;
@group(0) @binding(7) var<storage, read> disturbance: array<real>;
@group(0) @binding(8) var<uniform> counts: ChainCounts;
@group(0) @binding(9) var<storage, read> noise: array<real>;

// The control law (Kind::shader_index): 0 RISE, 1 PD, 2 SMC, 3 SMC-sat.
override KIND: u32 = 0u;
override LIMITED: bool = false;
override ANTI_WINDUP: bool = false;
override SAMPLED: bool = false;
override NOISY: bool = false;
override DISTURBED: bool = false;
// The metrics (and a `[cost]` that weights them) are accumulated.
override METRICS: bool = false;
// Compensated updates and sums (the f32 kernel).
override KAHAN: bool = false;
// How a step is integrated (Integrator::shader_index): 0 classic RK4, 1 MuJoCo's semi-implicit
// Euler (the damping implicit), 2 implicitfast (the `position` law's kv implicit too).
override INTEGRATOR: u32 = 0u;
override WORKGROUP_SIZE: u32 = 64u;

alias J = array<real, NJ>;

// ---- model/spatial.rs ---------------------------------------------------------------------

// A 3×3 matrix by rows.
struct M3 { x: vec3<real>, y: vec3<real>, z: vec3<real> }

fn dot3(a: vec3<real>, b: vec3<real>) -> real {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}
fn cross3(a: vec3<real>, b: vec3<real>) -> vec3<real> {
    return vec3<real>(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
// m v.
fn mv(m: M3, v: vec3<real>) -> vec3<real> {
    return vec3<real>(dot3(m.x, v), dot3(m.y, v), dot3(m.z, v));
}
// mᵀ v.
fn mtv(m: M3, v: vec3<real>) -> vec3<real> {
    return m.x * v.x + m.y * v.y + m.z * v.z;
}
// A symmetric 3×3 matrix: its diagonal (s00, s11, s22) and (s01, s02, s12).
struct S3 { d: vec3<real>, o: vec3<real> }

// s v (spatial.rs's sym_mv).
fn sym_mv(s: S3, v: vec3<real>) -> vec3<real> {
    return vec3<real>(s.d.x * v.x + s.o.x * v.y + s.o.y * v.z,
                      s.o.x * v.x + s.d.y * v.y + s.o.z * v.z,
                      s.o.y * v.x + s.o.z * v.y + s.d.z * v.z);
}

// R s Rᵀ (spatial.rs's sym_rotated): t = R s, then the upper triangle of t Rᵀ.
fn sym_rotated(r: M3, s: S3) -> S3 {
    let c0 = vec3<real>(s.d.x, s.o.x, s.o.y);
    let c1 = vec3<real>(s.o.x, s.d.y, s.o.z);
    let c2 = vec3<real>(s.o.y, s.o.z, s.d.z);
    let t0 = vec3<real>(dot3(r.x, c0), dot3(r.x, c1), dot3(r.x, c2));
    let t1 = vec3<real>(dot3(r.y, c0), dot3(r.y, c1), dot3(r.y, c2));
    let t2 = vec3<real>(dot3(r.z, c0), dot3(r.z, c1), dot3(r.z, c2));
    return S3(vec3<real>(dot3(t0, r.x), dot3(t1, r.y), dot3(t2, r.z)),
              vec3<real>(dot3(t0, r.y), dot3(t0, r.z), dot3(t1, r.z)));
}

// A spatial inertia [A B; Bᵀ C] with A and C symmetric (spatial.rs's SymInertia), in world
// coordinates about the world's origin.
struct SymI { a: S3, b: M3, c: S3 }

struct Force { n: vec3<real>, f: vec3<real> }

// [c]× by rows.
fn cross_matrix(c: vec3<real>) -> M3 {
    return M3(vec3<real>(ZERO, -c.z, c.y), vec3<real>(c.z, ZERO, -c.x),
              vec3<real>(-c.y, c.x, ZERO));
}

// The rigid body of mass m, m c = mc, and A = I_c + m(|c|²1 − c cᵀ).
fn rigid(m: real, mc: vec3<real>, a: S3) -> SymI {
    return SymI(a, cross_matrix(mc), S3(vec3<real>(m), vec3<real>(ZERO)));
}

fn inertia_times(i: SymI, w: vec3<real>, v: vec3<real>) -> Force {
    return Force(sym_mv(i.a, w) + mv(i.b, v), mtv(i.b, w) + sym_mv(i.c, v));
}

fn inertia_plus(i: SymI, o: SymI) -> SymI {
    return SymI(S3(i.a.d + o.a.d, i.a.o + o.a.o), M3(i.b.x + o.b.x, i.b.y + o.b.y, i.b.z + o.b.z),
                S3(i.c.d + o.c.d, i.c.o + o.c.o));
}

// The inertia less (ut; ub)(ut; ub)ᵀ k (SymInertia::less_outer).
fn less_outer(i: SymI, ut: vec3<real>, ub: vec3<real>, k: real) -> SymI {
    let tk = ut * k;
    let bk = ub * k;
    return SymI(
        S3(i.a.d - tk * ut, i.a.o - vec3<real>(tk.x * ut.y, tk.x * ut.z, tk.y * ut.z)),
        M3(i.b.x - tk.x * ub, i.b.y - tk.y * ub, i.b.z - tk.z * ub),
        S3(i.c.d - bk * ub, i.c.o - vec3<real>(bk.x * ub.y, bk.x * ub.z, bk.y * ub.z)),
    );
}

// ---- model/chain.rs -----------------------------------------------------------------------

// One body's constants in its joint's axis frame (`Link` of chain.rs; the host writes them
// per plant, LINK reals each: model::chain::DEVICE_LINK, declared by `chain_records`): the axis frame's orientation in the parent's (rows), its
// origin, the centre of mass, the inertia about it.
struct Link {
    zr: M3,
    zp: vec3<real>,
    zc: vec3<real>,
    zic: S3,
    mass: real,
    armature: real,
    damping: real,
    friction: real,
    limit: real,
    revolute: bool,
}

// This workgroup's plant: its links, gravity and initial state, loaded once.
var<workgroup> links: array<Link, NJ>;
var<workgroup> gravity: real;
var<workgroup> q0: J;
var<workgroup> qdot0: J;

fn v3_at(i: u32) -> vec3<real> {
    return vec3<real>(plants[i], plants[i + 1u], plants[i + 2u]);
}
fn m3_at(i: u32) -> M3 {
    return M3(v3_at(i), v3_at(i + 3u), v3_at(i + 6u));
}

// Reals per plant: gravity, q(0), q̇(0), then the links.
fn plant_reals() -> u32 {
    return 1u + 2u * NJ + LINK * NJ;
}

fn load_plant(m: u32, lid: u32) {
    let base = m * plant_reals();
    if (lid == 0u) {
        gravity = plants[base];
        for (var j = 0u; j < NJ; j++) {
            q0[j] = plants[base + 1u + j];
            qdot0[j] = plants[base + 1u + NJ + j];
        }
    }
    for (var j = lid; j < NJ; j += WORKGROUP_SIZE) {
        let b = base + 1u + 2u * NJ + LINK * j;
        links[j] = Link(
            m3_at(b), v3_at(b + 9u), v3_at(b + 12u), S3(v3_at(b + 15u), v3_at(b + 18u)),
            plants[b + 21u], plants[b + 22u], plants[b + 23u], plants[b + 24u], plants[b + 25u],
            plants[b + 26u] > HALF,
        );
    }
}

fn sgn(x: real) -> real {
    return select(select(ZERO, ONE, x > ZERO), -ONE, x < ZERO);
}

// q̈ by the articulated-body algorithm in world coordinates (Chain::articulated_body): an
// articulated inertia is added to its parent's as it is, so only the child's is kept (`ia`).
// `extra` (a semi-implicit step's h·(b + kv)) is added to each joint's armature, unless RK4:
// RK4 reads none of it.
struct Pass1 { sa: vec3<real>, sl: vec3<real>, ca: vec3<real>, cl: vec3<real>,
               pa: vec3<real>, pl: vec3<real>, mc: vec3<real>, a: S3 }

fn forward_dynamics(q: J, qdot: J, tau: J, tau_d: J, extra: J) -> J {
    var p1: array<Pass1, NJ>;
    let z3 = vec3<real>(ZERO);
    var orot = M3(vec3<real>(ONE, ZERO, ZERO), vec3<real>(ZERO, ONE, ZERO),
                vec3<real>(ZERO, ZERO, ONE));
    var op = z3;
    var w = z3;
    var vo = z3;
    for (var i = 0u; i < NJ; i++) {
        let l = links[i];
        // M = oR_parent Ro (mm of spatial.rs: row i of oR times the columns of Ro).
        let m = M3(orot.x.x * l.zr.x + orot.x.y * l.zr.y + orot.x.z * l.zr.z,
                   orot.y.x * l.zr.x + orot.y.y * l.zr.y + orot.y.z * l.zr.z,
                   orot.z.x * l.zr.x + orot.z.y * l.zr.y + orot.z.z * l.zr.z);
        var o = op + mv(orot, l.zp);
        var r: M3;
        var sa: vec3<real>;
        var sl: vec3<real>;
        let col2 = vec3<real>(m.x.z, m.y.z, m.z.z);
        if (l.revolute) {
            // R = M Rz(q).
            let sc = sin_cos(q[i]);
            r = M3(vec3<real>(m.x.x * sc.c + m.x.y * sc.s, m.x.y * sc.c - m.x.x * sc.s, m.x.z),
                   vec3<real>(m.y.x * sc.c + m.y.y * sc.s, m.y.y * sc.c - m.y.x * sc.s, m.y.z),
                   vec3<real>(m.z.x * sc.c + m.z.y * sc.s, m.z.y * sc.c - m.z.x * sc.s, m.z.z));
            sa = col2;
            sl = cross3(o, sa);
        } else {
            r = m;
            sa = z3;
            sl = col2;
            o = o + sl * q[i];
        }
        let ja = sa * qdot[i];
        let jl = sl * qdot[i];
        w = w + ja;
        vo = vo + jl;
        let com = o + mv(r, l.zc);
        let ic = sym_rotated(r, l.zic);
        // SymInertia::rigid.
        let mc = com * l.mass;
        let d = dot3(mc, com);
        let a = S3(ic.d + vec3<real>(d) - mc * com,
                   ic.o - vec3<real>(mc.x * com.y, mc.x * com.z, mc.y * com.z));
        let y = rigid(l.mass, mc, a);
        let h = inertia_times(y, w, vo);
        p1[i] = Pass1(sa, sl, cross3(w, ja), cross3(w, jl) + cross3(vo, ja),
                      cross3(w, h.n) + cross3(vo, h.f), cross3(w, h.f), mc, a);
        orot = r;
        op = o;
    }
    var ut: array<vec3<real>, NJ>;
    var ub: array<vec3<real>, NJ>;
    var dinv: J;
    var u: J;
    var ia = SymI(S3(z3, z3), M3(z3, z3, z3), S3(z3, z3));
    var pa = z3;
    var pl = z3;
    for (var k = 0u; k < NJ; k++) {
        let i = NJ - 1u - k;
        let l = links[i];
        let b = p1[i];
        // τ − τ_d − b q̇ − f sgn q̇ (Chain::net_force).
        var un = tau[i] - tau_d[i];
        if (l.damping != ZERO) {
            un = un - l.damping * qdot[i];
        }
        if (l.friction != ZERO) {
            un = un - l.friction * sgn(qdot[i]);
        }
        let art = inertia_plus(rigid(l.mass, b.mc, b.a), ia);
        let ta = b.pa + pa;
        let tl = b.pl + pl;
        let uu = inertia_times(art, b.sa, b.sl);
        var d: real;
        var ui: real;
        if (l.revolute) {
            d = dot3(b.sa, uu.n) + dot3(b.sl, uu.f);
            ui = un - dot3(b.sa, ta) - dot3(b.sl, tl);
        } else {
            d = dot3(b.sl, uu.f);
            ui = un - dot3(b.sl, tl);
        }
        var armature = l.armature;
        if (INTEGRATOR != 0u) {
            armature = l.armature + extra[i];
        }
        let di = ONE / (d + armature);
        ut[i] = uu.n;
        ub[i] = uu.f;
        dinv[i] = di;
        u[i] = ui;
        if (i > 0u) {
            ia = less_outer(art, uu.n, uu.f, di);
            let x = inertia_times(ia, b.ca, b.cl);
            let kk = ui * di;
            pa = ta + x.n + uu.n * kk;
            pl = tl + x.f + uu.f * kk;
        }
    }
    var aa = z3;
    var al = vec3<real>(ZERO, ZERO, gravity);
    var qddot: J;
    for (var i = 0u; i < NJ; i++) {
        let b = p1[i];
        aa = aa + b.ca;
        al = al + b.cl;
        let qdd = (u[i] - dot3(ut[i], aa) - dot3(ub[i], al)) * dinv[i];
        aa = aa + b.sa * qdd;
        al = al + b.sl * qdd;
        qddot[i] = qdd;
    }
    return qddot;
}

// ---- sim/step.rs: laws, limits, right-hand sides ------------------------------------------

// The gain set's slots per joint: ks (or Kp, λ), β1 (Kd, k), α2 (η), α1 (φ); RISE's ks + 1 and
// e2(0); a stateless law's 1/φ.
struct Law { a: J, b: J, c: J, alpha1: J, ks1: J, inv_phi: J, e2_0: J }

// The reference at one instant.
struct Ref { qd: J, qd_dot: J, tau_d: J }

// The limited τ, ν̇, and (implicitfast's `position` law only, else 0) 1 on each joint whose
// commanded τ is inside its limit (|τ| < L, before the clamp), 0 on a clamped one.
struct Command { tau: J, rate: J, inside: J }

fn clamp_abs(x: real, l: real) -> real {
    let y = select(x, l, x > l);
    return select(y, -l, x < -l);
}

fn unless_winding(rate: real, tau: real, l: real) -> real {
    return select(rate, ZERO, (abs(tau) > l) & (tau * rate > ZERO));
}

// The law's (τ, ν̇) at the measured (q, q̇) with state ν, then the limit (Law::command,
// Limit::apply), and where implicitfast needs it Limit::inside.
fn command(law: Law, r: Ref, q: J, qdot: J, nu: J) -> Command {
    var tau: J;
    var rate: J;
    var inside: J;
    for (var j = 0u; j < NJ; j++) {
        let e1 = r.qd[j] - q[j];
        let e1_dot = r.qd_dot[j] - qdot[j];
        var t: real;
        var rt = ZERO;
        if (KIND == 0u) {
            let e2 = e1_dot + law.alpha1[j] * e1;
            t = law.ks1[j] * (e2 - law.e2_0[j]) + nu[j];
            rt = law.ks1[j] * law.c[j] * e2 + law.b[j] * sgn(e2);
        } else if (KIND == 1u) {
            t = law.a[j] * e1 + law.b[j] * e1_dot;
        } else if (KIND == 4u) {
            t = law.a[j] * e1 - law.b[j] * qdot[j];
        } else {
            let s = e1_dot + law.a[j] * e1;
            if (KIND == 2u) {
                t = law.b[j] * s + law.c[j] * sgn(s);
            } else {
                t = law.b[j] * s + law.c[j] * clamp_abs(s * law.inv_phi[j], ONE);
            }
        }
        if (INTEGRATOR == 2u && KIND == 4u) {
            inside[j] = ONE;
        }
        if (LIMITED) {
            let lim = links[j].limit;
            if (INTEGRATOR == 2u && KIND == 4u) {
                inside[j] = select(ZERO, ONE, abs(t) < lim);
            }
            if (ANTI_WINDUP) {
                rt = unless_winding(rt, t, lim);
            }
            t = clamp_abs(t, lim);
        }
        tau[j] = t;
        rate[j] = rt;
    }
    return Command(tau, rate, inside);
}

// x = [q, q̇, ν].
struct X { q: J, qdot: J, nu: J }

// ẋ under the live law (`Live`) or a held torque (`Held`), and the torque the arm receives.
struct Rate { k: X, tau: J }

fn rhs(law: Law, held: J, r: Ref, x: X) -> Rate {
    var zero: J;
    if (SAMPLED) {
        return Rate(X(x.qdot, forward_dynamics(x.q, x.qdot, held, r.tau_d, zero), zero), held);
    }
    let c = command(law, r, x.q, x.qdot, x.nu);
    return Rate(X(x.qdot, forward_dynamics(x.q, x.qdot, c.tau, r.tau_d, zero), c.rate), c.tau);
}

fn plus(x: X, h: real, k: X) -> X {
    var y = x;
    for (var j = 0u; j < NJ; j++) {
        y.q[j] = x.q[j] + h * k.q[j];
        y.qdot[j] = x.qdot[j] + h * k.qdot[j];
        y.nu[j] = x.nu[j] + h * k.nu[j];
    }
    return y;
}

// Kahan compensations of q, q̇, ν (zero unless KAHAN).
struct Comp { q: J, qdot: J, nu: J }

struct Sum2 { s: real, c: real }

// s + d, compensated with KAHAN.
fn acc(a: Sum2, d: real) -> Sum2 {
    if (!KAHAN) {
        return Sum2(a.s + d, ZERO);
    }
    let y = d - a.c;
    let t = a.s + y;
    return Sum2(t, (t - a.s) - y);
}

// The state after a step, its compensations, and the torque the arm received over the step
// (step.rs's rk4 with torque: the live law's stages averaged; the held torque when SAMPLED).
struct Stepped { x: X, c: Comp, tau: J }

// One classic RK4 step (step.rs's rk4): x + (h/6)(k1 + 2k2 + 2k3 + k4).
fn rk4(law: Law, held: J, r0: Ref, rh: Ref, r1: Ref, x: X, c: Comp) -> Stepped {
    let h = params.step.x;
    let half = params.step.y;
    let s1 = rhs(law, held, r0, x);
    let k1 = s1.k;
    let s2 = rhs(law, held, rh, plus(x, half, k1));
    let k2 = s2.k;
    let s3 = rhs(law, held, rh, plus(x, half, k2));
    let k3 = s3.k;
    let s4 = rhs(law, held, r1, plus(x, h, k3));
    let k4 = s4.k;
    let sixth = params.step.z;
    var y = x;
    var yc = c;
    var tau = held;
    for (var j = 0u; j < NJ; j++) {
        if (METRICS && !SAMPLED) {
            tau[j] = (s1.tau[j] + TWO * s2.tau[j] + TWO * s3.tau[j] + s4.tau[j]) / SIX;
        }
        let q = acc(Sum2(x.q[j], c.q[j]),
                    sixth * (k1.q[j] + TWO * k2.q[j] + TWO * k3.q[j] + k4.q[j]));
        let qd = acc(Sum2(x.qdot[j], c.qdot[j]),
                     sixth * (k1.qdot[j] + TWO * k2.qdot[j] + TWO * k3.qdot[j] + k4.qdot[j]));
        let nu = acc(Sum2(x.nu[j], c.nu[j]),
                     sixth * (k1.nu[j] + TWO * k2.nu[j] + TWO * k3.nu[j] + k4.nu[j]));
        y.q[j] = q.s;
        yc.q[j] = q.c;
        y.qdot[j] = qd.s;
        yc.qdot[j] = qd.c;
        y.nu[j] = nu.s;
        yc.nu[j] = nu.c;
    }
    return Stepped(y, yc, tau);
}

// One step of MuJoCo's semi-implicit Euler (step.rs's semi_implicit, Rhs::implicit_rhs): the
// law once, at the step's start (r0; the held torque when SAMPLED), q̈ from the ABA with
// h·b_j added to joint j's armature, plus h·kv_j where implicitfast's `position` law has
// joint j inside its limit; then q̇' = q̇ + h q̈, q' = q + h q̇' (the new velocity), ν' = ν + h ν̇,
// each through `acc`. The torque is the applied one at the start.
fn semi_implicit(law: Law, held: J, r0: Ref, x: X, c: Comp) -> Stepped {
    let h = params.step.x;
    var tau = held;
    var rate: J;
    var extra: J;
    for (var j = 0u; j < NJ; j++) {
        extra[j] = h * links[j].damping;
    }
    if (!SAMPLED) {
        let cmd = command(law, r0, x.q, x.qdot, x.nu);
        tau = cmd.tau;
        rate = cmd.rate;
        if (INTEGRATOR == 2u && KIND == 4u) {
            for (var j = 0u; j < NJ; j++) {
                extra[j] = extra[j] + h * (law.b[j] * cmd.inside[j]);
            }
        }
    }
    let qddot = forward_dynamics(x.q, x.qdot, tau, r0.tau_d, extra);
    var y = x;
    var yc = c;
    for (var j = 0u; j < NJ; j++) {
        let qd = acc(Sum2(x.qdot[j], c.qdot[j]), h * qddot[j]);
        let q = acc(Sum2(x.q[j], c.q[j]), h * qd.s);
        let nu = acc(Sum2(x.nu[j], c.nu[j]), h * rate[j]);
        y.qdot[j] = qd.s;
        yc.qdot[j] = qd.c;
        y.q[j] = q.s;
        yc.q[j] = q.c;
        y.nu[j] = nu.s;
        yc.nu[j] = nu.c;
    }
    return Stepped(y, yc, tau);
}

struct Sample { held: J, x: X, c: Comp }

// Sample k of a zero-order-hold controller (step.rs's sample): it measures q + n_q and
// q̇ + n_q̇, holds the limited torque, and ν += Ts·ν̇.
fn sample(law: Law, r: Ref, x: X, c: Comp, k: u32, noise_base: u32) -> Sample {
    var qm = x.q;
    var qdot_m = x.qdot;
    if (NOISY) {
        let b = noise_base + 2u * NJ * k;
        for (var j = 0u; j < NJ; j++) {
            qm[j] = x.q[j] + noise[b + j];
            qdot_m[j] = x.qdot[j] + noise[b + NJ + j];
        }
    }
    let cmd = command(law, r, qm, qdot_m, x.nu);
    var y = x;
    var yc = c;
    for (var j = 0u; j < NJ; j++) {
        let nu = acc(Sum2(x.nu[j], c.nu[j]), params.run.z * cmd.rate[j]);
        y.nu[j] = nu.s;
        yc.nu[j] = nu.c;
    }
    return Sample(cmd.tau, y, yc);
}

// ---- the reference ------------------------------------------------------------------------

// q_d and q̇_d at t_n (half = 0) or t_n + h/2 (half = 1), record n of the table, and τ_d of
// plant base `dist_base`.
fn reference(n: u32, half: u32, dist_base: u32) -> Ref {
    var r: Ref;
    let b = (4u * n + 2u * half) * NJ;
    let db = dist_base + (2u * n + half) * NJ;
    for (var j = 0u; j < NJ; j++) {
        r.qd[j] = table[b + j];
        r.qd_dot[j] = table[b + NJ + j];
        if (DISTURBED) {
            r.tau_d[j] = disturbance[db + j];
        } else {
            r.tau_d[j] = ZERO;
        }
    }
    return r;
}

// ---- sim/group/body.rs: the loop, its sums, its state between dispatches ------------------

// The loop between steps: x and its compensation, the held torque, the MRSE sum, whether it
// is alive, and the metric sums (Σ‖τ‖², max |τ_j|, Σ‖Δτ‖₁, max ‖e1‖, τ of the last step).
struct Loop {
    x: X, c: Comp, held: J, tau_prev: J, e2_0: J,
    sum: Sum2, alive: bool, tau_sq: Sum2, peak: real, tv: Sum2, max_e: real,
}

// Reals per closed loop in `state`.
fn state_reals() -> u32 {
    return 9u * NJ + 9u;
}

fn load_j(b: u32) -> J {
    var v: J;
    for (var j = 0u; j < NJ; j++) {
        v[j] = state[b + j];
    }
    return v;
}

fn store_j(b: u32, v: J) {
    for (var j = 0u; j < NJ; j++) {
        state[b + j] = v[j];
    }
}

fn load_loop(i: u32) -> Loop {
    let b = i * state_reals();
    let x = X(load_j(b), load_j(b + NJ), load_j(b + 2u * NJ));
    let c = Comp(load_j(b + 3u * NJ), load_j(b + 4u * NJ), load_j(b + 5u * NJ));
    let s = b + 9u * NJ;
    return Loop(x, c, load_j(b + 6u * NJ), load_j(b + 7u * NJ), load_j(b + 8u * NJ),
                Sum2(state[s], state[s + 1u]), state[s + 2u] > HALF, Sum2(state[s + 3u], state[s + 4u]),
                state[s + 5u], Sum2(state[s + 6u], state[s + 7u]), state[s + 8u]);
}

fn store_loop(i: u32, l: Loop) {
    let b = i * state_reals();
    store_j(b, l.x.q);
    store_j(b + NJ, l.x.qdot);
    store_j(b + 2u * NJ, l.x.nu);
    store_j(b + 3u * NJ, l.c.q);
    store_j(b + 4u * NJ, l.c.qdot);
    store_j(b + 5u * NJ, l.c.nu);
    store_j(b + 6u * NJ, l.held);
    store_j(b + 7u * NJ, l.tau_prev);
    store_j(b + 8u * NJ, l.e2_0);
    let s = b + 9u * NJ;
    state[s] = l.sum.s;
    state[s + 1u] = l.sum.c;
    state[s + 2u] = select(ZERO, ONE, l.alive);
    state[s + 3u] = l.tau_sq.s;
    state[s + 4u] = l.tau_sq.c;
    state[s + 5u] = l.peak;
    state[s + 6u] = l.tv.s;
    state[s + 7u] = l.tv.c;
    state[s + 8u] = l.max_e;
}

// Gain set g's law (rise_laws, static_laws of group/mod.rs), e2(0) from what the controller
// measures at t = 0.
fn law_of(g: u32, r0: Ref, noise_base: u32) -> Law {
    var law: Law;
    let b = g * 4u * NJ;
    for (var j = 0u; j < NJ; j++) {
        law.a[j] = gains[b + j];
        law.b[j] = gains[b + NJ + j];
        law.c[j] = gains[b + 2u * NJ + j];
        law.alpha1[j] = gains[b + 3u * NJ + j];
        law.ks1[j] = law.a[j] + ONE;
        law.inv_phi[j] = ONE / law.alpha1[j];
        var qm = q0[j];
        var qdot_m = qdot0[j];
        if (NOISY) {
            qm = qm + noise[noise_base + j];
            qdot_m = qdot_m + noise[noise_base + NJ + j];
        }
        if (KIND == 0u) {
            let e1 = r0.qd[j] - qm;
            let e1_dot = r0.qd_dot[j] - qdot_m;
            law.e2_0[j] = e1_dot + law.alpha1[j] * e1;
        } else {
            law.e2_0[j] = ZERO;
        }
    }
    return law;
}

// The loop at t = 0: x(0), and the first sample of a sampled controller.
fn start(law: Law, r0: Ref, noise_base: u32) -> Loop {
    var zero: J;
    let x = X(q0, qdot0, zero);
    let c = Comp(zero, zero, zero);
    var l = Loop(x, c, zero, zero, law.e2_0, Sum2(ZERO, ZERO), true, Sum2(ZERO, ZERO), ZERO,
                 Sum2(ZERO, ZERO), ZERO);
    if (SAMPLED) {
        let s = sample(law, r0, x, c, 0u, noise_base);
        l.held = s.held;
        l.x = s.x;
        l.c = s.c;
    }
    return l;
}

fn max_of(a: real, b: real) -> real {
    return select(a, b, b > a);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn closed_loop_chain(@builtin(workgroup_id) wid: vec3<u32>,
                     @builtin(local_invocation_index) lid: u32) {
    let m = wid.x / segment.groups_per_plant;
    load_plant(m, lid);
    workgroupBarrier();
    let g = (wid.x % segment.groups_per_plant) * WORKGROUP_SIZE + lid;
    if (g >= segment.gain_count) {
        return;
    }
    let i_loop = m * segment.gain_count + g;
    let noise_base = m * counts.noise_samples * 2u * NJ;
    let dist_base = m * segment.table_len * 2u * NJ;
    let law = law_of(g, reference(0u, 0u, dist_base), noise_base);
    var l: Loop;
    if (segment.first == 1u) {
        // Record 0 is t = 0 on the first dispatch (table_step0 = 0).
        l = start(law, reference(0u, 0u, dist_base), noise_base);
    } else {
        l = load_loop(i_loop);
    }
    var law_e = law;
    law_e.e2_0 = l.e2_0;
    let bound = params.step.w;
    let n0 = segment.step0 - segment.table_step0;
    var r0 = reference(n0, 0u, dist_base);
    for (var k = 0u; k < segment.steps && l.alive; k++) {
        let i = segment.step0 + k;
        let rh = reference(n0 + k, 1u, dist_base);
        let r1 = reference(n0 + k + 1u, 0u, dist_base);
        var st: Stepped;
        if (INTEGRATOR == 0u) {
            st = rk4(law_e, l.held, r0, rh, r1, l.x, l.c);
        } else {
            st = semi_implicit(law_e, l.held, r0, l.x, l.c);
        }
        var x = st.x;
        var c = st.c;
        if (SAMPLED) {
            if ((i + 1u) % counts.sample_steps == 0u) {
                let s = sample(law_e, r1, x, c, (i + 1u) / counts.sample_steps, noise_base);
                l.held = s.held;
                x = s.x;
                c = s.c;
            }
        }
        // ‖e1(t_{i+1})‖ (tracking_error_norm).
        var e = r1.qd[0] - x.q[0];
        var ss = e * e;
        for (var j = 1u; j < NJ; j++) {
            e = r1.qd[j] - x.q[j];
            ss = ss + e * e;
        }
        let norm = sqrt(ss);
        if (METRICS) {
            let tau = st.tau;
            var sq = tau[0] * tau[0];
            var pk = abs(tau[0]);
            var l1 = abs(tau[0] - l.tau_prev[0]);
            for (var j = 1u; j < NJ; j++) {
                sq = sq + tau[j] * tau[j];
                pk = max_of(pk, abs(tau[j]));
                l1 = l1 + abs(tau[j] - l.tau_prev[j]);
            }
            l.tau_sq = acc(l.tau_sq, sq);
            l.peak = max_of(l.peak, pk);
            if (i > 0u) {
                l.tv = acc(l.tv, l1);
            }
            l.tau_prev = tau;
            l.max_e = max_of(l.max_e, norm);
        }
        var ok = true;
        for (var j = 0u; j < NJ; j++) {
            ok = ok & (abs(x.q[j]) <= bound) & (abs(x.qdot[j]) <= bound) & (abs(x.nu[j]) <= bound);
        }
        l.alive = ok;
        if (ok) {
            l.sum = acc(l.sum, norm);
        }
        l.x = x;
        l.c = c;
        r0 = r1;
    }
    if (segment.last == 0u) {
        store_loop(i_loop, l);
        return;
    }
    // The fitness and the five metrics; −1 marks a diverged run (+∞ on the host).
    let n = params.run.x;
    let v = l.sum.s / n;
    let m1 = -ONE;
    var values = array<real, 5>(v, m1, m1, m1, m1);
    var cost = v;
    if (METRICS) {
        let rms = sqrt(l.tau_sq.s / n);
        let tv = l.tv.s * params.run.y;
        values = array<real, 5>(v, rms, l.peak, tv, l.max_e);
        let w = params.weights;
        cost = w.x * v + w.y * rms + w.z * tv;
    }
    let ok = l.alive;
    fitness[i_loop] = select(m1, cost, ok);
    if (METRICS) {
        for (var k = 0u; k < 5u; k++) {
            fitness[counts.total_loops + 5u * i_loop + k] = select(m1, values[k], ok);
        }
    }
}
