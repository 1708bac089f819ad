// The real arm: torque limits (with conditional anti-windup), a sampled zero-order-hold
// controller that measures with sensor noise, and the metrics of model/cost.rs, all in
// registers. It imports the modules of closed_loop.wgsl, whose functions it uses; its entry
// point `closed_loop_arm` is the kernel for every closed loop that is not the paper's (the
// paper's `closed_loop` stays as it is, bit for bit).
//
// The twin of sim/step.rs's Live (limited), Held, applied_torque and sample, in
// the deviation form of closed_loop.wgsl: a torque is carried as its deviation from τ_nom(t),
// the reference's inverse dynamics, and only a clamped one is formed from the absolute value
// (τ = τ_nom + deviation). With a sampled controller μ = ν − (ks+1) e2(0) − τ_nom(t) as in
// the continuous kernel: ν is constant between samples, so μ changes by −Δτ_nom per step (ν̇ = 0
// in the RK4 increment) and by Ts·ν̇_k at a sample; the held torque's deviation likewise.
//
// Which features are on is fixed per pipeline by the override constants below, so a
// dispatch has no divergent branch; the numbers (limits, Ts, weights) come in `arm`.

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

// ArmParams, ArmCounts and ARM_FIELDS: generated from src/sim/records.rs.
#import arm_records

@group(0) @binding(8) var<uniform> arm: ArmParams;
@group(0) @binding(9) var<uniform> arm_counts: ArmCounts;
// Per plant and controller sample k, two vec4: (n_q, 0) and (n_q̇, 0), written by
// `noise_table` in src/eval/gpu/tables.rs from the closed loop's realization.
@group(0) @binding(10) var<storage, read> noise: array<vec4<real>>;

// The control law (model::controller::Kind::shader_index): 0 RISE, 1 PD, 2 SMC, 3 SMC-sat.
override KIND: u32 = 0u;
override LIMITED: bool = false;
override ANTI_WINDUP: bool = false;
override SAMPLED: bool = false;
override NOISY: bool = false;

// Where this invocation's plant's noise records start.
var<private> noise_base: u32;

// The deviation of the torque the arm receives, τ = τ_nom + dev (`tau`) clamped to [−L, L]:
// the deviation itself where nothing clamps, so f32 keeps its digits.
fn clamp_dev(dev: lane, tau: lane, tau_nom: real, l: real) -> lane {
    return select(select(dev, lane(l - tau_nom), tau > lane(l)), lane(-l - tau_nom),
                  tau < lane(-l));
}

fn applied_dev(dev: J3, tau: J3, tau_nom: vec3<real>) -> J3 {
    let l = arm.limit_ts;
    return J3(clamp_dev(dev.x, tau.x, tau_nom.x, l.x), clamp_dev(dev.y, tau.y, tau_nom.y, l.y),
              clamp_dev(dev.z, tau.z, tau_nom.z, l.z));
}

// Conditional anti-windup: ν̇_j held at 0 where τ_j (unclamped, absolute) is past its limit
// and ν̇_j pushes further, |τ_j| > L_j and τ_j ν̇_j > 0 (Real::unless_winding).
fn unless_winding(rate: lane, tau: lane, l: real) -> lane {
    let z = lane(ZERO);
    return select(rate, z, (abs(tau) > lane(l)) & (tau * rate > z));
}

fn unless_winding3(rate: J3, tau: J3) -> J3 {
    let l = arm.limit_ts;
    return J3(unless_winding(rate.x, tau.x, l.x), unless_winding(rate.y, tau.y, l.y),
              unless_winding(rate.z, tau.z, l.z));
}

// A stateless law's torque from the (measured) errors (StaticLaw::torque), its gains in the
// slots of `g`: PD (Kp, Kd), SMC (λ, k, η), SMC-sat (λ, k, η, φ).
fn sat(x: lane) -> lane {
    return select(select(x, lane(ONE), x > lane(ONE)), lane(-ONE), x < lane(-ONE));
}

