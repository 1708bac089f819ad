//! The batched loop: up to [`GROUP`] gain sets integrated side by side on [`Lanes`], for any
//! [`Dynamics`] of N joints and any law, and reduced to their fitness and metrics.
//!
//! The law (RISE or a stateless one), the limit (none or clamped) and the control (continuous
//! or sampled) are chosen once per group and compiled into a specialised copy of one body,
//! `run_body` (in `body.rs`), for AVX-512, AVX2 or baseline x86-64, picked at run time. Rust
//! never contracts a·b + c into an FMA, so every path gives the same bits.

mod body;

use crate::model::controller::Gains;
use crate::model::controller::{StaticKind, StaticLaw};
use crate::model::cost::{Cost, Metrics};
use crate::model::dynamics::Dynamics;
use crate::model::real::{JointValues, LaneVec, Lanes, Real, Same, LANES};
use crate::model::rise::{errors, RiseLaw};
use crate::model::scenario::Integrator;

pub use super::gains::GainSets;
use super::step::{AnyLaw, Clamped, Law, Limit, Ref, State, Unlimited};
use body::{noise_at, run_body};

/// Lane vectors integrated in lockstep; the reference, the same for all of them, is computed
/// once per stage time for the whole group.
pub const BLOCKS: usize = 8;
/// Gain sets per group.
pub const GROUP: usize = BLOCKS * LANES;

/// Everything the batched loop needs but the gains, as plain data: what a closed loop of any
/// model hands to [`simulate_problem`].
pub struct Problem<'a, D, const N: usize> {
    /// The arm.
    pub dynamics: &'a D,
    /// q_d, q̇_d and τ_d at time t.
    pub reference: &'a dyn Fn(f64) -> Ref<f64, N>,
    /// Initial q.
    pub q0: [f64; N],
    /// Initial q̇.
    pub qdot0: [f64; N],
    /// The controller's α1 scalar, for gain sets that do not carry their own.
    pub alpha1: f64,
    /// A stateless law (PD, SMC, SMC-sat) instead of RISE.
    pub static_kind: Option<StaticKind>,
    /// Per-joint torque limits.
    pub limit: Option<[f64; N]>,
    /// Conditional anti-windup on clamped joints.
    pub anti_windup: bool,
    /// Steps per controller sample of a law whose torque is held; None for continuous
    /// control.
    pub sample_steps: Option<u64>,
    /// Steps per sample of a setpoint held over the sample period (`hold = "setpoint"`): the
    /// law is evaluated at every stage, on q_d and q̇_d of the last sample.
    pub setpoint_steps: Option<u64>,
    /// The sample period Ts \[s\] (0 for continuous control).
    pub ts: f64,
    /// The measurement noise of sample k: 2N values from 2N·k, n_q then n_q̇.
    pub noise: Option<&'a [f64]>,
    /// How each step is integrated.
    pub integrator: Integrator,
    /// Steps, each one sample of the MRSE.
    pub steps: u64,
    /// The step dt \[s\].
    pub dt: f64,
    /// The horizon T \[s\].
    pub horizon: f64,
    /// A run is diverged once a state component exceeds this in magnitude.
    pub divergence_bound: f64,
    /// What a run is scored by.
    pub cost: &'a Cost,
}

/// What an observer sees after each step: t_i, then block 0's state, the torque its arm
/// receives at t_i and the reference (lane 0 is the first gain set).
pub type Observer<'a, const N: usize, V = Lanes> =
    dyn FnMut(f64, &State<V, N>, &[V; N], &Ref<V, N>) + 'a;

/// Where the batched loop writes its results: the fitness of each gain set (the MRSE, or the
/// `[cost]`'s weighted sum), its metrics, or both; +∞ for a diverged run.
pub struct Outputs<'a> {
    /// One fitness per gain set.
    pub fitness: Option<&'a mut [f64]>,
    /// One set of metrics per gain set.
    pub metrics: Option<&'a mut [Metrics]>,
}

