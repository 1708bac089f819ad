//! The 3-DOF planar arm of Section II: Table 1, d1..d6 (eq. 3), M(q), C(q,q̇)q̇ and G(q).
//!
//! `RobotParams` is plain configuration data (serde, defaults = Table 1); `Plant` holds the
//! constants derived from it once, and the functions below are pure.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::model::dynamics::Dynamics;
use crate::model::real::{each, Real};

/// Table 1 of the paper plus gravity. Index 0 is joint 1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotParams {
    /// Link masses m_i \[kg\].
    pub masses: [f64; 3],
    /// Link lengths a_i \[m\].
    pub lengths: [f64; 3],
    /// Moments of inertia I_oi [kg m²].
    pub inertias: [f64; 3],
    /// Gravitational acceleration g [m/s²].
    pub gravity: f64,
    /// A point mass at the tip of link 3 \[kg\] (0 in the paper).
    pub payload: f64,
}

impl Default for RobotParams {
    fn default() -> Self {
        RobotParams {
            masses: [1.2, 1.5, 3.0],
            lengths: [0.5, 0.4, 0.3],
            inertias: [43.33e-3, 25.08e-3, 32.67e-3],
            gravity: 9.81,
            payload: 0.0,
        }
    }
}

impl RobotParams {
    /// Refuses masses, lengths or inertias that are not finite and > 0, a negative or
    /// non-finite payload, and a non-finite gravity.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("robot.masses", &self.masses),
            ("robot.lengths", &self.lengths),
            ("robot.inertias", &self.inertias),
        ] {
            if v.iter().any(|x| !x.is_finite() || *x <= 0.0) {
                return Err(Error::config(format!(
                    "{name} must be three finite numbers > 0, got {v:?}"
                )));
            }
        }
        if !self.payload.is_finite() || self.payload < 0.0 {
            return Err(Error::config(format!(
                "robot.payload must be a finite number >= 0, got {}",
                self.payload
            )));
        }
        if !self.gravity.is_finite() {
            return Err(Error::config(format!(
                "robot.gravity must be finite, got {}",
                self.gravity
            )));
        }
        Ok(())
    }
}

/// Constants of the dynamics derived once from [`RobotParams`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plant {
    /// d1..d6 of eq. (3), `d[0]` = d1.
    pub d: [f64; 6],
    /// Gravity coefficients: g1 = gc1 c1 + gc2 c12 + gc3 c123, g2 = gc2 c12 + gc3 c123,
    /// g3 = gc3 c123, with gc1 = g a1 (m1/2 + m2 + m3), gc2 = g a2 (m2/2 + m3), gc3 = g a3 m3/2
    /// (the printed G(q) with its terms grouped by cosine).
    pub gc: [f64; 3],
}

impl Plant {
    /// The payload m_p, a point mass at the tip of link 3, adds what link 3 would add with mass
    /// m_p, centre of mass a3 from joint 3 and no inertia of its own: m_p a_i² / 2 to d_i,
    /// m_p a_i a_j to d4 (i, j = 1, 2), d5 (1, 3), d6 (2, 3), and g m_p a_i to gc_i.
    pub fn new(p: &RobotParams) -> Plant {
        let [m1, m2, m3] = p.masses;
        let [a1, a2, a3] = p.lengths;
        let [i1, i2, i3] = p.inertias;
        let g = p.gravity;
        let mp = p.payload;
        let d = [
            0.5 * ((0.25 * m1 + m2 + m3 + mp) * a1 * a1 + i1),
            0.5 * ((0.25 * m2 + m3 + mp) * a2 * a2 + i2),
            0.5 * ((0.25 * m3 + mp) * a3 * a3 + i3),
            (0.5 * m2 + m3 + mp) * a1 * a2,
            (0.5 * m3 + mp) * a1 * a3,
            (0.5 * m3 + mp) * a2 * a3,
        ];
        let gc = [
            g * a1 * (0.5 * m1 + m2 + m3 + mp),
            g * a2 * (0.5 * m2 + m3 + mp),
            g * a3 * (0.5 * m3 + mp),
        ];
        Plant { d, gc }
    }
}