fn static_torque(g: GainLanes, e1: J3, e1_dot: J3, qd_dot: vec3<real>) -> J3 {
    if (KIND == 1u) {
        return add(scale(g.ks, e1), scale(g.beta1, e1_dot));
    }
    if (KIND == 4u) {
        // The position servo: kp e1 − kv q̇ = kp e1 + kv ė1 − kv q̇_d.
        let pd = add(scale(g.ks, e1), scale(g.beta1, e1_dot));
        return J3(pd.x - g.beta1 * qd_dot.x, pd.y - g.beta1 * qd_dot.y, pd.z - g.beta1 * qd_dot.z);
    }
    let s = add(e1_dot, scale(g.ks, e1));
    if (KIND == 2u) {
        return J3(g.beta1 * s.x + times_sgn(g.alpha2, s.x), g.beta1 * s.y + times_sgn(g.alpha2, s.y),
                  g.beta1 * s.z + times_sgn(g.alpha2, s.z));
    }
    let inv_phi = lane(ONE) / g.alpha1;
    return J3(g.beta1 * s.x + g.alpha2 * sat(s.x * inv_phi), g.beta1 * s.y + g.alpha2 * sat(s.y * inv_phi),
              g.beta1 * s.z + g.alpha2 * sat(s.z * inv_phi));
}

// closed_loop_rhs with the real arm: continuous control clamped where limited (sim/step.rs's
// Live with Clamped), a stateless law (Live with a StaticLaw), or a held torque, its deviation
// `held` at this stage (Held).
// The rate, and the torque deviation `tau` the arm receives at this stage.
struct StageRate { k: Rate, tau: J3 }

fn arm_rhs(law: RiseLaw, g: GainLanes, r: RefTrig, qd_dot: vec3<real>, qd_ddot: vec3<real>,
           tau_nom: vec3<real>, held: J3, x: Stage) -> StageRate {
    var tau = held;
    var nu = j3(vec3<real>(ZERO));
    if (!SAMPLED && KIND != 0u) {
        let absolute = static_torque(g, x.e1, x.e1_dot, qd_dot);
        tau = sub_ref(absolute, tau_nom);
        if (LIMITED) {
            tau = applied_dev(tau, absolute, tau_nom);
        }
    }
    if (!SAMPLED && KIND == 0u) {
        let e2 = add(x.e1_dot, scale(law.alpha1, x.e1));
        tau = torque(law, e2, x.mu);
        nu = nu_dot(law, e2);
        if (LIMITED) {
            let absolute = ref_add(tau_nom, tau);
            if (ANTI_WINDUP) {
                nu = unless_winding3(nu, absolute);
            }
            tau = applied_dev(tau, absolute, tau_nom);
        }
    }
    let e1_ddot = error_dynamics(kinematics(r, x.e1), x.qdot, qd_dot, qd_ddot, tau);
    return StageRate(Rate(x.e1_dot, e1_ddot, nu), tau);
}

// The deviation from τ_nom(t_{i+1}) of the torque the arm received over a step: the stages'
// deviations (each from τ_nom at its own time) weighted as RK4 weighs the stages, with τ_nom's
// offsets from τ_nom(t_{i+1}): (d1 + 2d2 + 2d3 + d4 + 4Δτ_nom(h/2) − 5Δτ_nom(h))/6.
fn stage_average_dev(d1: J3, d2: J3, d3: J3, d4: J3, dtau_nom_h: vec3<real>,
                     dtau_nom_1: vec3<real>) -> J3 {
    let offset = 4.0 * dtau_nom_h - 5.0 * dtau_nom_1;
    let sum = ref_add(offset, rk4_sum3(d1, d2, d3, d4));
    let six = lane(SIX);
    return J3(sum.x / six, sum.y / six, sum.z / six);
}

