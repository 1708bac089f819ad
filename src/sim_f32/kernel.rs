//! The twin of `shaders/closed_loop.wgsl`, function for function and in the same order: the
//! closed loop in the deviation form (e1, ė1, μ carried as deviations from the reference,
//! whose tables the host computes in f64), RK4 with the reference's stage defects, Kahan
//! accumulation, the divergence test and the MRSE sum. A `lane` of the shader is a
//! [`Lane`] here: W closed loops, each with exactly the arithmetic of one shader lane.
//!
//! Where the shader multiplies or adds a scalar and a lane as `s * x`, this writes `x * s`:
//! IEEE addition and multiplication commute exactly, so the bits are the same. (A difference
//! `s − x` is written `splat(s) − x`.)
//!
//! What the shader reads from its buffers comes in [`Inputs`]: the same packed records
//! (`table`, `tau_nom_table`, `plants`, `noise`), rounded from the same f64 values.

use super::lanes::{select, sin_cos, Lane};
use crate::sim::records;

pub(super) const ZERO: f32 = 0.0;
pub(super) const HALF: f32 = 0.5;
pub(super) const ONE: f32 = 1.0;
pub(super) const TWO: f32 = 2.0;
pub(super) const SIX: f32 = 6.0;

/// `vec3<real>`: reference data, the same for every loop.
pub(super) type V3 = [f32; 3];

/// `Params`: dt, divergence bound, 1/N, and dt/6 in two parts.
#[derive(Clone, Copy, Debug)]
pub(super) struct Params {
    pub h: f32,
    pub bound: f32,
    pub inv_n: f32,
    pub sixth: [f32; 2],
}

/// `PlantParams`, as the shader's five vec4 hold them.
#[derive(Clone, Copy, Debug)]
pub(super) struct PlantParams {
    pub d1234: [f32; 4],
    pub d56_gc12: [f32; 4],
    pub gc3_tau0: [f32; 4],
    pub e1_0: [f32; 4],
    pub e1_dot_0: [f32; 4],
}

impl PlantParams {
    /// From one plant's record (`sim::tables::plant_params`), rounded to f32.
    pub fn from_record(r: &records::PlantParams) -> PlantParams {
        let v = |x: [f64; 4]| x.map(|x| x as f32);
        PlantParams {
            d1234: v(r.d1234),
            d56_gc12: v(r.d56_gc12),
            gc3_tau0: v(r.gc3_tau0),
            e1_0: v(r.e1_0),
            e1_dot_0: v(r.e1_dot_0),
        }
    }
    pub fn tau0(&self) -> V3 {
        [self.gc3_tau0[1], self.gc3_tau0[2], self.gc3_tau0[3]]
    }
}

pub(super) use crate::sim::tables::{RECORD, TAU_NOM_RECORD};

/// What one invocation reads: its plant, the reference table (from step `table_step0`) and
/// its plant's τ_nom records over the same steps.
pub(super) struct Inputs<'a> {
    pub params: Params,
    pub plant: PlantParams,
    /// RECORD vec4 per step, flattened.
    pub table: &'a [f32],
    /// TAU_NOM_RECORD vec4 per step of this plant, flattened.
    pub tau_nom: &'a [f32],
}

impl Inputs<'_> {
    #[inline(always)]
    fn vec4(&self, i: usize) -> [f32; 4] {
        let t = &self.table[4 * i..4 * i + 4];
        [t[0], t[1], t[2], t[3]]
    }
    #[inline(always)]
    fn tau_nom_vec4(&self, i: usize) -> [f32; 4] {
        let t = &self.tau_nom[4 * i..4 * i + 4];
        [t[0], t[1], t[2], t[3]]
    }
}

/// sin and cos of q_d at one stage time.
#[derive(Clone, Copy)]
pub(super) struct RefTrig {
    pub s: V3,
    pub c: V3,
}

/// The reference at one node t_n.
#[derive(Clone, Copy)]
pub(super) struct Node {
    pub qd_dot: V3,
    pub qd_ddot: V3,
    pub trig: RefTrig,
}