/// The sines and cosines the dynamics need, from three `sin_cos` calls and angle-sum
/// identities (s_i = sin q_i, c_ij = cos(q_i + q_j), c123 = cos(q1 + q2 + q3)).
#[derive(Clone, Copy, Debug)]
pub struct Trig<T> {
    /// cos q1.
    pub c1: T,
    /// sin q2.
    pub s2: T,
    /// cos q2.
    pub c2: T,
    /// sin q3.
    pub s3: T,
    /// cos q3.
    pub c3: T,
    /// sin(q2 + q3).
    pub s23: T,
    /// cos(q2 + q3).
    pub c23: T,
    /// cos(q1 + q2).
    pub c12: T,
    /// cos(q1 + q2 + q3).
    pub c123: T,
}

impl<T: Real> Trig<T> {
    /// The terms at joint angles `q` \[rad\].
    #[inline(always)]
    pub fn new(q: &[T; 3]) -> Trig<T> {
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let (s3, c3) = q[2].sin_cos();
        Trig::from_sin_cos([s1, s2, s3], [c1, c2, c3])
    }

    /// The terms from sin q_i and cos q_i already computed (`s[i]`, `c[i]`), by the angle-sum
    /// identities.
    #[inline(always)]
    pub fn from_sin_cos(s: [T; 3], c: [T; 3]) -> Trig<T> {
        let [s1, s2, s3] = s;
        let [c1, c2, c3] = c;
        let s12 = s1 * c2 + c1 * s2;
        let c12 = c1 * c2 - s1 * s2;
        let s23 = s2 * c3 + c2 * s3;
        let c23 = c2 * c3 - s2 * s3;
        let c123 = c12 * c3 - s12 * s3;
        Trig {
            c1,
            s2,
            c2,
            s3,
            c3,
            s23,
            c23,
            c12,
            c123,
        }
    }
}

/// The six distinct entries of the symmetric inertia matrix M(q), as printed in Section II.
#[derive(Clone, Copy, Debug)]
pub struct Inertia<T> {
    /// M11 = 2(d1 + d2 + d3) + 2 d4 c2 + 2 d5 c23 + 2 d6 c3 [kg m²].
    pub m11: T,
    /// M12 = M21 = 2(d2 + d3) + d4 c2 + d5 c23 + 2 d6 c3 [kg m²].
    pub m12: T,
    /// M13 = M31 = 2 d3 + d5 c23 + d6 c3 [kg m²].
    pub m13: T,
    /// M22 = 2(d2 + d3) + 2 d6 c3 [kg m²].
    pub m22: T,
    /// M23 = M32 = 2 d3 + d6 c3 [kg m²].
    pub m23: T,
    /// M33 = 2 d3 [kg m²].
    pub m33: T,
}

/// M(q) of eq. (1) from the plant's d1..d6 and the trigonometric terms of q.
#[inline(always)]
pub fn inertia<T: Real>(p: &Plant, t: &Trig<T>) -> Inertia<T> {
    // `each`, not `[_; N]::map`: map is not always inlined into the kernel (one build called
    // it 128 times a step, 5 % of the paper loop's instructions).
    let [d1, d2, d3, d4, d5, d6]: [T; 6] = each(|i| T::splat(p.d[i]));
    let two = T::splat(2.0);
    Inertia {
        m11: two * (d1 + d2 + d3) + two * d4 * t.c2 + two * d5 * t.c23 + two * d6 * t.c3,
        m12: two * (d2 + d3) + d4 * t.c2 + d5 * t.c23 + two * d6 * t.c3,
        m13: two * d3 + d5 * t.c23 + d6 * t.c3,
        m22: two * (d2 + d3) + two * d6 * t.c3,
        m23: two * d3 + d6 * t.c3,
        m33: two * d3,
    }
}

/// C(q,q̇)q̇ with C_ij as printed in Section II.
#[inline(always)]
pub fn coriolis_times_qdot<T: Real>(p: &Plant, t: &Trig<T>, qdot: &[T; 3]) -> [T; 3] {
    let [_, _, _, d4, d5, d6]: [T; 6] = each(|i| T::splat(p.d[i]));
    let [w1, w2, w3] = *qdot;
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
    [
        c11 * w1 + c12 * w2 + c13 * w3,
        c21 * w1 + c22 * w2 + c23 * w3,
        c31 * w1 + c32 * w2,
    ]
}

