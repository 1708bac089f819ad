//! The twin of `shaders/arm.wgsl`: torque limits (with conditional anti-windup), a sampled
//! zero-order-hold controller that measures with sensor noise, the stateless laws (PD, SMC,
//! SMC-sat) and the metrics, in the deviation form of [`super::kernel`]. The shader's override
//! constants are the fields of [`Features`], fixed for a whole evaluator.

use super::kernel::*;
use super::lanes::{select, Lane};

/// The shader's override constants, and what `ArmParams` and `ArmCounts` hold.
#[derive(Clone, Copy, Debug)]
pub(super) struct Features {
    /// 0 RISE, 1 PD, 2 SMC, 3 SMC-sat (`Kind::shader_index`).
    pub kind: u32,
    pub limited: bool,
    pub anti_windup: bool,
    pub sampled: bool,
    pub noisy: bool,
    /// Torque limits L1..L3 and the sample period Ts (`arm.limit_ts`).
    pub limit_ts: [f32; 4],
    /// Weights of mrse, rms_tau, tv_tau, and 1/T (`arm.cost`).
    pub cost: [f32; 4],
    /// Ts/dt.
    pub sample_steps: usize,
}

/// The deviation of the torque the arm receives (clamped where τ is past ±L).
#[inline(always)]
fn clamp_dev<L: Lane>(dev: L, tau: L, tau_nom: f32, l: f32) -> L {
    select(
        select(dev, L::splat(l - tau_nom), tau.gt(L::splat(l))),
        L::splat(-l - tau_nom),
        tau.lt(L::splat(-l)),
    )
}

#[inline(always)]
fn applied_dev<L: Lane>(f: &Features, dev: J3<L>, tau: J3<L>, tau_nom: V3) -> J3<L> {
    let l = f.limit_ts;
    J3 {
        x: clamp_dev(dev.x, tau.x, tau_nom[0], l[0]),
        y: clamp_dev(dev.y, tau.y, tau_nom[1], l[1]),
        z: clamp_dev(dev.z, tau.z, tau_nom[2], l[2]),
    }
}

/// ν̇_j held at 0 where |τ_j| > L_j and τ_j ν̇_j > 0.
#[inline(always)]
fn unless_winding<L: Lane>(rate: L, tau: L, l: f32) -> L {
    let z = L::splat(ZERO);
    select(rate, z, tau.abs().gt(L::splat(l)) & (tau * rate).gt(z))
}

#[inline(always)]
fn unless_winding3<L: Lane>(f: &Features, rate: J3<L>, tau: J3<L>) -> J3<L> {
    let l = f.limit_ts;
    J3 {
        x: unless_winding(rate.x, tau.x, l[0]),
        y: unless_winding(rate.y, tau.y, l[1]),
        z: unless_winding(rate.z, tau.z, l[2]),
    }
}

#[inline(always)]
fn sat<L: Lane>(x: L) -> L {
    let one = L::splat(ONE);
    select(select(x, one, x.gt(one)), -one, x.lt(-one))
}

/// A stateless law's torque from the (measured) errors and q̇_d (the position servo's
/// −kv q̇ = kv (ė1 − q̇_d)).
#[inline(always)]
fn static_torque<L: Lane>(
    f: &Features,
    g: &GainLanes<L>,
    e1: J3<L>,
    e1_dot: J3<L>,
    qd_dot: V3,
) -> J3<L> {
    if f.kind == 1 {
        return add(scale(g.ks, e1), scale(g.beta1, e1_dot));
    }
    if f.kind == 4 {
        let pd = add(scale(g.ks, e1), scale(g.beta1, e1_dot));
        return J3 {
            x: pd.x - g.beta1 * L::splat(qd_dot[0]),
            y: pd.y - g.beta1 * L::splat(qd_dot[1]),
            z: pd.z - g.beta1 * L::splat(qd_dot[2]),
        };
    }
    let s = add(e1_dot, scale(g.ks, e1));
    if f.kind == 2 {
        return J3 {
            x: g.beta1 * s.x + times_sgn(g.alpha2, s.x),
            y: g.beta1 * s.y + times_sgn(g.alpha2, s.y),
            z: g.beta1 * s.z + times_sgn(g.alpha2, s.z),
        };
    }
    let inv_phi = L::splat(ONE) / g.alpha1;
    J3 {
        x: g.beta1 * s.x + g.alpha2 * sat(s.x * inv_phi),
        y: g.beta1 * s.y + g.alpha2 * sat(s.y * inv_phi),
        z: g.beta1 * s.z + g.alpha2 * sat(s.z * inv_phi),
    }
}