// The step's increment, and the stage average of the torque deviation (continuous control).
struct ArmStep { d: Increment, dev: J3 }

// rk4_step with arm_rhs: τ_nom at the stage times for the limits, and the held torque's
// deviation, which changes by −Δτ_nom within the step.
fn arm_rk4_step(law: RiseLaw, g: GainLanes, r: StepReference, tau_nom0: vec3<real>, held: J3,
                x: Stage, h: real, sixth: vec2<real>) -> ArmStep {
    let hh = HALF * h;
    let tau_nom_h = tau_nom0 + r.dtau_nom_h;
    let held_h = sub_ref(held, r.dtau_nom_h);
    let s1 = arm_rhs(law, g, r.trig0, r.qd_dot0, r.qd_ddot0, tau_nom0, held, x);
    let k1 = s1.k;
    let x2 = stage(x, increment(hh, k1, r.de2, r.dd2, r.dtau_nom_h), r.qd_doth);
    let s2 = arm_rhs(law, g, r.trigh, r.qd_doth, r.qd_ddoth, tau_nom_h, held_h, x2);
    let k2 = s2.k;
    let x3 = stage(x, increment(hh, k2, r.de3, r.dd3, r.dtau_nom_h), r.qd_doth);
    let s3 = arm_rhs(law, g, r.trigh, r.qd_doth, r.qd_ddoth, tau_nom_h, held_h, x3);
    let k3 = s3.k;
    let x4 = stage(x, increment(h, k3, r.de4, r.dd4, r.dtau_nom_1), r.qd_dot1);
    let s4 = arm_rhs(law, g, r.trig1, r.qd_dot1, r.qd_ddot1, r.tau_nom1,
                     sub_ref(held, r.dtau_nom_1), x4);
    let k4 = s4.k;
    let k = Rate(
        rk4_sum3(k1.e1_dot, k2.e1_dot, k3.e1_dot, k4.e1_dot),
        rk4_sum3(k1.e1_ddot, k2.e1_ddot, k3.e1_ddot, k4.e1_ddot),
        rk4_sum3(k1.nu, k2.nu, k3.nu, k4.nu),
    );
    let d = increment(sixth.x, k, r.de5, r.dd5, r.dtau_nom_1);
    var dev = sub_ref(held, r.dtau_nom_1);
    if (!SAMPLED) {
        dev = stage_average_dev(s1.tau, s2.tau, s3.tau, s4.tau, r.dtau_nom_h, r.dtau_nom_1);
    }
    return ArmStep(Increment(d.e1, d.e1_dot, add(d.mu, scale(lane(sixth.y), k.nu))), dev);
}

// What a sample leaves: the held torque's deviation and μ after ν += Ts·ν̇_k.
struct Sampled { held: J3, mu: Acc }

// sim/step.rs's sample at controller sample k (time t, τ_nom(t) = tau_nom): the controller measures
// e1 − n_q and ė1 − n_q̇ (q + n_q, q̇ + n_q̇), holds τ_k = (ks+1)(e2_k − e2_0) + ν_k (clamped
// where limited) and integrates ν.
fn sample_at(law: RiseLaw, g: GainLanes, e1: J3, e1_dot: J3, mu: Acc, tau_nom: vec3<real>,
             qd_dot: vec3<real>, k: u32) -> Sampled {
    var e1m = e1;
    var e1_dot_m = e1_dot;
    if (NOISY) {
        let b = noise_base + 2u * k;
        e1m = sub_ref(e1, noise[b].xyz);
        e1_dot_m = sub_ref(e1_dot, noise[b + 1u].xyz);
    }
    if (KIND != 0u) {
        // A stateless law (sample_static): the held torque, ν untouched.
        let absolute = static_torque(g, e1m, e1_dot_m, qd_dot);
        var held = sub_ref(absolute, tau_nom);
        if (LIMITED) {
            held = applied_dev(held, absolute, tau_nom);
        }
        return Sampled(held, mu);
    }
    let e2 = add(e1_dot_m, scale(law.alpha1, e1m));
    let dev = torque(law, e2, mu.x);
    var rate = nu_dot(law, e2);
    var held = dev;
    if (LIMITED) {
        let absolute = ref_add(tau_nom, dev);
        if (ANTI_WINDUP) {
            rate = unless_winding3(rate, absolute);
        }
        held = applied_dev(dev, absolute, tau_nom);
    }
    return Sampled(held, accumulate(mu, scale(lane(arm.limit_ts.w), rate)));
}