/// G(q) as printed in Section II.
#[inline(always)]
pub fn gravity<T: Real>(p: &Plant, t: &Trig<T>) -> [T; 3] {
    let [gc1, gc2, gc3]: [T; 3] = each(|i| T::splat(p.gc[i]));
    [
        gc1 * t.c1 + gc2 * t.c12 + gc3 * t.c123,
        gc2 * t.c12 + gc3 * t.c123,
        gc3 * t.c123,
    ]
}

/// Solves M x = b in closed form (adjugate of the symmetric 3×3 M over its determinant).
#[inline(always)]
pub fn solve_inertia<T: Real>(m: &Inertia<T>, b: &[T; 3]) -> [T; 3] {
    let a11 = m.m22 * m.m33 - m.m23 * m.m23;
    let a12 = m.m13 * m.m23 - m.m12 * m.m33;
    let a13 = m.m12 * m.m23 - m.m13 * m.m22;
    let a22 = m.m11 * m.m33 - m.m13 * m.m13;
    let a23 = m.m12 * m.m13 - m.m11 * m.m23;
    let a33 = m.m11 * m.m22 - m.m12 * m.m12;
    let inv_det = T::splat(1.0) / (m.m11 * a11 + m.m12 * a12 + m.m13 * a13);
    [
        (a11 * b[0] + a12 * b[1] + a13 * b[2]) * inv_det,
        (a12 * b[0] + a22 * b[1] + a23 * b[2]) * inv_det,
        (a13 * b[0] + a23 * b[1] + a33 * b[2]) * inv_det,
    ]
}

/// M(q) and the force τ − C(q,q̇)q̇ − G(q) − τ_d it is solved against: what both solves share.
#[inline(always)]
fn inertia_and_force<T: Real>(
    p: &Plant,
    q: &[T; 3],
    qdot: &[T; 3],
    tau: &[T; 3],
    tau_d: &[T; 3],
) -> (Inertia<T>, [T; 3]) {
    let t = Trig::new(q);
    let m = inertia(p, &t);
    let cq = coriolis_times_qdot(p, &t, qdot);
    let g = gravity(p, &t);
    let b = [
        tau[0] - cq[0] - g[0] - tau_d[0],
        tau[1] - cq[1] - g[1] - tau_d[1],
        tau[2] - cq[2] - g[2] - tau_d[2],
    ];
    (m, b)
}

/// q̈ = M(q)⁻¹ (τ − C(q,q̇)q̇ − G(q) − τ_d): eq. (1) solved for the acceleration.
#[inline(always)]
pub fn forward_dynamics<T: Real>(
    p: &Plant,
    q: &[T; 3],
    qdot: &[T; 3],
    tau: &[T; 3],
    tau_d: &[T; 3],
) -> [T; 3] {
    let (m, b) = inertia_and_force(p, q, qdot, tau, tau_d);
    solve_inertia(&m, &b)
}

/// q̈ = (M(q) + diag(extra))⁻¹ (τ − C(q,q̇)q̇ − G(q) − τ_d): an implicit step's solve.
#[inline(always)]
pub fn forward_dynamics_implicit<T: Real>(
    p: &Plant,
    q: &[T; 3],
    qdot: &[T; 3],
    tau: &[T; 3],
    tau_d: &[T; 3],
    extra: &[T; 3],
) -> [T; 3] {
    let (mut m, b) = inertia_and_force(p, q, qdot, tau, tau_d);
    m.m11 = m.m11 + extra[0];
    m.m22 = m.m22 + extra[1];
    m.m33 = m.m33 + extra[2];
    solve_inertia(&m, &b)
}