/// Four vec3 from three vec4 (a, b, c in xyz, d in the w's).
struct Vec3x4 {
    a: V3,
    b: V3,
    c: V3,
    d: V3,
}

#[inline(always)]
fn vec3x4(t: &Inputs, i: usize) -> Vec3x4 {
    let (x, y, z) = (t.vec4(i), t.vec4(i + 1), t.vec4(i + 2));
    Vec3x4 {
        a: [x[0], x[1], x[2]],
        b: [y[0], y[1], y[2]],
        c: [z[0], z[1], z[2]],
        d: [x[3], y[3], z[3]],
    }
}

/// Record n's node t_n.
#[inline(always)]
pub(super) fn node_at(t: &Inputs, n: usize) -> Node {
    let v = vec3x4(t, RECORD * n);
    Node {
        qd_dot: v.d,
        qd_ddot: v.c,
        trig: RefTrig { s: v.a, c: v.b },
    }
}

/// The reference over one RK4 step (see the shader).
#[derive(Clone, Copy)]
pub(super) struct StepReference {
    pub qd_dot0: V3,
    pub qd_doth: V3,
    pub qd_dot1: V3,
    pub qd_ddot0: V3,
    pub qd_ddoth: V3,
    pub qd_ddot1: V3,
    pub trig0: RefTrig,
    pub trigh: RefTrig,
    pub trig1: RefTrig,
    pub dtau_nom_h: V3,
    pub dtau_nom_1: V3,
    pub de2: V3,
    pub de3: V3,
    pub de4: V3,
    pub de5: V3,
    pub dd2: V3,
    pub dd3: V3,
    pub dd4: V3,
    pub dd5: V3,
    pub qd1: V3,
    pub tau_nom1: V3,
    pub node1: Node,
}

#[inline(always)]
fn v3(f: impl Fn(usize) -> f32) -> V3 {
    [f(0), f(1), f(2)]
}

/// Step n, given its first node: the shader's `step_reference`, the same operations.
#[inline(always)]
pub(super) fn step_reference(t: &Inputs, n: usize, node0: &Node) -> StepReference {
    let b = RECORD * n;
    let half = vec3x4(t, b + 3);
    let d = vec3x4(t, b + 6);
    let q = t.vec4(b + 9);
    let qd1 = [q[0], q[1], q[2]];
    let node1 = node_at(t, n + 1);
    let h = t.params.h;
    let hh = HALF * h;
    let de3 = v3(|j| d.a[j] + hh * (node0.qd_dot[j] - half.d[j]));
    let de4 = v3(|j| {
        d.b[j] + h * ((node0.qd_dot[j] + 4.0 * half.d[j] + node1.qd_dot[j]) / SIX - half.d[j])
    });
    let dd3 = v3(|j| d.c[j] + hh * (node0.qd_ddot[j] - half.c[j]));
    let dd4 = v3(|j| {
        d.d[j] + h * ((node0.qd_ddot[j] + 4.0 * half.c[j] + node1.qd_ddot[j]) / SIX - half.c[j])
    });
    let p = TAU_NOM_RECORD * n;
    let t0 = t.tau_nom_vec4(p);
    let t1 = t.tau_nom_vec4(p + 1);
    let t2 = t.tau_nom_vec4(p + 2)[0];
    StepReference {
        qd_dot0: node0.qd_dot,
        qd_doth: half.d,
        qd_dot1: node1.qd_dot,
        qd_ddot0: node0.qd_ddot,
        qd_ddoth: half.c,
        qd_ddot1: node1.qd_ddot,
        trig0: node0.trig,
        trigh: RefTrig {
            s: half.a,
            c: half.b,
        },
        trig1: node1.trig,
        dtau_nom_h: [t0[0], t0[1], t0[2]],
        dtau_nom_1: [t1[0], t1[1], t1[2]],
        de2: d.a,
        de3,
        de4,
        de5: d.b,
        dd2: d.c,
        dd3,
        dd4,
        dd5: d.d,
        qd1,
        tau_nom1: [t0[3], t1[3], t2],
        node1,
    }
}

