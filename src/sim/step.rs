//! One step of the closed loop, written once for N joints over [`Real`]: the state, the
//! reference, the controller seam ([`Law`], [`Limit`]), the right-hand sides and classic RK4.
//!
//! Every combination of the paper's loop and the real arm (RISE or a stateless law; limited
//! or not; continuous or sampled) is one [`Live`] or [`Held`] right-hand side integrated by
//! the same [`rk4`]. Nothing here is a closure: a closure is not always inlined into the
//! vectorized kernel, and one that is not is compiled without the kernel's target features
//! (docs/performance.md has what that once cost).

use crate::model::controller::StaticLaw;
use crate::model::dynamics::Dynamics;
use crate::model::real::{JointValues, Real};
use crate::model::rise::{errors, RiseLaw};
use crate::model::static_law::StaticKind;

/// x = [q, q̇, ν] of N joints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State<T, const N: usize> {
    /// Joint positions q.
    pub q: [T; N],
    /// Joint velocities q̇.
    pub qdot: [T; N],
    /// RISE's integral state ν (eq. 8); 0 under a stateless law.
    pub nu: [T; N],
}

impl<T: Real, const N: usize> State<T, N> {
    /// x + h·k, component by component.
    #[inline(always)]
    pub fn plus(&self, h: T, k: &State<T, N>) -> State<T, N> {
        let mut y = *self;
        for j in 0..N {
            y.q[j] = self.q[j] + h * k.q[j];
            y.qdot[j] = self.qdot[j] + h * k.qdot[j];
            y.nu[j] = self.nu[j] + h * k.nu[j];
        }
        y
    }
}

/// q_d, q̇_d and τ_d at one instant in the model's number type (the same in every lane).
#[derive(Clone, Copy, Debug)]
pub struct Ref<T, const N: usize> {
    /// Desired joint positions q_d.
    pub qd: [T; N],
    /// Desired joint velocities q̇_d.
    pub qd_dot: [T; N],
    /// Disturbance torques τ_d (eq. 1).
    pub tau_d: [T; N],
}

impl<const N: usize> Ref<f64, N> {
    /// The same reference in every lane of `T`.
    #[inline(always)]
    pub fn splat<T: Real>(&self) -> Ref<T, N> {
        let mut r = Ref {
            qd: [T::default(); N],
            qd_dot: [T::default(); N],
            tau_d: [T::default(); N],
        };
        for j in 0..N {
            r.qd[j] = T::splat(self.qd[j]);
            r.qd_dot[j] = T::splat(self.qd_dot[j]);
            r.tau_d[j] = T::splat(self.tau_d[j]);
        }
        r
    }
}

/// The controller seam: what a law commands at a (measured) state.
pub trait Law<T: Real, const N: usize>: Copy {
    /// Whether the law has the integral state ν (RISE); a stateless law leaves it at 0.
    const STATEFUL: bool;
    /// τ (before any limit) and ν̇ at the measured (q, q̇) with the law's state ν.
    fn command(&self, r: &Ref<T, N>, q: &[T; N], qdot: &[T; N], nu: &[T; N]) -> ([T; N], [T; N]);
    /// The velocity gain kv of a law that is MuJoCo's position actuator (τ = kp e1 − kv q̇),
    /// which `implicitfast` takes implicitly; None for every other law (a motor torque).
    #[inline(always)]
    fn velocity_gain(&self) -> Option<[T; N]> {
        None
    }
}

impl<T: Real, const N: usize, G: JointValues<T>> Law<T, N> for RiseLaw<T, N, G> {
    const STATEFUL: bool = true;
    /// Eq. (8): τ = (ks+1)(e2 − e2(0)) + ν and ν̇ = (ks+1) α2 e2 + β1 sgn(e2).
    #[inline(always)]
    fn command(&self, r: &Ref<T, N>, q: &[T; N], qdot: &[T; N], nu: &[T; N]) -> ([T; N], [T; N]) {
        let e2 = errors(self.alpha1, &r.qd, &r.qd_dot, q, qdot).e2;
        (self.torque(&e2, nu), self.nu_dot(&e2))
    }
}