impl Dynamics<3> for Plant {
    /// The closed form of Section II ([`forward_dynamics`]).
    #[inline(always)]
    fn forward_dynamics<T: Real>(
        &self,
        q: &[T; 3],
        qdot: &[T; 3],
        tau: &[T; 3],
        tau_d: &[T; 3],
    ) -> [T; 3] {
        forward_dynamics(self, q, qdot, tau, tau_d)
    }
    #[inline(always)]
    fn forward_dynamics_implicit<T: Real>(
        &self,
        q: &[T; 3],
        qdot: &[T; 3],
        tau: &[T; 3],
        tau_d: &[T; 3],
        extra: &[T; 3],
    ) -> [T; 3] {
        forward_dynamics_implicit(self, q, qdot, tau, tau_d, extra)
    }
    /// The paper's arm has no viscous damping.
    fn damping(&self, _: usize) -> f64 {
        0.0
    }
}

/// M(q) as a matrix (for analysis and tests; the simulator uses [`inertia`]).
pub fn inertia_matrix(p: &Plant, q: &[f64; 3]) -> Matrix3<f64> {
    let m = inertia(p, &Trig::new(q));
    Matrix3::new(
        m.m11, m.m12, m.m13, //
        m.m12, m.m22, m.m23, //
        m.m13, m.m23, m.m33,
    )
}

/// C(q,q̇) as a matrix, entry by entry as printed (for analysis and tests).
pub fn coriolis_matrix(p: &Plant, q: &[f64; 3], qdot: &[f64; 3]) -> Matrix3<f64> {
    let t = Trig::new(q);
    let [_, _, _, d4, d5, d6] = p.d;
    let [w1, w2, w3] = *qdot;
    let w123 = w1 + w2 + w3;
    Matrix3::new(
        -w2 * d4 * t.s2 - d5 * t.s23 * (w2 + w3) - d6 * t.s3 * w3,
        -d4 * t.s2 * (w1 + w2) - d5 * t.s23 * w123 - d6 * t.s3 * w3,
        -(d5 * t.s23 + d6 * t.s3) * w123,
        (d4 * t.s2 + d5 * t.s23) * w1 - d6 * t.s3 * w3,
        -d6 * t.s3 * w3,
        -d6 * t.s3 * w123,
        d5 * t.s23 * w1 + d6 * t.s3 * (w1 + w2),
        d6 * t.s3 * (w1 + w2),
        0.0,
    )
}

/// Potential energy whose gradient is G(q): g Σ (coefficients) sin(...).
pub fn potential_energy(p: &Plant, q: &[f64; 3]) -> f64 {
    let [gc1, gc2, gc3] = p.gc;
    gc1 * q[0].sin() + gc2 * (q[0] + q[1]).sin() + gc3 * (q[0] + q[1] + q[2]).sin()
}