/// τ_nom(t_n) of record n (the third vec4's y, z, w).
#[inline(always)]
pub(super) fn tau_nom_at(t: &Inputs, n: usize) -> V3 {
    let v = t.tau_nom_vec4(TAU_NOM_RECORD * n + 2);
    [v[1], v[2], v[3]]
}

/// A joint-space vector of lanes.
#[derive(Clone, Copy)]
pub(super) struct J3<L: Lane> {
    pub x: L,
    pub y: L,
    pub z: L,
}

/// The same vector in every lane.
#[inline(always)]
pub(super) fn j3<L: Lane>(v: V3) -> J3<L> {
    J3 {
        x: L::splat(v[0]),
        y: L::splat(v[1]),
        z: L::splat(v[2]),
    }
}
#[inline(always)]
pub(super) fn add<L: Lane>(a: J3<L>, b: J3<L>) -> J3<L> {
    J3 {
        x: a.x + b.x,
        y: a.y + b.y,
        z: a.z + b.z,
    }
}
#[inline(always)]
pub(super) fn sub<L: Lane>(a: J3<L>, b: J3<L>) -> J3<L> {
    J3 {
        x: a.x - b.x,
        y: a.y - b.y,
        z: a.z - b.z,
    }
}
#[inline(always)]
pub(super) fn ref_sub<L: Lane>(a: V3, b: J3<L>) -> J3<L> {
    J3 {
        x: L::splat(a[0]) - b.x,
        y: L::splat(a[1]) - b.y,
        z: L::splat(a[2]) - b.z,
    }
}
#[inline(always)]
pub(super) fn ref_add<L: Lane>(a: V3, b: J3<L>) -> J3<L> {
    J3 {
        x: b.x + a[0],
        y: b.y + a[1],
        z: b.z + a[2],
    }
}
#[inline(always)]
pub(super) fn sub_ref<L: Lane>(a: J3<L>, b: V3) -> J3<L> {
    J3 {
        x: a.x - b[0],
        y: a.y - b[1],
        z: a.z - b[2],
    }
}
#[inline(always)]
pub(super) fn scale<L: Lane>(c: L, a: J3<L>) -> J3<L> {
    J3 {
        x: c * a.x,
        y: c * a.y,
        z: c * a.z,
    }
}

// ---- model/robot.rs ---------------------------------------------------------------------

#[derive(Clone, Copy)]
struct Trig<L: Lane> {
    s2: L,
    c2: L,
    s3: L,
    c3: L,
    s23: L,
    c23: L,
}

struct Inertia<L: Lane> {
    m11: L,
    m12: L,
    m13: L,
    m22: L,
    m23: L,
    m33: L,
}

#[inline(always)]
fn inertia<L: Lane>(p: &PlantParams, t: &Trig<L>) -> Inertia<L> {
    let [d1, d2, d3, d4] = p.d1234;
    let [d5, d6, _, _] = p.d56_gc12;
    Inertia {
        m11: t.c2 * (TWO * d4) + TWO * (d1 + d2 + d3) + t.c23 * (TWO * d5) + t.c3 * (TWO * d6),
        m12: t.c2 * d4 + TWO * (d2 + d3) + t.c23 * d5 + t.c3 * (TWO * d6),
        m13: t.c23 * d5 + TWO * d3 + t.c3 * d6,
        m22: t.c3 * (TWO * d6) + TWO * (d2 + d3),
        m23: t.c3 * d6 + TWO * d3,
        m33: L::splat(TWO * d3),
    }
}

/// C(q, q̇) q̇ with the shader's grouping.
#[inline(always)]
fn coriolis_times_qdot<L: Lane>(p: &PlantParams, t: &Trig<L>, w: J3<L>) -> J3<L> {
    let d4 = p.d1234[3];
    let [d5, d6, _, _] = p.d56_gc12;
    let a = t.s2 * d4;
    let b = t.s23 * d5;
    let d = t.s3 * d6;
    let w12 = w.x + w.y;
    let w123 = w12 + w.z;
    let pp = d * (w.z * (w12 + w123));
    let w11 = w.x * w.x;
    J3 {
        x: -(a * (w.y * (w.x + w12)) + b * ((w.y + w.z) * (w.x + w123)) + pp),
        y: (a + b) * w11 - pp,
        z: b * w11 + d * (w12 * w12),
    }
}