// The paper kernel's Loop, the held torque's deviation (sampled), and the metric sums:
// Σ‖τ‖² and Σ‖Δτ‖₁ with Kahan compensation, the peak |τ_j|, the largest ‖e1‖, and the last
// sample's τ − τ_nom.
struct ArmLoop {
    s: Loop, held: J3, tau_prev: J3,
    sq: lane, sq_c: lane, peak: lane, tv: lane, tv_c: lane, max_e: lane,
}

// ARM_FIELDS vec4 per closed loop in `state`: (e1, sum), (ė1, comp), (μ, alive), (e2(0),
// Σ‖τ‖²), (e1's compensation, peak), (ė1's, Σ‖τ‖²'s), (μ's, tv's), (held, tv), (τ_prev,
// max ‖e1‖).

fn arm_field(l: Lanes, f: u32) -> StateField {
    let a = state[ARM_FIELDS * (l.base + l.g[0]) + f];
    let b = state[ARM_FIELDS * (l.base + l.g[1]) + f];
    let c = state[ARM_FIELDS * (l.base + l.g[2]) + f];
    let d = state[ARM_FIELDS * (l.base + l.g[3]) + f];
    return StateField(J3(gather(a.x, b.x, c.x, d.x), gather(a.y, b.y, c.y, d.y),
                         gather(a.z, b.z, c.z, d.z)), gather(a.w, b.w, c.w, d.w));
}

fn store_arm_field(l: Lanes, f: u32, v: J3, w: lane) {
    for (var j = 0u; j < LANES; j++) {
        if (l.valid[j]) {
            state[ARM_FIELDS * (l.base + l.g[j]) + f] =
                vec4<real>(lane_get(v.x, j), lane_get(v.y, j), lane_get(v.z, j), lane_get(w, j));
        }
    }
}

fn arm_load(l: Lanes, g: GainLanes) -> ArmLoop {
    let zero = lane(ZERO);
    let zero3 = j3(vec3<real>(ZERO));
    if (segment.first == 1u) {
        let e1 = Acc(j3(plant.e1_0.xyz), zero3);
        let e1_dot = Acc(j3(plant.e1_dot_0.xyz), zero3);
        // e2(0) as the controller measures it at t = 0.
        var e1m = e1.x;
        var e1_dot_m = e1_dot.x;
        if (SAMPLED && NOISY) {
            e1m = sub_ref(e1m, noise[noise_base].xyz);
            e1_dot_m = sub_ref(e1_dot_m, noise[noise_base + 1u].xyz);
        }
        // (A stateless law has no e2(0); ν stays 0.)
        var e2_0 = add(e1_dot_m, scale(g.alpha1, e1m));
        if (KIND != 0u) {
            e2_0 = zero3;
        }
        let tau_nom0 = plant.gc3_tau0.yzw;
        // ν(0) = 0.
        var mu = Acc(sub_ref(scale(-(g.ks + ONE), e2_0), tau_nom0), zero3);
        var held = zero3;
        if (SAMPLED) {
            let law = RiseLaw(g.ks + ONE, g.alpha1, g.alpha2, g.beta1, e2_0);
            let s = sample_at(law, g, e1.x, e1_dot.x, mu, tau_nom0, node_at(0u).qd_dot, 0u);
            held = s.held;
            mu = s.mu;
        }
        let s = Loop(e1, e1_dot, mu, zero, zero, lane(ONE), e2_0);
        return ArmLoop(s, held, zero3, zero, zero, zero, zero, zero, zero);
    }
    let f0 = arm_field(l, 0u);
    let f1 = arm_field(l, 1u);
    let f2 = arm_field(l, 2u);
    let f3 = arm_field(l, 3u);
    let f4 = arm_field(l, 4u);
    let f5 = arm_field(l, 5u);
    let f6 = arm_field(l, 6u);
    let f7 = arm_field(l, 7u);
    let f8 = arm_field(l, 8u);
    let s = Loop(Acc(f0.v, f4.v), Acc(f1.v, f5.v), Acc(f2.v, f6.v), f0.w, f1.w, f2.w, f3.v);
    return ArmLoop(s, f7.v, f8.v, f3.w, f5.w, f4.w, f7.w, f6.w, f8.w);
}

