// Module `rk4` (assembled by src/eval/gpu/shader.rs). RK4 on the deviation form (sim/step.rs's
// rk4): stages, increments, the step.

// ---- sim/step.rs -------------------------------------------------------------------------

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
    // x + (h/6)(k1 + 2·k2 + 2·k3 + k4) as in sim/step.rs, h/6 rounded once on the host (hi). For μ
    // its rounding error (lo) is added back: ν̇ is of the size of τ's rate, and one rounding
    // of h/6, the same at every step, would add up in μ over the run.
    let d = increment(sixth.x, k, r.de5, r.dd5, r.dtau_nom_1);
    return Increment(d.e1, d.e1_dot, add(d.mu, scale(lane(sixth.y), k.nu)));
}