#[inline(always)]
fn solve_inertia<L: Lane>(m: &Inertia<L>, b: J3<L>) -> J3<L> {
    let a11 = m.m22 * m.m33 - m.m23 * m.m23;
    let a12 = m.m13 * m.m23 - m.m12 * m.m33;
    let a13 = m.m12 * m.m23 - m.m13 * m.m22;
    let a22 = m.m11 * m.m33 - m.m13 * m.m13;
    let a23 = m.m12 * m.m13 - m.m11 * m.m23;
    let a33 = m.m11 * m.m22 - m.m12 * m.m12;
    let inv_det = L::splat(ONE) / (m.m11 * a11 + m.m12 * a12 + m.m13 * a13);
    J3 {
        x: (a11 * b.x + a12 * b.y + a13 * b.z) * inv_det,
        y: (a12 * b.x + a22 * b.y + a23 * b.z) * inv_det,
        z: (a13 * b.x + a23 * b.y + a33 * b.z) * inv_det,
    }
}

// ---- the dynamics as deviations from the reference ---------------------------------------

#[derive(Clone, Copy)]
struct SinVers<L: Lane> {
    s: L,
    v: L,
}

#[inline(always)]
fn sin_vers<L: Lane>(e: L) -> SinVers<L> {
    let h = sin_cos(e * HALF);
    SinVers {
        s: h.s * TWO * h.c,
        v: h.s * TWO * h.s,
    }
}

#[inline(always)]
fn sin_vers_sum<L: Lane>(a: SinVers<L>, b: SinVers<L>) -> SinVers<L> {
    SinVers {
        s: a.s + b.s - a.s * b.v - a.v * b.s,
        v: a.v + b.v - a.v * b.v + a.s * b.s,
    }
}

#[inline(always)]
fn sin_drop<L: Lane>(sa: f32, ca: f32, e: SinVers<L>) -> L {
    e.v * -sa - e.s * ca
}
#[inline(always)]
fn cos_drop<L: Lane>(sa: f32, ca: f32, e: SinVers<L>) -> L {
    e.s * sa - e.v * ca
}

struct RefAngles {
    s2: f32,
    c2: f32,
    s3: f32,
    c3: f32,
    s23: f32,
    c23: f32,
    s1: f32,
    c1: f32,
    s12: f32,
    c12: f32,
    s123: f32,
    c123: f32,
}

#[inline(always)]
fn ref_angles(r: &RefTrig) -> RefAngles {
    let (s, c) = (r.s, r.c);
    let s12 = s[0] * c[1] + c[0] * s[1];
    let c12 = c[0] * c[1] - s[0] * s[1];
    RefAngles {
        s2: s[1],
        c2: c[1],
        s3: s[2],
        c3: c[2],
        s23: s[1] * c[2] + c[1] * s[2],
        c23: c[1] * c[2] - s[1] * s[2],
        s1: s[0],
        c1: c[0],
        s12,
        c12,
        s123: s12 * c[2] + c12 * s[2],
        c123: c12 * c[2] - s12 * s[2],
    }
}

struct Kinematics<L: Lane> {
    t: Trig<L>,
    td: Trig<L>,
    dt: Trig<L>,
    dg: J3<L>,
}