impl<T: Real, const N: usize, G: JointValues<T>> Law<T, N> for StaticLaw<T, G> {
    const STATEFUL: bool = false;
    /// τ from e1 = q_d − q, ė1 = q̇_d − q̇ and q̇; ν̇ = 0.
    #[inline(always)]
    fn command(&self, r: &Ref<T, N>, q: &[T; N], qdot: &[T; N], _: &[T; N]) -> ([T; N], [T; N]) {
        let mut e1 = [T::default(); N];
        let mut e1_dot = [T::default(); N];
        for j in 0..N {
            e1[j] = r.qd[j] - q[j];
            e1_dot[j] = r.qd_dot[j] - qdot[j];
        }
        (self.torque(&e1, &e1_dot, qdot), [T::splat(0.0); N])
    }
    #[inline(always)]
    fn velocity_gain(&self) -> Option<[T; N]> {
        (self.kind == StaticKind::Position).then(|| {
            let mut kv = [T::default(); N];
            for (j, k) in kv.iter_mut().enumerate() {
                *k = self.b.at(j);
            }
            kv
        })
    }
}

/// RISE or a stateless law, chosen at run time (see `group::simulate_problem_any`), its gains
/// per joint: ν stays 0 under a stateless law, whose ν̇ is 0.
#[derive(Clone, Copy, Debug)]
pub enum AnyLaw<T, const N: usize> {
    /// RISE (eqs. 5–8).
    Rise(RiseLaw<T, N, [T; N]>),
    /// PD, SMC or SMC-sat.
    Static(StaticLaw<T, [T; N]>),
}

impl<T: Real, const N: usize> Law<T, N> for AnyLaw<T, N> {
    const STATEFUL: bool = true;
    #[inline(always)]
    fn command(&self, r: &Ref<T, N>, q: &[T; N], qdot: &[T; N], nu: &[T; N]) -> ([T; N], [T; N]) {
        match self {
            AnyLaw::Rise(l) => l.command(r, q, qdot, nu),
            AnyLaw::Static(l) => Law::<T, N>::command(l, r, q, qdot, nu),
        }
    }
    #[inline(always)]
    fn velocity_gain(&self) -> Option<[T; N]> {
        match self {
            AnyLaw::Rise(_) => None,
            AnyLaw::Static(l) => Law::<T, N>::velocity_gain(l),
        }
    }
}

/// What the arm receives of a commanded torque, and what becomes of ν̇.
pub trait Limit<T: Real, const N: usize>: Copy {
    /// (applied τ, ν̇) of a commanded (τ, ν̇).
    fn apply(&self, tau: [T; N], rate: [T; N]) -> ([T; N], [T; N]);
    /// 1 on each joint whose commanded τ is inside its limit (|τ| < L), 0 on a clamped one.
    fn inside(&self, tau: &[T; N]) -> [T; N];
}

/// The paper's arm: τ as commanded.
#[derive(Clone, Copy, Debug, Default)]
pub struct Unlimited;

impl<T: Real, const N: usize> Limit<T, N> for Unlimited {
    #[inline(always)]
    fn apply(&self, tau: [T; N], rate: [T; N]) -> ([T; N], [T; N]) {
        (tau, rate)
    }
    #[inline(always)]
    fn inside(&self, _: &[T; N]) -> [T; N] {
        [T::splat(1.0); N]
    }
}

/// Per-joint torque limits: the arm receives clamp(τ, −L, L); with conditional anti-windup ν̇
/// is held at 0 on a clamped joint while it would push further into the limit.
#[derive(Clone, Copy, Debug)]
pub struct Clamped<T, const N: usize> {
    /// L per joint.
    pub limit: [T; N],
    /// Conditional anti-windup.
    pub anti_windup: bool,
}