/// Integrates up to [`GROUP`] gain sets of `p` side by side into `out`.
pub fn simulate_problem<D: Dynamics<N>, const N: usize>(
    p: &Problem<D, N>,
    gains: &[Gains],
    out: Outputs,
    observe: Option<&mut Observer<N>>,
) {
    let n_gains = gains.len();
    assert!(n_gains <= GROUP && n_gains > 0);
    assert!(out.fitness.as_ref().is_none_or(|f| f.len() == n_gains));
    assert!(out.metrics.as_ref().is_none_or(|m| m.len() == n_gains));
    let blocks = n_gains.div_ceil(LANES);
    let limit = p.limit.map(|l| Clamped {
        limit: l.map(Lanes::splat),
        anti_windup: p.anti_windup,
    });
    // Every loop but the paper's runs the clamped law: an infinite limit clamps nothing
    // (clamp(τ, −∞, ∞) = τ, NaN included) and anti-windup needs a limit, so the bits are those
    // of an unlimited law, and the kernel is compiled in five copies, not eight.
    let free = Clamped {
        limit: [Lanes::splat(f64::INFINITY); N],
        anti_windup: false,
    };
    match p.static_kind {
        None => {
            let laws = rise_laws::<Lanes, D, N, Same<Lanes>>(p, GainSets::Shared(gains));
            match (limit, p.sample_steps) {
                // The paper's loop: its own copy, with nothing clamped.
                (None, None) => run::<_, N, _, _, false>(p, blocks, &laws, Unlimited, out, observe),
                (l, None) => {
                    run::<_, N, _, _, false>(p, blocks, &laws, l.unwrap_or(free), out, observe)
                }
                (l, Some(_)) => {
                    run::<_, N, _, _, true>(p, blocks, &laws, l.unwrap_or(free), out, observe)
                }
            }
        }
        Some(k) => {
            let laws = static_laws::<Lanes, Same<Lanes>>(k, GainSets::Shared(gains));
            let l = limit.unwrap_or(free);
            match p.sample_steps {
                None => run::<_, N, _, _, false>(p, blocks, &laws, l, out, observe),
                Some(_) => run::<_, N, _, _, true>(p, blocks, &laws, l, out, observe),
            }
        }
    }
}

/// [`simulate_problem`] compiled once per joint count rather than once per law, limit and
/// control: the law is an [`AnyLaw`] chosen per call, every limit is clamped (an infinite one
/// is the identity, bit for bit) and sampling is a run-time flag. For dynamics whose q̈ costs
/// far more than the law (a URDF chain), which would otherwise compile into many large copies.
///
/// The gains are per joint in the law (`[Lanes; N]`), shared ones copied to every joint: the
/// same bits as a shared law.
pub fn simulate_problem_any<D: Dynamics<N>, const N: usize, V: LaneVec>(
    p: &Problem<D, N>,
    gains: GainSets,
    out: Outputs,
    observe: Option<&mut Observer<N, V>>,
) {
    let n_gains = gains.len();
    assert!(n_gains <= BLOCKS * V::WIDTH && n_gains > 0);
    assert!(out.fitness.as_ref().is_none_or(|f| f.len() == n_gains));
    assert!(out.metrics.as_ref().is_none_or(|m| m.len() == n_gains));
    let blocks = n_gains.div_ceil(V::WIDTH);
    let limit = Clamped {
        limit: match p.limit {
            Some(l) => l.map(V::splat),
            None => [V::splat(f64::INFINITY); N],
        },
        anti_windup: p.anti_windup && p.limit.is_some(),
    };
    let mut laws = [AnyLaw::Static(StaticLaw::<V, [V; N]>::default()); BLOCKS];
    match p.static_kind {
        None => {
            let rise = rise_laws::<V, D, N, [V; N]>(p, gains);
            for b in 0..BLOCKS {
                laws[b] = AnyLaw::Rise(rise[b]);
            }
        }
        Some(k) => {
            let st = static_laws::<V, [V; N]>(k, gains);
            for b in 0..BLOCKS {
                laws[b] = AnyLaw::Static(st[b]);
            }
        }
    }
    let sampled = p.sample_steps.is_some();
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the features were detected above.
            return unsafe {
                run_any_avx512::<D, N, V>(p, blocks, &laws, limit, out, observe, sampled)
            };
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the features were detected above.
            return unsafe {
                run_any_avx2::<D, N, V>(p, blocks, &laws, limit, out, observe, sampled)
            };
        }
    }
    run_body(p, blocks, &laws, limit, out, observe, sampled)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