#[inline(always)]
fn kinematics<L: Lane>(p: &PlantParams, r: &RefTrig, e1: J3<L>) -> Kinematics<L> {
    let a = ref_angles(r);
    let e_1 = sin_vers(e1.x);
    let e_2 = sin_vers(e1.y);
    let e_3 = sin_vers(e1.z);
    let e_23 = sin_vers_sum(e_2, e_3);
    let e_12 = sin_vers_sum(e_1, e_2);
    let e_123 = sin_vers_sum(e_12, e_3);
    let l = L::splat;
    let td = Trig {
        s2: l(a.s2),
        c2: l(a.c2),
        s3: l(a.s3),
        c3: l(a.c3),
        s23: l(a.s23),
        c23: l(a.c23),
    };
    let dt = Trig {
        s2: sin_drop(a.s2, a.c2, e_2),
        c2: cos_drop(a.s2, a.c2, e_2),
        s3: sin_drop(a.s3, a.c3, e_3),
        c3: cos_drop(a.s3, a.c3, e_3),
        s23: sin_drop(a.s23, a.c23, e_23),
        c23: cos_drop(a.s23, a.c23, e_23),
    };
    let t = Trig {
        s2: dt.s2 + a.s2,
        c2: dt.c2 + a.c2,
        s3: dt.s3 + a.s3,
        c3: dt.c3 + a.c3,
        s23: dt.s23 + a.s23,
        c23: dt.c23 + a.c23,
    };
    let dc1 = cos_drop(a.s1, a.c1, e_1);
    let dc12 = cos_drop(a.s12, a.c12, e_12);
    let dc123 = cos_drop(a.s123, a.c123, e_123);
    let [_, _, gc1, gc2] = p.d56_gc12;
    let gc3 = p.gc3_tau0[0];
    let dg = J3 {
        x: dc1 * gc1 + dc12 * gc2 + dc123 * gc3,
        y: dc12 * gc2 + dc123 * gc3,
        z: dc123 * gc3,
    };
    Kinematics { t, td, dt, dg }
}

/// [M(q) − M(q_d)] v with the shader's grouping.
#[inline(always)]
fn inertia_change_times<L: Lane>(p: &PlantParams, dt: &Trig<L>, v: V3) -> J3<L> {
    let d4 = p.d1234[3];
    let [d5, d6, _, _] = p.d56_gc12;
    let s = TWO * v[0] + v[1];
    let w = s + v[1] + v[2];
    let u2x = d4 * s;
    let u2y = d4 * v[0];
    let u23x = d5 * (s + v[2]);
    let u23y = d5 * v[0];
    let u3x = d6 * w;
    let u3z = d6 * (v[0] + v[1]);
    J3 {
        x: dt.c2 * u2x + dt.c23 * u23x + dt.c3 * u3x,
        y: dt.c2 * u2y + dt.c23 * u23y + dt.c3 * u3x,
        z: dt.c23 * u23y + dt.c3 * u3z,
    }
}

/// ë1 = q̈_d − q̈ from eq. (1), every term a change from the reference's inverse dynamics.
#[inline(always)]
fn error_dynamics<L: Lane>(
    p: &PlantParams,
    k: &Kinematics<L>,
    qdot: J3<L>,
    qd_dot: V3,
    qd_ddot: V3,
    tau_minus_nom: J3<L>,
) -> J3<L> {
    let dcq = sub(
        coriolis_times_qdot(p, &k.t, qdot),
        coriolis_times_qdot(p, &k.td, j3(qd_dot)),
    );
    let b = sub(
        add(add(inertia_change_times(p, &k.dt, qd_ddot), dcq), k.dg),
        tau_minus_nom,
    );
    solve_inertia(&inertia(p, &k.t), b)
}

// ---- model/rise.rs ----------------------------------------------------------------------

#[derive(Clone, Copy)]
pub(super) struct RiseLaw<L: Lane> {
    pub ks1: L,
    pub alpha1: L,
    pub alpha2: L,
    pub beta1: L,
    pub e2_0: J3<L>,
}

/// b·sgn(x) (sgn 0 = 0, NaN too), by selects.
#[inline(always)]
pub(super) fn times_sgn<L: Lane>(b: L, x: L) -> L {
    let z = L::splat(ZERO);
    select(select(z, b, x.gt(z)), -b, x.lt(z))
}

/// τ − τ_nom = (ks+1) e2 + μ.
#[inline(always)]
pub(super) fn torque<L: Lane>(law: &RiseLaw<L>, e2: J3<L>, mu: J3<L>) -> J3<L> {
    add(scale(law.ks1, e2), mu)
}