impl<T: Real, const N: usize> Limit<T, N> for Clamped<T, N> {
    #[inline(always)]
    fn apply(&self, tau: [T; N], rate: [T; N]) -> ([T; N], [T; N]) {
        let mut applied = [T::default(); N];
        let mut rate = rate;
        for j in 0..N {
            if self.anti_windup {
                rate[j] = rate[j].unless_winding(tau[j], self.limit[j]);
            }
            applied[j] = tau[j].clamp_abs(self.limit[j]);
        }
        (applied, rate)
    }
    #[inline(always)]
    fn inside(&self, tau: &[T; N]) -> [T; N] {
        let mut m = [T::default(); N];
        for j in 0..N {
            m[j] = tau[j].inside(self.limit[j]);
        }
        m
    }
}

/// ẋ = f(r, x): a right-hand side [`rk4`] and [`semi_implicit`] integrate.
pub trait Rhs<T: Real, const N: usize> {
    /// ẋ at reference r and state x, and the torque the arm receives there.
    fn rhs(&self, r: &Ref<T, N>, x: &State<T, N>) -> (State<T, N>, [T; N]);
    /// ẋ as a semi-implicit step of size h takes it at r and x: q̈ from (M + diag(h·b +
    /// h·kv·[|τ| < L])) q̈ = the net force at x, kv the law's velocity gain where
    /// `velocity_gains` (MuJoCo's `implicitfast`), none otherwise (`Euler`); and the torque.
    fn implicit_rhs(
        &self,
        r: &Ref<T, N>,
        x: &State<T, N>,
        h: T,
        velocity_gains: bool,
    ) -> (State<T, N>, [T; N]);
}

/// h·b_j per joint: an implicit step's damping term.
#[inline(always)]
fn damping_term<T: Real, const N: usize, D: Dynamics<N>>(dynamics: &D, h: T) -> [T; N] {
    let mut e = [T::default(); N];
    for (j, x) in e.iter_mut().enumerate() {
        *x = h * T::splat(dynamics.damping(j));
    }
    e
}

/// The closed loop under a law evaluated at every RK4 stage (the paper's continuous control):
/// ẋ = [q̇, q̈(applied τ), ν̇].
pub struct Live<'a, D, C, L> {
    /// The arm.
    pub dynamics: &'a D,
    /// The controller.
    pub law: &'a C,
    /// Its torque limits.
    pub limit: &'a L,
}

impl<T: Real, const N: usize, D: Dynamics<N>, C: Law<T, N>, L: Limit<T, N>> Rhs<T, N>
    for Live<'_, D, C, L>
{
    #[inline(always)]
    fn rhs(&self, r: &Ref<T, N>, x: &State<T, N>) -> (State<T, N>, [T; N]) {
        let (tau, rate) = self.law.command(r, &x.q, &x.qdot, &x.nu);
        let (applied, rate) = self.limit.apply(tau, rate);
        let qddot = self
            .dynamics
            .forward_dynamics(&x.q, &x.qdot, &applied, &r.tau_d);
        let k = State {
            q: x.qdot,
            qdot: qddot,
            nu: rate,
        };
        (k, applied)
    }

    #[inline(always)]
    fn implicit_rhs(
        &self,
        r: &Ref<T, N>,
        x: &State<T, N>,
        h: T,
        velocity_gains: bool,
    ) -> (State<T, N>, [T; N]) {
        let (tau, rate) = self.law.command(r, &x.q, &x.qdot, &x.nu);
        let (applied, rate) = self.limit.apply(tau, rate);
        let mut extra = damping_term(self.dynamics, h);
        if velocity_gains {
            if let Some(kv) = self.law.velocity_gain() {
                let inside = self.limit.inside(&tau);
                for j in 0..N {
                    extra[j] = extra[j] + h * (kv[j] * inside[j]);
                }
            }
        }
        let qddot = self
            .dynamics
            .forward_dynamics_implicit(&x.q, &x.qdot, &applied, &r.tau_d, &extra);
        let k = State {
            q: x.qdot,
            qdot: qddot,
            nu: rate,
        };
        (k, applied)
    }
}