// The fitness (the `[cost]`'s weighted sum) and the five metrics after the last dispatch, the
// state after any other. A diverged run gets −1 everywhere (+∞ on the host).
fn arm_store(l: Lanes, a: ArmLoop) {
    let s = a.s;
    if (segment.last == 1u) {
        let inv_n = params.dt_bound_inv_n.z;
        let w = arm.cost;
        let mrse = s.sum * inv_n;
        let rms = sqrt(a.sq * inv_n);
        let tv = a.tv * w.w;
        let alive = s.alive > lane(HALF);
        let m1 = lane(-ONE);
        let cost = select(m1, lane(w.x) * mrse + lane(w.y) * rms + lane(w.z) * tv, alive);
        var values = array<lane, 5>(mrse, rms, a.peak, tv, a.max_e);
        for (var j = 0u; j < LANES; j++) {
            if (l.valid[j]) {
                let i = l.base + l.g[j];
                fitness[i] = lane_get(cost, j);
                for (var v = 0u; v < 5u; v++) {
                    fitness[arm_counts.total_loops + 5u * i + v] =
                        lane_get(select(m1, values[v], alive), j);
                }
            }
        }
        return;
    }
    store_arm_field(l, 0u, s.e1.x, s.sum);
    store_arm_field(l, 1u, s.e1_dot.x, s.comp);
    store_arm_field(l, 2u, s.mu.x, s.alive);
    store_arm_field(l, 3u, s.e2_0, a.sq);
    store_arm_field(l, 4u, s.e1.c, a.peak);
    store_arm_field(l, 5u, s.e1_dot.c, a.sq_c);
    store_arm_field(l, 6u, s.mu.c, a.tv_c);
    store_arm_field(l, 7u, a.held, a.tv);
    store_arm_field(l, 8u, a.tau_prev, a.max_e);
}

fn max3(v: J3) -> lane {
    return max(max(abs(v.x), abs(v.y)), abs(v.z));
}