#[inline(always)]
pub(super) fn nu_dot<L: Lane>(law: &RiseLaw<L>, e2: J3<L>) -> J3<L> {
    let ka = law.ks1 * law.alpha2;
    J3 {
        x: ka * e2.x + times_sgn(law.beta1, e2.x),
        y: ka * e2.y + times_sgn(law.beta1, e2.y),
        z: ka * e2.z + times_sgn(law.beta1, e2.z),
    }
}

// ---- sim/step.rs ---------------------------------------------------------------------------

/// x = [q, q̇, ν] at an RK4 stage, as (e1, ė1, μ) plus q̇ itself.
#[derive(Clone, Copy)]
pub(super) struct Stage<L: Lane> {
    pub qdot: J3<L>,
    pub e1: J3<L>,
    pub e1_dot: J3<L>,
    pub mu: J3<L>,
}

/// ẋ carried as (ė1, ë1, ν̇).
#[derive(Clone, Copy)]
pub(super) struct Rate<L: Lane> {
    pub e1_dot: J3<L>,
    pub e1_ddot: J3<L>,
    pub nu: J3<L>,
}

#[inline(always)]
fn closed_loop_rhs<L: Lane>(
    p: &PlantParams,
    law: &RiseLaw<L>,
    r: &RefTrig,
    qd_dot: V3,
    qd_ddot: V3,
    x: &Stage<L>,
) -> Rate<L> {
    let e2 = add(x.e1_dot, scale(law.alpha1, x.e1));
    let tau = torque(law, e2, x.mu);
    let e1_ddot = error_dynamics(p, &kinematics(p, r, x.e1), x.qdot, qd_dot, qd_ddot, tau);
    Rate {
        e1_dot: x.e1_dot,
        e1_ddot,
        nu: nu_dot(law, e2),
    }
}

/// The arm's dynamics at a stage, given τ − τ_nom there (for the real-arm twin).
#[inline(always)]
pub(super) fn dynamics_rate<L: Lane>(
    p: &PlantParams,
    r: &RefTrig,
    qd_dot: V3,
    qd_ddot: V3,
    tau: J3<L>,
    nu: J3<L>,
    x: &Stage<L>,
) -> Rate<L> {
    let e1_ddot = error_dynamics(p, &kinematics(p, r, x.e1), x.qdot, qd_dot, qd_ddot, tau);
    Rate {
        e1_dot: x.e1_dot,
        e1_ddot,
        nu,
    }
}

/// Change of the stored deviations over c·h at rate k, with the reference's stage defects.
#[derive(Clone, Copy)]
pub(super) struct Increment<L: Lane> {
    pub e1: J3<L>,
    pub e1_dot: J3<L>,
    pub mu: J3<L>,
}

#[inline(always)]
pub(super) fn increment<L: Lane>(
    ch: f32,
    k: &Rate<L>,
    de: V3,
    dd: V3,
    dtau_nom: V3,
) -> Increment<L> {
    let c = L::splat(ch);
    Increment {
        e1: ref_add(de, scale(c, k.e1_dot)),
        e1_dot: ref_add(dd, scale(c, k.e1_ddot)),
        mu: sub_ref(scale(c, k.nu), dtau_nom),
    }
}

/// The stage x + d, at a time where the reference velocity is qd_dot.
#[inline(always)]
pub(super) fn stage<L: Lane>(x: &Stage<L>, d: &Increment<L>, qd_dot: V3) -> Stage<L> {
    let e1_dot = add(x.e1_dot, d.e1_dot);
    Stage {
        qdot: ref_sub(qd_dot, e1_dot),
        e1: add(x.e1, d.e1),
        e1_dot,
        mu: add(x.mu, d.mu),
    }
}

#[inline(always)]
fn rk4_sum<L: Lane>(k1: L, k2: L, k3: L, k4: L) -> L {
    k1 + k2 * TWO + k3 * TWO + k4
}
#[inline(always)]
pub(super) fn rk4_sum3<L: Lane>(k1: J3<L>, k2: J3<L>, k3: J3<L>, k4: J3<L>) -> J3<L> {
    J3 {
        x: rk4_sum(k1.x, k2.x, k3.x, k4.x),
        y: rk4_sum(k1.y, k2.y, k3.y, k4.y),
        z: rk4_sum(k1.z, k2.z, k3.z, k4.z),
    }
}

