// Module `planar3r` (assembled by src/eval/gpu/shader.rs). The paper's planar 3R arm (Section II,
// model/robot.rs): Trig, M(q), C(q, q̇)q̇, M⁻¹ b.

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