/// The arm under a held torque (a sampled controller between samples): ν is constant.
pub struct Held<'a, D, T, const N: usize> {
    /// The arm.
    pub dynamics: &'a D,
    /// The torque held since the last sample.
    pub tau: &'a [T; N],
}

impl<T: Real, const N: usize, D: Dynamics<N>> Rhs<T, N> for Held<'_, D, T, N> {
    #[inline(always)]
    fn rhs(&self, r: &Ref<T, N>, x: &State<T, N>) -> (State<T, N>, [T; N]) {
        let qddot = self
            .dynamics
            .forward_dynamics(&x.q, &x.qdot, self.tau, &r.tau_d);
        let k = State {
            q: x.qdot,
            qdot: qddot,
            nu: [T::splat(0.0); N],
        };
        (k, *self.tau)
    }

    /// A held torque is a motor's: only the damping is taken implicitly.
    #[inline(always)]
    fn implicit_rhs(&self, r: &Ref<T, N>, x: &State<T, N>, h: T, _: bool) -> (State<T, N>, [T; N]) {
        let extra = damping_term(self.dynamics, h);
        let qddot = self
            .dynamics
            .forward_dynamics_implicit(&x.q, &x.qdot, self.tau, &r.tau_d, &extra);
        let k = State {
            q: x.qdot,
            qdot: qddot,
            nu: [T::splat(0.0); N],
        };
        (k, *self.tau)
    }
}

/// One step of size h of MuJoCo's semi-implicit Euler (`mj_Euler`, and `implicitfast` with
/// `velocity_gains`): ẋ from [`Rhs::implicit_rhs`] at the step's start (reference r0, state
/// x), then q̇' = q̇ + h q̈, q' = q + h q̇' (the new velocity), ν' = ν + h ν̇. Also returns the
/// torque the arm received over the step: the law's at the start.
#[inline(always)]
pub fn semi_implicit<T: Real, const N: usize>(
    f: &impl Rhs<T, N>,
    r0: &Ref<T, N>,
    x: &State<T, N>,
    h: T,
    velocity_gains: bool,
) -> (State<T, N>, [T; N]) {
    let (k, tau) = f.implicit_rhs(r0, x, h, velocity_gains);
    let mut y = *x;
    for j in 0..N {
        y.qdot[j] = x.qdot[j] + h * k.qdot[j];
        y.q[j] = x.q[j] + h * y.qdot[j];
        y.nu[j] = x.nu[j] + h * k.nu[j];
    }
    (y, tau)
}

/// One classic RK4 step of size h of ẋ = `f`(r, x) (r0 = reference at t, rh at t + h/2, r1 at
/// t + h).
///
/// The four stages are one loop, so that the right-hand side is compiled once per kernel
/// rather than four times (a quarter of the code, and of the compile time); the arithmetic is
/// that of the unrolled form: x2 = x + (h/2)k1, x3 = x + (h/2)k2, x4 = x + h·k3,
/// x + (h/6)(k1 + 2k2 + 2k3 + k4).
///
/// With `torque`, also returns the torque the arm received over the step: the stages' torques
/// weighted as the stages' rates are, (τ1 + 2τ2 + 2τ3 + τ4)/6, summed in the stages' loop;
/// without, zeros (the MRSE alone does not compute it).
#[inline(always)]
pub fn rk4<T: Real, const N: usize>(
    f: &impl Rhs<T, N>,
    r0: &Ref<T, N>,
    rh: &Ref<T, N>,
    r1: &Ref<T, N>,
    x: &State<T, N>,
    h: T,
    torque: bool,
) -> (State<T, N>, [T; N]) {
    let half = T::splat(0.5) * h;
    let two = T::splat(2.0);
    let refs = [r0, rh, rh, r1];
    let steps = [half, half, h];
    let weights = [T::splat(1.0), two, two, T::splat(1.0)];
    let mut k = [*x; 4];
    let mut tau = [T::splat(0.0); N];
    for s in 0..4 {
        let xs = if s == 0 {
            *x
        } else {
            x.plus(steps[s - 1], &k[s - 1])
        };
        let (ks, applied) = f.rhs(refs[s], &xs);
        k[s] = ks;
        if torque {
            for j in 0..N {
                tau[j] = tau[j] + weights[s] * applied[j];
            }
        }
    }
    let [k1, k2, k3, k4] = k;
    let sixth = h / T::splat(6.0);
    let mut y = *x;
    for j in 0..N {
        y.q[j] = x.q[j] + sixth * (k1.q[j] + two * k2.q[j] + two * k3.q[j] + k4.q[j]);
        y.qdot[j] =
            x.qdot[j] + sixth * (k1.qdot[j] + two * k2.qdot[j] + two * k3.qdot[j] + k4.qdot[j]);
        y.nu[j] = x.nu[j] + sixth * (k1.nu[j] + two * k2.nu[j] + two * k3.nu[j] + k4.nu[j]);
    }
    if torque {
        let six = T::splat(6.0);
        for j in 0..N {
            tau[j] = tau[j] / six;
        }
    }
    (y, tau)
}