/// The update x + (h/6)(k1 + 2·k2 + 2·k3 + k4), with h/6's rounding error added back to μ.
#[inline(always)]
pub(super) fn rk4_update<L: Lane>(
    r: &StepReference,
    k1: &Rate<L>,
    k2: &Rate<L>,
    k3: &Rate<L>,
    k4: &Rate<L>,
    sixth: [f32; 2],
) -> Increment<L> {
    let k = Rate {
        e1_dot: rk4_sum3(k1.e1_dot, k2.e1_dot, k3.e1_dot, k4.e1_dot),
        e1_ddot: rk4_sum3(k1.e1_ddot, k2.e1_ddot, k3.e1_ddot, k4.e1_ddot),
        nu: rk4_sum3(k1.nu, k2.nu, k3.nu, k4.nu),
    };
    let d = increment(sixth[0], &k, r.de5, r.dd5, r.dtau_nom_1);
    Increment {
        e1: d.e1,
        e1_dot: d.e1_dot,
        mu: add(d.mu, scale(L::splat(sixth[1]), k.nu)),
    }
}

#[inline(always)]
fn rk4_step<L: Lane>(
    p: &PlantParams,
    law: &RiseLaw<L>,
    r: &StepReference,
    x: &Stage<L>,
    h: f32,
    sixth: [f32; 2],
) -> Increment<L> {
    let hh = HALF * h;
    let k1 = closed_loop_rhs(p, law, &r.trig0, r.qd_dot0, r.qd_ddot0, x);
    let x2 = stage(
        x,
        &increment(hh, &k1, r.de2, r.dd2, r.dtau_nom_h),
        r.qd_doth,
    );
    let k2 = closed_loop_rhs(p, law, &r.trigh, r.qd_doth, r.qd_ddoth, &x2);
    let x3 = stage(
        x,
        &increment(hh, &k2, r.de3, r.dd3, r.dtau_nom_h),
        r.qd_doth,
    );
    let k3 = closed_loop_rhs(p, law, &r.trigh, r.qd_doth, r.qd_ddoth, &x3);
    let x4 = stage(x, &increment(h, &k3, r.de4, r.dd4, r.dtau_nom_1), r.qd_dot1);
    let k4 = closed_loop_rhs(p, law, &r.trig1, r.qd_dot1, r.qd_ddot1, &x4);
    rk4_update(r, &k1, &k2, &k3, &k4, sixth)
}

/// Compensated (Kahan) accumulation: x += d, carrying the rounding error in c.
#[derive(Clone, Copy)]
pub(super) struct Acc<L: Lane> {
    pub x: J3<L>,
    pub c: J3<L>,
}

#[inline(always)]
pub(super) fn accumulate<L: Lane>(s: Acc<L>, d: J3<L>) -> Acc<L> {
    let y = sub(d, s.c);
    let t = add(s.x, y);
    Acc {
        x: t,
        c: sub(sub(t, s.x), y),
    }
}

#[inline(always)]
fn within<L: Lane>(x: J3<L>, b: L) -> L::Mask {
    x.x.abs().le(b) & x.y.abs().le(b) & x.z.abs().le(b)
}

/// The divergence test of `sim::group`, on q, q̇ and ν.
#[inline(always)]
pub(super) fn within_bound<L: Lane>(q: J3<L>, qdot: J3<L>, nu: J3<L>, bound: f32) -> L::Mask {
    let b = L::splat(bound);
    within(q, b) & within(qdot, b) & within(nu, b)
}

/// The loops between steps: e1, ė1, μ with their compensations, the MRSE sum and its
/// compensation, alive (1) or not (0), and e2(0).
#[derive(Clone, Copy)]
pub(super) struct Loop<L: Lane> {
    pub e1: Acc<L>,
    pub e1_dot: Acc<L>,
    pub mu: Acc<L>,
    pub sum: L,
    pub comp: L,
    pub alive: L,
    pub e2_0: J3<L>,
}

