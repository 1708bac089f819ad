//! The RISE feedback controller of Section III, eqs. (5)–(8).
//!
//! e1 = q_d − q (5), e2 = ė1 + α1 e1 (6), and the control law (8) written with its integral as
//! a state ν: τ = (ks+1)(e2 − e2(0)) + ν, ν̇ = (ks+1) α2 e2 + β1 sgn(e2), ν(0) = 0. Its gains
//! and settings ([`Gains`](crate::model::controller::Gains),
//! [`ControllerParams`](crate::model::controller::ControllerParams)) serve every controller and
//! live in `model::controller`.

use crate::model::real::Real;

/// The control law of one particle (or of a lane group) on N joints, its constants fixed at
/// t = 0.
#[derive(Clone, Copy, Debug)]
pub struct RiseLaw<T, const N: usize = 3> {
    /// ks + 1.
    pub ks1: T,
    /// The scalar a of α1 = a·I (eq. 6).
    pub alpha1: T,
    /// α2 (eqs. 7–8).
    pub alpha2: T,
    /// β1, the gain of the sign term (eq. 8).
    pub beta1: T,
    /// e2(0), subtracted so that τ(0) = 0.
    pub e2_0: [T; N],
}

impl<T: Real, const N: usize> Default for RiseLaw<T, N> {
    fn default() -> Self {
        RiseLaw {
            ks1: T::default(),
            alpha1: T::default(),
            alpha2: T::default(),
            beta1: T::default(),
            e2_0: [T::default(); N],
        }
    }
}

/// Position and filtered tracking errors, eqs. (5)–(6).
#[derive(Clone, Copy, Debug)]
pub struct Errors<T, const N: usize = 3> {
    /// e1 = q_d − q \[rad\] (eq. 5).
    pub e1: [T; N],
    /// e2 = ė1 + α1 e1 [rad/s] (eq. 6).
    pub e2: [T; N],
}

// The loops below are plain `for` loops, not closures: a closure is not always inlined into
// the kernel, and one that is not is compiled without the kernel's target features.

/// e1 and e2 (eqs. 5–6) of the state (q, q̇) against the reference (q_d, q̇_d), with α1 =
/// `alpha1`·I.
#[inline(always)]
pub fn errors<T: Real, const N: usize>(
    alpha1: T,
    qd: &[T; N],
    qd_dot: &[T; N],
    q: &[T; N],
    qdot: &[T; N],
) -> Errors<T, N> {
    let mut e1 = [T::default(); N];
    let mut e2 = [T::default(); N];
    for j in 0..N {
        e1[j] = qd[j] - q[j];
        let e1_dot = qd_dot[j] - qdot[j];
        e2[j] = e1_dot + alpha1 * e1[j];
    }
    Errors { e1, e2 }
}

impl<T: Real, const N: usize> RiseLaw<T, N> {
    /// The law of `gains` (ks, beta1, alpha2 per lane) started from e2(0).
    pub fn new(ks: T, beta1: T, alpha2: T, alpha1: T, e2_0: [T; N]) -> Self {
        RiseLaw {
            ks1: ks + T::splat(1.0),
            alpha1,
            alpha2,
            beta1,
            e2_0,
        }
    }

    /// τ = (ks+1)(e2 − e2(0)) + ν  (eq. 8).
    #[inline(always)]
    pub fn torque(&self, e2: &[T; N], nu: &[T; N]) -> [T; N] {
        let mut tau = [T::default(); N];
        for j in 0..N {
            tau[j] = self.ks1 * (e2[j] - self.e2_0[j]) + nu[j];
        }
        tau
    }

    /// ν̇ = (ks+1) α2 e2 + β1 sgn(e2)  (the integrand of eq. 8).
    #[inline(always)]
    pub fn nu_dot(&self, e2: &[T; N]) -> [T; N] {
        let mut rate = [T::default(); N];
        for j in 0..N {
            rate[j] = self.ks1 * self.alpha2 * e2[j] + self.beta1 * e2[j].sgn();
        }
        rate
    }
}