/// closed_loop_rhs with the real arm (continuous clamped control, a stateless law, or a held
/// torque whose deviation at this stage is `held`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn arm_rhs<L: Lane>(
    f: &Features,
    p: &PlantParams,
    law: &RiseLaw<L>,
    g: &GainLanes<L>,
    r: &RefTrig,
    qd_dot: V3,
    qd_ddot: V3,
    tau_nom: V3,
    held: J3<L>,
    x: &Stage<L>,
) -> (Rate<L>, J3<L>) {
    let mut tau = held;
    let mut nu = j3([ZERO; 3]);
    if !f.sampled && f.kind != 0 {
        let absolute = static_torque(f, g, x.e1, x.e1_dot, qd_dot);
        tau = sub_ref(absolute, tau_nom);
        if f.limited {
            tau = applied_dev(f, tau, absolute, tau_nom);
        }
    }
    if !f.sampled && f.kind == 0 {
        let e2 = add(x.e1_dot, scale(law.alpha1, x.e1));
        tau = torque(law, e2, x.mu);
        nu = nu_dot(law, e2);
        if f.limited {
            let absolute = ref_add(tau_nom, tau);
            if f.anti_windup {
                nu = unless_winding3(f, nu, absolute);
            }
            tau = applied_dev(f, tau, absolute, tau_nom);
        }
    }
    (dynamics_rate(p, r, qd_dot, qd_ddot, tau, nu, x), tau)
}

/// The deviation from τ_nom(t_{i+1}) of the torque the arm received over a step: the stages'
/// deviations `d` (each from τ_nom at its own time) weighted as RK4 weighs the stages, with
/// τ_nom's offsets from τ_nom(t_{i+1}): (d1 + 2d2 + 2d3 + d4 + 4Δτ_nom(h/2) − 5Δτ_nom(h))/6.
#[inline(always)]
fn stage_average_dev<L: Lane>(d: &[J3<L>; 4], dtau_nom_h: V3, dtau_nom_1: V3) -> J3<L> {
    let offset: V3 = std::array::from_fn(|j| 4.0 * dtau_nom_h[j] - 5.0 * dtau_nom_1[j]);
    let sum = ref_add(offset, rk4_sum3(d[0], d[1], d[2], d[3]));
    let six = L::splat(SIX);
    J3 {
        x: sum.x / six,
        y: sum.y / six,
        z: sum.z / six,
    }
}

/// rk4_step with arm_rhs; also the stages' torque deviations.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn arm_rk4_step<L: Lane>(
    f: &Features,
    p: &PlantParams,
    law: &RiseLaw<L>,
    g: &GainLanes<L>,
    r: &StepReference,
    tau_nom0: V3,
    held: J3<L>,
    x: &Stage<L>,
    h: f32,
    sixth: [f32; 2],
) -> (Increment<L>, [J3<L>; 4]) {
    let hh = HALF * h;
    let tau_nom_h: V3 = std::array::from_fn(|j| tau_nom0[j] + r.dtau_nom_h[j]);
    let held_h = sub_ref(held, r.dtau_nom_h);
    let (k1, d1) = arm_rhs(
        f, p, law, g, &r.trig0, r.qd_dot0, r.qd_ddot0, tau_nom0, held, x,
    );
    let x2 = stage(
        x,
        &increment(hh, &k1, r.de2, r.dd2, r.dtau_nom_h),
        r.qd_doth,
    );
    let (k2, d2) = arm_rhs(
        f, p, law, g, &r.trigh, r.qd_doth, r.qd_ddoth, tau_nom_h, held_h, &x2,
    );
    let x3 = stage(
        x,
        &increment(hh, &k2, r.de3, r.dd3, r.dtau_nom_h),
        r.qd_doth,
    );
    let (k3, d3) = arm_rhs(
        f, p, law, g, &r.trigh, r.qd_doth, r.qd_ddoth, tau_nom_h, held_h, &x3,
    );
    let x4 = stage(x, &increment(h, &k3, r.de4, r.dd4, r.dtau_nom_1), r.qd_dot1);
    let held_1 = sub_ref(held, r.dtau_nom_1);
    let (k4, d4) = arm_rhs(
        f, p, law, g, &r.trig1, r.qd_dot1, r.qd_ddot1, r.tau_nom1, held_1, &x4,
    );
    (rk4_update(r, &k1, &k2, &k3, &k4, sixth), [d1, d2, d3, d4])
}

/// What a sample leaves: the held torque's deviation and μ after ν += Ts·ν̇_k.
struct Sampled<L: Lane> {
    held: J3<L>,
    mu: Acc<L>,
}

