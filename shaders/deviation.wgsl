// Module `deviation` (assembled by src/eval/gpu/shader.rs). The planar 3R dynamics as deviations
// from the reference (the f32 fast path's form).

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