/// One sample t_k of a zero-order-hold controller: it measures q + n_q and q̇ + n_q̇ and
/// returns the torque it holds until the next sample (limited as the arm receives it). A
/// stateful law's ν becomes ν_{k+1} = ν_k + Ts·ν̇_k (ν̇ after the anti-windup, if any).
#[inline(always)]
pub fn sample<T: Real, const N: usize, C: Law<T, N>, L: Limit<T, N>>(
    law: &C,
    limit: &L,
    ts: T,
    r: &Ref<T, N>,
    n_q: &[T; N],
    n_qdot: &[T; N],
    x: &mut State<T, N>,
) -> [T; N] {
    let mut qm = [T::default(); N];
    let mut qdot_m = [T::default(); N];
    for j in 0..N {
        qm[j] = x.q[j] + n_q[j];
        qdot_m[j] = x.qdot[j] + n_qdot[j];
    }
    let (tau, rate) = law.command(r, &qm, &qdot_m, &x.nu);
    let (applied, rate) = limit.apply(tau, rate);
    if C::STATEFUL {
        for j in 0..N {
            x.nu[j] = x.nu[j] + ts * rate[j];
        }
    }
    applied
}

/// The torque the arm receives at state x from a continuously evaluated law.
#[inline(always)]
pub fn applied_torque<T: Real, const N: usize, C: Law<T, N>, L: Limit<T, N>>(
    law: &C,
    limit: &L,
    r: &Ref<T, N>,
    x: &State<T, N>,
) -> [T; N] {
    let (tau, rate) = law.command(r, &x.q, &x.qdot, &x.nu);
    limit.apply(tau, rate).0
}

/// ‖e1‖ at a sample: the summand of eq. (10).
#[inline(always)]
pub fn tracking_error_norm<T: Real, const N: usize>(r: &Ref<T, N>, x: &State<T, N>) -> T {
    let e = r.qd[0] - x.q[0];
    let mut s = e * e;
    for j in 1..N {
        let e = r.qd[j] - x.q[j];
        s = s + e * e;
    }
    s.sqrt()
}

/// Σ_j a_j² (left to right).
#[inline(always)]
pub fn sum_sq<T: Real, const N: usize>(a: &[T; N]) -> T {
    let mut s = a[0] * a[0];
    for j in 1..N {
        s = s + a[j] * a[j];
    }
    s
}

/// max_j |a_j| (left to right).
#[inline(always)]
pub fn max_abs<T: Real, const N: usize>(a: &[T; N]) -> T {
    let mut m = a[0].abs();
    for j in 1..N {
        m = m.max_of(a[j].abs());
    }
    m
}

/// Σ_j |a_j − b_j| (left to right).
#[inline(always)]
pub fn l1_diff<T: Real, const N: usize>(a: &[T; N], b: &[T; N]) -> T {
    let mut s = (a[0] - b[0]).abs();
    for j in 1..N {
        s = s + (a[j] - b[j]).abs();
    }
    s
}