/// `sim::step::sample` at controller sample k; `noise` is the plant's (n_q, n_q̇) at that sample.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn sample_at<L: Lane>(
    f: &Features,
    law: &RiseLaw<L>,
    g: &GainLanes<L>,
    e1: J3<L>,
    e1_dot: J3<L>,
    mu: Acc<L>,
    tau_nom: V3,
    qd_dot: V3,
    noise: Option<&[f32; 8]>,
) -> Sampled<L> {
    let mut e1m = e1;
    let mut e1_dot_m = e1_dot;
    if let Some(n) = noise.filter(|_| f.noisy) {
        e1m = sub_ref(e1, [n[0], n[1], n[2]]);
        e1_dot_m = sub_ref(e1_dot, [n[4], n[5], n[6]]);
    }
    if f.kind != 0 {
        let absolute = static_torque(f, g, e1m, e1_dot_m, qd_dot);
        let mut held = sub_ref(absolute, tau_nom);
        if f.limited {
            held = applied_dev(f, held, absolute, tau_nom);
        }
        return Sampled { held, mu };
    }
    let e2 = add(e1_dot_m, scale(law.alpha1, e1m));
    let dev = torque(law, e2, mu.x);
    let mut rate = nu_dot(law, e2);
    let mut held = dev;
    if f.limited {
        let absolute = ref_add(tau_nom, dev);
        if f.anti_windup {
            rate = unless_winding3(f, rate, absolute);
        }
        held = applied_dev(f, dev, absolute, tau_nom);
    }
    Sampled {
        held,
        mu: accumulate(mu, scale(L::splat(f.limit_ts[3]), rate)),
    }
}

/// The paper kernel's Loop, the held torque's deviation and the metric sums.
#[derive(Clone, Copy)]
pub(super) struct ArmLoop<L: Lane> {
    pub s: Loop<L>,
    pub held: J3<L>,
    pub tau_prev: J3<L>,
    pub sq: L,
    pub sq_c: L,
    pub peak: L,
    pub tv: L,
    pub tv_c: L,
    pub max_e: L,
}

/// The lanes' loops at t = 0 (`arm_load` with segment.first = 1); `noise` is the plant's
/// noise table (two vec4 per controller sample), `qd_dot0` q̇_d(0).
#[inline(always)]
pub(super) fn arm_start<L: Lane>(
    f: &Features,
    p: &PlantParams,
    g: &GainLanes<L>,
    noise: &[[f32; 8]],
    qd_dot0: V3,
) -> ArmLoop<L> {
    let zero = L::splat(ZERO);
    let zero3 = j3([ZERO; 3]);
    let (e1, e1_dot) = initial_errors(p);
    let mut e1m = e1.x;
    let mut e1_dot_m = e1_dot.x;
    if f.sampled && f.noisy {
        let n = &noise[0];
        e1m = sub_ref(e1m, [n[0], n[1], n[2]]);
        e1_dot_m = sub_ref(e1_dot_m, [n[4], n[5], n[6]]);
    }
    let mut e2_0 = add(e1_dot_m, scale(g.alpha1, e1m));
    if f.kind != 0 {
        e2_0 = zero3;
    }
    let tau_nom0 = p.tau0();
    let mut mu = Acc {
        x: sub_ref(scale(-(g.ks + ONE), e2_0), tau_nom0),
        c: zero3,
    };
    let mut held = zero3;
    if f.sampled {
        let law = RiseLaw {
            ks1: g.ks + ONE,
            alpha1: g.alpha1,
            alpha2: g.alpha2,
            beta1: g.beta1,
            e2_0,
        };
        let s = sample_at(
            f,
            &law,
            g,
            e1.x,
            e1_dot.x,
            mu,
            tau_nom0,
            qd_dot0,
            noise.first(),
        );
        held = s.held;
        mu = s.mu;
    }
    let s = Loop {
        e1,
        e1_dot,
        mu,
        sum: zero,
        comp: zero,
        alive: L::splat(ONE),
        e2_0,
    };
    ArmLoop {
        held,
        ..ArmLoop::around(s)
    }
}

impl<L: Lane> ArmLoop<L> {
    /// `s` with no torque held and the metric sums at zero (the paper's kernel uses `s` alone).
    #[inline(always)]
    pub fn around(s: Loop<L>) -> ArmLoop<L> {
        let zero = L::splat(ZERO);
        let zero3 = j3([ZERO; 3]);
        ArmLoop {
            s,
            held: zero3,
            tau_prev: zero3,
            sq: zero,
            sq_c: zero,
            peak: zero,
            tv: zero,
            tv_c: zero,
            max_e: zero,
        }
    }
}