/// Kinetic plus potential energy of the arm.
pub fn total_energy(p: &Plant, q: &[f64; 3], qdot: &[f64; 3]) -> f64 {
    let w = Vector3::from(*qdot);
    0.5 * (w.transpose() * inertia_matrix(p, q) * w)[(0, 0)] + potential_energy(p, q)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plant() -> Plant {
        Plant::new(&RobotParams::default())
    }

    fn grid() -> Vec<[f64; 3]> {
        let vals: Vec<f64> = (0..9).map(|i| -3.0 + 0.75 * i as f64).collect();
        let mut out = Vec::new();
        for &a in &vals {
            for &b in &vals {
                for &c in &vals {
                    out.push([a, b, c]);
                }
            }
        }
        out
    }

    #[test]
    fn inertia_is_symmetric_positive_definite_over_a_grid() {
        let p = plant();
        for q in grid() {
            let m = inertia_matrix(&p, &q);
            assert_eq!(m, m.transpose());
            let eig = m.symmetric_eigenvalues();
            assert!(eig.min() > 1e-3, "M({q:?}) has eigenvalue {}", eig.min());
        }
    }

    #[test]
    fn mdot_minus_2c_is_skew_symmetric() {
        let p = plant();
        let h = 1e-6;
        for (k, q) in grid().into_iter().enumerate() {
            let w = [
                (k as f64 * 0.37).sin() * 2.0,
                (k as f64 * 0.61).cos() * 1.5,
                (k as f64 * 0.17).sin() - 0.3,
            ];
            // Ṁ = d/dt M(q + t q̇) by central differences.
            let qp = [q[0] + h * w[0], q[1] + h * w[1], q[2] + h * w[2]];
            let qm = [q[0] - h * w[0], q[1] - h * w[1], q[2] - h * w[2]];
            let mdot = (inertia_matrix(&p, &qp) - inertia_matrix(&p, &qm)) / (2.0 * h);
            let n = mdot - 2.0 * coriolis_matrix(&p, &q, &w);
            let asym = (n + n.transpose()).abs().max();
            assert!(asym < 1e-7, "Ṁ − 2C not skew at q={q:?}: {asym}");
        }
    }

    #[test]
    fn coriolis_product_matches_matrix() {
        let p = plant();
        for q in grid().into_iter().step_by(7) {
            let w = [0.3 - q[2], 1.1 + q[0], -0.7 * q[1]];
            let full = coriolis_matrix(&p, &q, &w) * Vector3::from(w);
            let fast = coriolis_times_qdot(&p, &Trig::new(&q), &w);
            for i in 0..3 {
                assert!((full[i] - fast[i]).abs() < 1e-12);
            }
        }
    }

    /// The shader (`shaders/closed_loop.wgsl`) groups two products differently from this
    /// file; the same groupings here, against the printed forms.
    #[test]
    fn shader_groupings_match_printed() {
        let p = plant();
        let [_, _, _, d4, d5, d6] = p.d;
        for (k, q) in grid().into_iter().step_by(5).enumerate() {
            let w = [0.3 - q[2], 1.1 + q[0], -0.7 * q[1]];
            let t = Trig::new(&q);
            // coriolis_times_qdot: A = d4 s2, B = d5 s23, D = d6 s3.
            let (a, b, d) = (d4 * t.s2, d5 * t.s23, d6 * t.s3);
            let w12 = w[0] + w[1];
            let w123 = w12 + w[2];
            let pp = d * (w[2] * (w12 + w123));
            let w11 = w[0] * w[0];
            let grouped = [
                -(a * (w[1] * (w[0] + w12)) + b * ((w[1] + w[2]) * (w[0] + w123)) + pp),
                (a + b) * w11 - pp,
                b * w11 + d * (w12 * w12),
            ];
            let printed = coriolis_times_qdot(&p, &t, &w);
            // inertia_change_times: [M(q) − M(q0)] v as Δc2·u2 + Δc23·u23 + Δc3·u3.
            let q0 = [0.2 * k as f64, -0.4, 0.9 - 0.1 * k as f64];
            let t0 = Trig::new(&q0);
            let (c2, c23, c3) = (t.c2 - t0.c2, t.c23 - t0.c23, t.c3 - t0.c3);
            let s = 2.0 * w[0] + w[1];
            let u3x = d6 * (s + w[1] + w[2]);
            let change = [
                c2 * d4 * s + c23 * d5 * (s + w[2]) + c3 * u3x,
                c2 * d4 * w[0] + c23 * d5 * w[0] + c3 * u3x,
                c23 * d5 * w[0] + c3 * d6 * (w[0] + w[1]),
            ];
            let full = (inertia_matrix(&p, &q) - inertia_matrix(&p, &q0)) * Vector3::from(w);
            for i in 0..3 {
                assert!((grouped[i] - printed[i]).abs() < 1e-12, "C q̇ at {q:?}");
                assert!((change[i] - full[i]).abs() < 1e-12, "ΔM v at {q:?}");
            }
        }
    }

    #[test]
    fn gravity_is_gradient_of_potential() {
        let p = plant();
        let h = 1e-6;
        for q in grid().into_iter().step_by(5) {
            let g = gravity(&p, &Trig::new(&q));
            for i in 0..3 {
                let mut qp = q;
                let mut qm = q;
                qp[i] += h;
                qm[i] -= h;
                let num = (potential_energy(&p, &qp) - potential_energy(&p, &qm)) / (2.0 * h);
                assert!((num - g[i]).abs() < 1e-6, "dV/dq{i} {num} vs G {}", g[i]);
            }
        }
    }

    #[test]
    fn closed_form_solve_inverts_inertia() {
        let p = plant();
        for q in grid().into_iter().step_by(11) {
            let b = [1.0, -2.0, 0.5];
            let x = solve_inertia(&inertia(&p, &Trig::new(&q)), &b);
            let back = inertia_matrix(&p, &q) * Vector3::from(x);
            for i in 0..3 {
                assert!((back[i] - b[i]).abs() < 1e-12);
            }
        }
    }

    /// Largest relative energy drift of the free arm over 10 s of RK4 with step h.
    #[test]
    fn payload_adds_a_point_mass_at_the_tip() {
        // Energy of the arm with a payload minus the arm without it = the point mass's own
        // kinetic and potential energy, from the tip's position and velocity.
        let mp = 0.7;
        let bare = plant();
        let loaded = Plant::new(&RobotParams {
            payload: mp,
            ..RobotParams::default()
        });
        let [a1, a2, a3] = RobotParams::default().lengths;
        let g = RobotParams::default().gravity;
        for (k, q) in grid().into_iter().enumerate().step_by(7) {
            let w = [0.3 - 0.01 * k as f64, -1.1, 0.8];
            let (p1, p12, p123) = (q[0], q[0] + q[1], q[0] + q[1] + q[2]);
            let (w1, w12, w123) = (w[0], w[0] + w[1], w[0] + w[1] + w[2]);
            let vx = -a1 * p1.sin() * w1 - a2 * p12.sin() * w12 - a3 * p123.sin() * w123;
            let vy = a1 * p1.cos() * w1 + a2 * p12.cos() * w12 + a3 * p123.cos() * w123;
            let y = a1 * p1.sin() + a2 * p12.sin() + a3 * p123.sin();
            let want = 0.5 * mp * (vx * vx + vy * vy) + mp * g * y;
            let got = total_energy(&loaded, &q, &w) - total_energy(&bare, &q, &w);
            assert!((got - want).abs() < 1e-12, "q={q:?}: {got} vs {want}");
        }
        let neg = RobotParams {
            payload: -0.1,
            ..RobotParams::default()
        };
        assert!(neg.validate().is_err());
    }

    fn free_arm_energy_drift(h: f64) -> f64 {
        let p = plant();
        let f = |x: &[f64; 6]| -> [f64; 6] {
            let q = [x[0], x[1], x[2]];
            let w = [x[3], x[4], x[5]];
            let a = forward_dynamics(&p, &q, &w, &[0.0; 3], &[0.0; 3]);
            [w[0], w[1], w[2], a[0], a[1], a[2]]
        };
        let mut x = [0.3, -0.5, 1.0, 0.5, -1.0, 0.8];
        let e0 = total_energy(&p, &[x[0], x[1], x[2]], &[x[3], x[4], x[5]]);
        let mut worst: f64 = 0.0;
        for _ in 0..(10.0 / h).round() as usize {
            let k1 = f(&x);
            let k2 = f(&std::array::from_fn(|i| x[i] + 0.5 * h * k1[i]));
            let k3 = f(&std::array::from_fn(|i| x[i] + 0.5 * h * k2[i]));
            let k4 = f(&std::array::from_fn(|i| x[i] + h * k3[i]));
            for i in 0..6 {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            let e = total_energy(&p, &[x[0], x[1], x[2]], &[x[3], x[4], x[5]]);
            worst = worst.max(((e - e0) / e0.abs().max(1.0)).abs());
        }
        worst
    }

    /// The unforced, undisturbed arm conserves energy up to RK4's truncation error: the drift is
    /// small at dt = 1 ms and shrinks like dt⁴. A C that is not the Christoffel one, or a G that
    /// is not a gradient, leaves a drift that does not vanish with dt.
    #[test]
    fn free_arm_conserves_energy_under_rk4() {
        let coarse = free_arm_energy_drift(1e-3);
        let fine = free_arm_energy_drift(5e-4);
        eprintln!("energy drift: dt=1ms {coarse:e}, dt=0.5ms {fine:e}");
        assert!(coarse < 1e-5, "energy drift {coarse}");
        assert!(
            coarse / fine > 10.0,
            "drift not 4th order: {coarse} vs {fine}"
        );
    }
}
