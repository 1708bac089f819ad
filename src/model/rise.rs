//! The RISE feedback controller of Section III, eqs. (5)–(8).
//!
//! e1 = q_d − q (5), e2 = ė1 + α1 e1 (6), and the control law (8) written with its integral as
//! a state ν: τ = (ks+1)(e2 − e2(0)) + ν, ν̇ = (ks+1) α2 e2 + β1 sgn(e2), ν(0) = 0. Its gains
//! and settings ([`Gains`](crate::model::controller::Gains),
//! [`ControllerParams`](crate::model::controller::ControllerParams)) serve every controller and
//! live in `model::controller`.

use crate::model::real::{JointValues, Real, Same};

/// The control law of one particle (or of a lane group) on N joints, its constants fixed at
/// t = 0; its gains shared by the joints (`G = Same<T>`) or one per joint (`G = [T; N]`).
#[derive(Clone, Copy, Debug)]
pub struct RiseLaw<T, const N: usize = 3, G = Same<T>> {
    /// ks + 1.
    pub ks1: G,
    /// The scalar a of α1 = a·I (eq. 6).
    pub alpha1: G,
    /// α2 (eqs. 7–8).
    pub alpha2: G,
    /// β1, the gain of the sign term (eq. 8).
    pub beta1: G,
    /// e2(0), subtracted so that τ(0) = 0.
    pub e2_0: [T; N],
}

impl<T: Real, const N: usize, G: JointValues<T>> Default for RiseLaw<T, N, G> {
    fn default() -> Self {
        let zero = || G::from_fn(|_| T::default());
        RiseLaw {
            ks1: zero(),
            alpha1: zero(),
            alpha2: zero(),
            beta1: zero(),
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
/// `alpha1`·I (or diag(`alpha1`) per joint).
#[inline(always)]
pub fn errors<T: Real, const N: usize>(
    alpha1: impl JointValues<T>,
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
        e2[j] = e1_dot + alpha1.at(j) * e1[j];
    }
    Errors { e1, e2 }
}

impl<T: Real, const N: usize, G: JointValues<T>> RiseLaw<T, N, G> {
    /// The law of `gains` (ks, beta1, alpha2 per lane, and per joint with `G = [T; N]`)
    /// started from e2(0).
    pub fn new(ks: G, beta1: G, alpha2: G, alpha1: G, e2_0: [T; N]) -> Self {
        RiseLaw {
            ks1: G::from_fn(|j| ks.at(j) + T::splat(1.0)),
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
            tau[j] = self.ks1.at(j) * (e2[j] - self.e2_0[j]) + nu[j];
        }
        tau
    }

    /// ν̇ = (ks+1) α2 e2 + β1 sgn(e2)  (the integrand of eq. 8).
    #[inline(always)]
    pub fn nu_dot(&self, e2: &[T; N]) -> [T; N] {
        let mut rate = [T::default(); N];
        for j in 0..N {
            rate[j] = self.ks1.at(j) * self.alpha2.at(j) * e2[j] + self.beta1.at(j) * e2[j].sgn();
        }
        rate
    }
}
