//! The stateless laws (PD, the position servo, SMC, SMC-sat) as one torque function over
//! [`Real`], their gains shared by the joints or one per joint: what every CPU loop runs where
//! RISE's law would be (`model::controller` names the kinds and their gains).

use crate::model::real::{JointValues, Real, Same};

/// A law without a state of its own.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum StaticKind {
    /// τ = Kp e1 + Kd ė1.
    #[default]
    Pd,
    /// τ = k s + η sgn(s).
    Smc,
    /// τ = k s + η sat(s/φ).
    SmcSat,
    /// τ = kp e1 − kv q̇.
    Position,
}

/// The gains of a stateless law (PD, SMC, SMC-sat) per lane, from a gain set's slots; shared
/// by the joints (`G = Same<T>`) or one per joint (`G = [T; N]`).
#[derive(Clone, Copy, Debug)]
pub struct StaticLaw<T, G = Same<T>> {
    /// Which law.
    pub kind: StaticKind,
    /// Kp (PD, position) or λ (SMC).
    pub a: G,
    /// Kd (PD), kv (position) or k (SMC).
    pub b: G,
    /// η (SMC).
    pub c: G,
    /// 1/φ (SMC-sat).
    pub inv_phi: G,
    _real: std::marker::PhantomData<T>,
}

impl<T: Real, G: JointValues<T>> Default for StaticLaw<T, G> {
    fn default() -> Self {
        let zero = || G::from_fn(|_| T::default());
        StaticLaw {
            kind: StaticKind::default(),
            a: zero(),
            b: zero(),
            c: zero(),
            inv_phi: zero(),
            _real: std::marker::PhantomData,
        }
    }
}

impl<T: Real, G: JointValues<T>> StaticLaw<T, G> {
    /// The law of `kind` with its gains in the slots (ks, beta1, alpha2, alpha1) of a gain set.
    pub fn new(kind: StaticKind, a: G, b: G, c: G, phi: G) -> Self {
        StaticLaw {
            kind,
            a,
            b,
            c,
            inv_phi: G::from_fn(|j| T::splat(1.0) / phi.at(j)),
            _real: std::marker::PhantomData,
        }
    }

    /// τ from the (measured) errors e1, ė1 and velocity q̇ of N joints (plain loops: see
    /// `model::rise`).
    #[inline(always)]
    pub fn torque<const N: usize>(&self, e1: &[T; N], e1_dot: &[T; N], qdot: &[T; N]) -> [T; N] {
        let mut tau = [T::default(); N];
        match self.kind {
            StaticKind::Pd => {
                for j in 0..N {
                    tau[j] = self.a.at(j) * e1[j] + self.b.at(j) * e1_dot[j];
                }
            }
            StaticKind::Position => {
                for j in 0..N {
                    tau[j] = self.a.at(j) * e1[j] - self.b.at(j) * qdot[j];
                }
            }
            StaticKind::Smc => {
                for j in 0..N {
                    let s = e1_dot[j] + self.a.at(j) * e1[j];
                    tau[j] = self.b.at(j) * s + self.c.at(j) * s.sgn();
                }
            }
            StaticKind::SmcSat => {
                for j in 0..N {
                    let s = e1_dot[j] + self.a.at(j) * e1[j];
                    tau[j] = self.b.at(j) * s
                        + self.c.at(j) * (s * self.inv_phi.at(j)).clamp_abs(T::splat(1.0));
                }
            }
        }
        tau
    }
}