/// The fitness (the `[cost]`'s weighted sum) and the five metrics after the last step; −1
/// everywhere for a run that left the bound.
#[inline(always)]
pub(super) fn arm_results<L: Lane>(f: &Features, params: &Params, a: &ArmLoop<L>) -> (L, [L; 5]) {
    let s = &a.s;
    let inv_n = params.inv_n;
    let w = f.cost;
    let mrse = s.sum * inv_n;
    let rms = (a.sq * inv_n).sqrt();
    let tv = a.tv * w[3];
    let alive = s.alive.gt(L::splat(HALF));
    let m1 = L::splat(-ONE);
    let cost = select(
        m1,
        L::splat(w[0]) * mrse + L::splat(w[1]) * rms + L::splat(w[2]) * tv,
        alive,
    );
    let values = [mrse, rms, a.peak, tv, a.max_e].map(|v| select(m1, v, alive));
    (cost, values)
}

#[inline(always)]
fn max3<L: Lane>(v: J3<L>) -> L {
    v.x.abs().max(v.y.abs()).max(v.z.abs())
}

/// advance() with the real arm, global step i → i + 1; `noise` is the plant's table.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn arm_advance<L: Lane>(
    f: &Features,
    t: &Inputs,
    noise: &[[f32; 8]],
    law: &RiseLaw<L>,
    g: &GainLanes<L>,
    a: &ArmLoop<L>,
    r: &StepReference,
    tau_nom0: V3,
    i: usize,
) -> ArmLoop<L> {
    let h = t.params.h;
    let s = &a.s;
    let x = Stage {
        qdot: ref_sub(r.qd_dot0, s.e1_dot.x),
        e1: s.e1.x,
        e1_dot: s.e1_dot.x,
        mu: s.mu.x,
    };
    let (d, stage_devs) = arm_rk4_step(
        f,
        &t.plant,
        law,
        g,
        r,
        tau_nom0,
        a.held,
        &x,
        h,
        t.params.sixth,
    );
    let e1 = accumulate(s.e1, d.e1);
    let e1_dot = accumulate(s.e1_dot, d.e1_dot);
    let mut mu = accumulate(s.mu, d.mu);
    let mut held = sub_ref(a.held, r.dtau_nom_1);
    // τ − τ_nom(t_{i+1}) of the torque the arm received over the step: the one held since the
    // last sample, or the stages' average of the live law.
    let dev = if f.sampled {
        held
    } else {
        stage_average_dev(&stage_devs, r.dtau_nom_h, r.dtau_nom_1)
    };
    if f.sampled && (i + 1).is_multiple_of(f.sample_steps) {
        let k = (i + 1) / f.sample_steps;
        let sm = sample_at(
            f,
            law,
            g,
            e1.x,
            e1_dot.x,
            mu,
            r.tau_nom1,
            r.qd_dot1,
            noise.get(k),
        );
        held = sm.held;
        mu = sm.mu;
    }
    let ok = within_bound(
        ref_sub(r.qd1, e1.x),
        ref_sub(r.qd_dot1, e1_dot.x),
        ref_add(r.tau_nom1, add(mu.x, scale(law.ks1, law.e2_0))),
        t.params.bound,
    );
    let en = norm(e1.x);
    let y = en - s.comp;
    let tt = s.sum + y;
    let tau = ref_add(r.tau_nom1, dev);
    let ysq = (tau.x * tau.x + tau.y * tau.y + tau.z * tau.z) - a.sq_c;
    let sq = a.sq + ysq;
    let mut tv = a.tv;
    let mut tv_c = a.tv_c;
    if i > 0 {
        let dt = ref_add(r.dtau_nom_1, sub(dev, a.tau_prev));
        let ytv = (dt.x.abs() + dt.y.abs() + dt.z.abs()) - a.tv_c;
        tv = a.tv + ytv;
        tv_c = (tv - a.tv) - ytv;
    }
    let sl = Loop {
        e1,
        e1_dot,
        mu,
        sum: tt,
        comp: (tt - s.sum) - y,
        alive: select(L::splat(ZERO), s.alive, ok),
        e2_0: s.e2_0,
    };
    ArmLoop {
        s: sl,
        held,
        tau_prev: dev,
        sq,
        sq_c: (sq - a.sq) - ysq,
        peak: a.peak.max(max3(tau)),
        tv,
        tv_c,
        max_e: a.max_e.max(en),
    }
}