fn run_any_avx512<D: Dynamics<N>, const N: usize, V: LaneVec>(
    p: &Problem<D, N>,
    blocks: usize,
    laws: &[AnyLaw<V, N>; BLOCKS],
    limit: Clamped<V, N>,
    out: Outputs,
    observe: Option<&mut Observer<N, V>>,
    sampled: bool,
) {
    run_body(p, blocks, laws, limit, out, observe, sampled)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_any_avx2<D: Dynamics<N>, const N: usize, V: LaneVec>(
    p: &Problem<D, N>,
    blocks: usize,
    laws: &[AnyLaw<V, N>; BLOCKS],
    limit: Clamped<V, N>,
    out: Outputs,
    observe: Option<&mut Observer<N, V>>,
    sampled: bool,
) {
    run_body(p, blocks, laws, limit, out, observe, sampled)
}

/// RISE's law per lane vector: its gains, α1 (the controller's or the gain set's own) and
/// e2(0) from what the controller measures at t = 0 (the true state, unless a sampled
/// controller reads it with noise). Lanes past the last gain set repeat it.
fn rise_laws<V: LaneVec, D, const N: usize, G: JointValues<V>>(
    p: &Problem<D, N>,
    gains: GainSets,
) -> [RiseLaw<V, N, G>; BLOCKS] {
    let n_gains = gains.len();
    let blocks = n_gains.div_ceil(V::WIDTH);
    let (n_q, n_qdot) = noise_at::<V, D, N>(p, 0);
    let r0 = (p.reference)(0.0).splat::<V>();
    let mut q0_m = [V::default(); N];
    let mut qdot0_m = [V::default(); N];
    for j in 0..N {
        q0_m[j] = V::splat(p.q0[j]) + n_q[j];
        qdot0_m[j] = V::splat(p.qdot0[j]) + n_qdot[j];
    }
    let mut laws = [RiseLaw::<V, N, G>::default(); BLOCKS];
    for (b, law) in laws.iter_mut().enumerate().take(blocks) {
        let slot = |s: usize, or: f64| G::from_fn(|j| lane(&gains, s, j, or, b));
        let alpha1 = slot(3, p.alpha1);
        let e2_0 = errors(alpha1, &r0.qd, &r0.qd_dot, &q0_m, &qdot0_m).e2;
        *law = RiseLaw::new(slot(0, 0.0), slot(1, 0.0), slot(2, 0.0), alpha1, e2_0);
    }
    laws
}

/// A stateless law of `kind` per lane vector.
fn static_laws<V: LaneVec, G: JointValues<V>>(
    kind: StaticKind,
    gains: GainSets,
) -> [StaticLaw<V, G>; BLOCKS] {
    let blocks = gains.len().div_ceil(V::WIDTH);
    let mut laws = [StaticLaw::<V, G>::default(); BLOCKS];
    for (b, law) in laws.iter_mut().enumerate().take(blocks) {
        let slot = |s: usize, or: f64| G::from_fn(|j| lane(&gains, s, j, or, b));
        *law = StaticLaw::new(kind, slot(0, 0.0), slot(1, 0.0), slot(2, 0.0), slot(3, 1.0));
    }
    laws
}

/// Slot `slot` at joint `joint` of each gain set of lane vector b (`or` where a set has no
/// such slot); lanes past the last gain set repeat it (their results are dropped).
fn lane<V: LaneVec>(gains: &GainSets, slot: usize, joint: usize, or: f64, b: usize) -> V {
    let n = gains.len();
    V::from_fn(|l| {
        gains
            .slot((b * V::WIDTH + l).min(n - 1), slot, joint)
            .unwrap_or(or)
    })
}

/// [`run_body`] for the widest registers this CPU has.
fn run<
    D: Dynamics<N>,
    const N: usize,
    C: Law<Lanes, N>,
    L: Limit<Lanes, N>,
    const SAMPLED: bool,
>(
    p: &Problem<D, N>,
    blocks: usize,
    laws: &[C; BLOCKS],
    limit: L,
    out: Outputs,
    observe: Option<&mut Observer<N>>,
) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the features were detected above.
            return unsafe {
                run_avx512::<D, N, C, L, SAMPLED>(p, blocks, laws, limit, out, observe)
            };
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the features were detected above.
            return unsafe {
                run_avx2::<D, N, C, L, SAMPLED>(p, blocks, laws, limit, out, observe)
            };
        }
    }
    run_body(p, blocks, laws, limit, out, observe, SAMPLED)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
fn run_avx512<
    D: Dynamics<N>,
    const N: usize,
    C: Law<Lanes, N>,
    L: Limit<Lanes, N>,
    const SAMPLED: bool,
>(
    p: &Problem<D, N>,
    blocks: usize,
    laws: &[C; BLOCKS],
    limit: L,
    out: Outputs,
    observe: Option<&mut Observer<N>>,
) {
    run_body(p, blocks, laws, limit, out, observe, SAMPLED)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_avx2<
    D: Dynamics<N>,
    const N: usize,
    C: Law<Lanes, N>,
    L: Limit<Lanes, N>,
    const SAMPLED: bool,
>(
    p: &Problem<D, N>,
    blocks: usize,
    laws: &[C; BLOCKS],
    limit: L,
    out: Outputs,
    observe: Option<&mut Observer<N>>,
) {
    run_body(p, blocks, laws, limit, out, observe, SAMPLED)
}
