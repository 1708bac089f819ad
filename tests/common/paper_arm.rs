//! The paper's arm as the tests write it from Section II (independent of the library's closed
//! form), and the paper's reference.

use nalgebra::{Matrix3, Vector3};
use rise_pso::sim::ClosedLoop;

/// The arm of eq. (1) as printed in Section II: M(q), C(q, q̇), G(q) entry by entry, solved
/// by nalgebra; d1..d6 and the gravity coefficients are the library's (checked elsewhere).
pub struct Arm {
    d: [f64; 6],
    gc: [f64; 3],
}

impl Arm {
    pub fn of(cl: &ClosedLoop) -> Arm {
        Arm {
            d: cl.plant.d,
            gc: cl.plant.gc,
        }
    }

    /// q̈ = M⁻¹ (τ − C q̇ − G − τ_d).
    pub fn qddot(&self, q: [f64; 3], w: [f64; 3], tau: [f64; 3], tau_d: [f64; 3]) -> [f64; 3] {
        self.qddot_implicit(q, w, tau, tau_d, [0.0; 3])
    }

    /// q̈ = (M + diag(extra))⁻¹ (τ − C q̇ − G − τ_d): an implicit step's solve.
    pub fn qddot_implicit(
        &self,
        q: [f64; 3],
        w: [f64; 3],
        tau: [f64; 3],
        tau_d: [f64; 3],
        extra: [f64; 3],
    ) -> [f64; 3] {
        let [d1, d2, d3, d4, d5, d6] = self.d;
        let (c2, c3, c23) = (q[1].cos(), q[2].cos(), (q[1] + q[2]).cos());
        let (s2, s3, s23) = (q[1].sin(), q[2].sin(), (q[1] + q[2]).sin());
        let m11 = 2.0 * (d1 + d2 + d3) + 2.0 * d4 * c2 + 2.0 * d5 * c23 + 2.0 * d6 * c3;
        let m12 = 2.0 * (d2 + d3) + d4 * c2 + d5 * c23 + 2.0 * d6 * c3;
        let m13 = 2.0 * d3 + d5 * c23 + d6 * c3;
        let m22 = 2.0 * (d2 + d3) + 2.0 * d6 * c3;
        let m23 = 2.0 * d3 + d6 * c3;
        let m33 = 2.0 * d3;
        let m = Matrix3::new(m11, m12, m13, m12, m22, m23, m13, m23, m33)
            + Matrix3::from_diagonal(&Vector3::from(extra));
        let w123 = w[0] + w[1] + w[2];
        let c = Matrix3::new(
            -w[1] * d4 * s2 - d5 * s23 * (w[1] + w[2]) - d6 * s3 * w[2],
            -d4 * s2 * (w[0] + w[1]) - d5 * s23 * w123 - d6 * s3 * w[2],
            -(d5 * s23 + d6 * s3) * w123,
            (d4 * s2 + d5 * s23) * w[0] - d6 * s3 * w[2],
            -d6 * s3 * w[2],
            -d6 * s3 * w123,
            d5 * s23 * w[0] + d6 * s3 * (w[0] + w[1]),
            d6 * s3 * (w[0] + w[1]),
            0.0,
        );
        let (c1, c12, c123) = (q[0].cos(), (q[0] + q[1]).cos(), (q[0] + q[1] + q[2]).cos());
        let [g1, g2, g3] = self.gc;
        let g = Vector3::new(
            g1 * c1 + g2 * c12 + g3 * c123,
            g2 * c12 + g3 * c123,
            g3 * c123,
        );
        let b = Vector3::from(tau) - c * Vector3::from(w) - g - Vector3::from(tau_d);
        let a = m.lu().solve(&b).unwrap();
        [a[0], a[1], a[2]]
    }
}

/// The paper's q_d, q̇_d and τ_d at t.
pub fn reference(t: f64) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let p3 = std::f64::consts::FRAC_PI_3;
    (
        [t.sin(), t.cos(), (t + p3).sin()],
        [t.cos(), -t.sin(), (t + p3).cos()],
        [0.2 * (2.0 * t).sin(), 0.1 * (2.0 * t).cos(), 0.1 * t.sin()],
    )
}