/// The gain sets of the lanes: ks, β1, α2 and α1 (or a stateless law's gains in these slots).
#[derive(Clone, Copy)]
pub(super) struct GainLanes<L: Lane> {
    pub ks: L,
    pub beta1: L,
    pub alpha2: L,
    pub alpha1: L,
}

/// e1(0) and ė1(0) in every lane, their compensations zero.
#[inline(always)]
pub(super) fn initial_errors<L: Lane>(p: &PlantParams) -> (Acc<L>, Acc<L>) {
    let zero = j3([ZERO; 3]);
    let e1 = Acc {
        x: j3([p.e1_0[0], p.e1_0[1], p.e1_0[2]]),
        c: zero,
    };
    let e1_dot = Acc {
        x: j3([p.e1_dot_0[0], p.e1_dot_0[1], p.e1_dot_0[2]]),
        c: zero,
    };
    (e1, e1_dot)
}

/// The lanes' loops at t = 0 (`load_loop` with segment.first = 1).
#[inline(always)]
pub(super) fn start_loop<L: Lane>(p: &PlantParams, g: &GainLanes<L>) -> Loop<L> {
    let zero = j3([ZERO; 3]);
    let (e1, e1_dot) = initial_errors(p);
    let e2_0 = add(e1_dot.x, scale(g.alpha1, e1.x));
    let mu = Acc {
        x: sub_ref(scale(-(g.ks + ONE), e2_0), p.tau0()),
        c: zero,
    };
    let l = L::splat;
    Loop {
        e1,
        e1_dot,
        mu,
        sum: l(ZERO),
        comp: l(ZERO),
        alive: l(ONE),
        e2_0,
    }
}

/// The lanes' fitness after the last step (`store_loop` with segment.last = 1): the MRSE, or
/// −1 for a run that left the bound.
#[inline(always)]
pub(super) fn fitness<L: Lane>(params: &Params, s: &Loop<L>) -> L {
    select(
        L::splat(-ONE),
        s.sum * params.inv_n,
        s.alive.gt(L::splat(HALF)),
    )
}

#[inline(always)]
pub(super) fn rise_law<L: Lane>(g: &GainLanes<L>, s: &Loop<L>) -> RiseLaw<L> {
    RiseLaw {
        ks1: g.ks + ONE,
        alpha1: g.alpha1,
        alpha2: g.alpha2,
        beta1: g.beta1,
        e2_0: s.e2_0,
    }
}

/// ‖v‖.
#[inline(always)]
pub(super) fn norm<L: Lane>(v: J3<L>) -> L {
    (v.x * v.x + v.y * v.y + v.z * v.z).sqrt()
}

/// One RK4 step, the divergence test, and the step's MRSE term.
#[inline(always)]
pub(super) fn advance<L: Lane>(
    t: &Inputs,
    law: &RiseLaw<L>,
    s: &Loop<L>,
    r: &StepReference,
) -> Loop<L> {
    let h = t.params.h;
    let x = Stage {
        qdot: ref_sub(r.qd_dot0, s.e1_dot.x),
        e1: s.e1.x,
        e1_dot: s.e1_dot.x,
        mu: s.mu.x,
    };
    let d = rk4_step(&t.plant, law, r, &x, h, t.params.sixth);
    let e1 = accumulate(s.e1, d.e1);
    let e1_dot = accumulate(s.e1_dot, d.e1_dot);
    let mu = accumulate(s.mu, d.mu);
    let ok = within_bound(
        ref_sub(r.qd1, e1.x),
        ref_sub(r.qd_dot1, e1_dot.x),
        ref_add(r.tau_nom1, add(mu.x, scale(law.ks1, law.e2_0))),
        t.params.bound,
    );
    let y = norm(e1.x) - s.comp;
    let tt = s.sum + y;
    Loop {
        e1,
        e1_dot,
        mu,
        sum: tt,
        comp: (tt - s.sum) - y,
        alive: select(L::splat(ZERO), s.alive, ok),
        e2_0: s.e2_0,
    }
}