// advance() with the real arm: the step (held torque or limited law), a sample at t_{i+1}
// when one is due, the divergence test, the MRSE term, and the metric sums at t_{i+1}
// (global step i → i + 1).
fn arm_advance(law: RiseLaw, g: GainLanes, a: ArmLoop, r: StepReference, tau_nom0: vec3<real>,
               i: u32) -> ArmLoop {
    let h = params.dt_bound_inv_n.x;
    let s = a.s;
    let x = Stage(ref_sub(r.qd_dot0, s.e1_dot.x), s.e1.x, s.e1_dot.x, s.mu.x);
    let st = arm_rk4_step(law, g, r, tau_nom0, a.held, x, h, params.sixth.xy);
    let d = st.d;
    // τ − τ_nom(t_{i+1}) of the torque the arm received over the step: the one held since the
    // last sample, or the stages' average of the live law.
    let dev = st.dev;
    let e1 = accumulate(s.e1, d.e1);
    let e1_dot = accumulate(s.e1_dot, d.e1_dot);
    var mu = accumulate(s.mu, d.mu);
    // The held torque's deviation at t_{i+1}, and the sample there when one is due.
    var held = sub_ref(a.held, r.dtau_nom_1);
    if (SAMPLED) {
        if ((i + 1u) % arm_counts.sample_steps == 0u) {
            let sm = sample_at(law, g, e1.x, e1_dot.x, mu, r.tau_nom1, r.qd_dot1,
                               (i + 1u) / arm_counts.sample_steps);
            held = sm.held;
            mu = sm.mu;
        }
    }
    let ok = within_bound(ref_sub(r.qd1, e1.x), ref_sub(r.qd_dot1, e1_dot.x),
                          ref_add(r.tau_nom1, add(mu.x, scale(law.ks1, law.e2_0))),
                          params.dt_bound_inv_n.y);
    let en = norm(e1.x);
    let y = en - s.comp;
    let t = s.sum + y;
    let tau = ref_add(r.tau_nom1, dev);
    let ysq = (tau.x * tau.x + tau.y * tau.y + tau.z * tau.z) - a.sq_c;
    let sq = a.sq + ysq;
    var tv = a.tv;
    var tv_c = a.tv_c;
    if (i > 0u) {
        // τ(t_{i+1}) − τ(t_i) = Δτ_nom + (dev − dev_prev): small numbers, kept small.
        let dt = ref_add(r.dtau_nom_1, sub(dev, a.tau_prev));
        let ytv = (abs(dt.x) + abs(dt.y) + abs(dt.z)) - a.tv_c;
        tv = a.tv + ytv;
        tv_c = (tv - a.tv) - ytv;
    }
    let sl = Loop(e1, e1_dot, mu, t, (t - s.sum) - y, select(lane(ZERO), s.alive, ok), s.e2_0);
    return ArmLoop(sl, held, dev, sq, (sq - a.sq) - ysq, max(a.peak, max3(tau)), tv, tv_c,
                   max(a.max_e, en));
}

// τ_nom(t_n) of record n (the third vec4's y, z, w; tables.rs).
fn tau_nom_at(n: u32) -> vec3<real> {
    return tau_nom_table[tau_nom_base + TAU_NOM_RECORD * n + 2u].yzw;
}

// closed_loop() with arm_advance: the same workgroups, lanes and groups.
@compute @workgroup_size(WORKGROUP_SIZE)
fn closed_loop_arm(@builtin(workgroup_id) wid: vec3<u32>,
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
    noise_base = m * arm_counts.noise_samples * 2u;
    let end = first + len - 1u;
    let g0 = first + lid;
    let base = m * segment.gain_count;
    let la = lanes_of(g0, s, end, base, 0u);
    let lb = lanes_of(g0, s, end, base, 1u);
    let ga = lane_gains(la);
    var a = arm_load(la, ga);
    let law_a = rise_law(ga, a.s);
    var gb = ga;
    var b = a;
    if (GROUPS > 1u) {
        gb = lane_gains(lb);
        b = arm_load(lb, gb);
    }
    let law_b = rise_law(gb, b.s);
    let n0 = segment.step0 - segment.table_step0;
    var node = node_at(n0);
    var tau_nom0 = tau_nom_at(n0);
    for (var k = 0u; k < segment.steps; k++) {
        if (!any(a.s.alive > lane(HALF)) && (GROUPS == 1u || !any(b.s.alive > lane(HALF)))) {
            break;
        }
        let r = step_reference(n0 + k, node);
        node = r.node1;
        let i = segment.step0 + k;
        a = arm_advance(law_a, ga, a, r, tau_nom0, i);
        if (GROUPS > 1u) {
            b = arm_advance(law_b, gb, b, r, tau_nom0, i);
        }
        tau_nom0 = r.tau_nom1;
    }
    arm_store(la, a);
    if (GROUPS > 1u) {
        arm_store(lb, b);
    }
}
