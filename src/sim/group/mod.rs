//! The batched loop: up to [`GROUP`] gain sets integrated side by side on [`Lanes`], for any
//! [`Dynamics`] of N joints and any law, and reduced to their fitness and metrics.
//!
//! The law (RISE or a stateless one), the limit (none or clamped) and the control (continuous
//! or sampled) are chosen once per group and compiled into a specialised copy of one body,
//! `run_body`, for AVX-512, AVX2 or baseline x86-64, picked at run time. Rust never contracts a·b + c into an FMA, so every
//! path gives the same bits.

use crate::model::controller::Gains;
use crate::model::controller::{StaticKind, StaticLaw};
use crate::model::cost::{Cost, Metrics};
use crate::model::dynamics::Dynamics;
use crate::model::real::{JointValues, LaneVec, Lanes, Real, Same, LANES};
use crate::model::rise::{errors, RiseLaw};

pub use super::gains::GainSets;
use super::step::{
    l1_diff, max_abs, rk4, sample, sum_sq, tracking_error_norm, AnyLaw, Clamped, Held, Law, Limit,
    Live, Ref, State, Unlimited,
};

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
    /// Steps per controller sample; None for continuous control.
    pub sample_steps: Option<u64>,
    /// The sample period Ts \[s\] (0 for continuous control).
    pub ts: f64,
    /// The measurement noise of sample k: 2N values from 2N·k, n_q then n_q̇.
    pub noise: Option<&'a [f64]>,
    /// RK4 steps, each one sample of the MRSE.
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

/// The running sums of the metrics of one lane vector (see `model::cost`).
#[derive(Clone, Copy)]
struct MetricSums<V, const N: usize> {
    /// Σ ‖τ(t_i)‖².
    tau_sq: V,
    /// max |τ_j(t_i)|.
    peak: V,
    /// Σ ‖τ(t_{i+1}) − τ(t_i)‖₁.
    tv: V,
    /// max ‖e1(t_i)‖.
    max_e: V,
    /// τ(t_i) of the last sample.
    tau_prev: [V; N],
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

/// n_q and n_q̇ of sample k in every lane (0 without noise).
#[inline(always)]
fn noise_at<V: LaneVec, D, const N: usize>(p: &Problem<D, N>, k: usize) -> ([V; N], [V; N]) {
    let mut n_q = [V::splat(0.0); N];
    let mut n_qdot = [V::splat(0.0); N];
    if let Some(n) = p.noise {
        for j in 0..N {
            n_q[j] = V::splat(n[2 * N * k + j]);
            n_qdot[j] = V::splat(n[2 * N * k + N + j]);
        }
    }
    (n_q, n_qdot)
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

/// The loop itself, written once: every step of every live lane vector, its MRSE term, its
/// metrics, divergence, and the results.
#[inline(always)]
fn run_body<D: Dynamics<N>, const N: usize, V: LaneVec, C: Law<V, N>, L: Limit<V, N>>(
    p: &Problem<D, N>,
    blocks: usize,
    laws: &[C; BLOCKS],
    limit: L,
    out: Outputs,
    mut observe: Option<&mut Observer<N, V>>,
    // Whether a zero-order-hold controller holds τ between samples (`p.sample_steps`): a
    // constant in every copy but `simulate_problem_any`'s.
    sampled: bool,
) {
    let with_metrics = out.metrics.is_some() || !p.cost.is_mrse();
    let ts = V::splat(p.ts);
    let zero = V::splat(0.0);
    let x0 = State {
        q: p.q0.map(V::splat),
        qdot: p.qdot0.map(V::splat),
        nu: [zero; N],
    };
    let mut x = [x0; BLOCKS];
    // The torque a sampled controller holds.
    let mut held = [[zero; N]; BLOCKS];
    let mut ref0 = (p.reference)(0.0).splat::<V>();
    if sampled {
        let (n_q, n_qdot) = noise_at::<V, D, N>(p, 0);
        for b in 0..blocks {
            held[b] = sample(&laws[b], &limit, ts, &ref0, &n_q, &n_qdot, &mut x[b]);
        }
    }
    // 1.0 while a lane is alive, 0.0 once it diverged.
    let mut alive = [V::splat(1.0); BLOCKS];
    let mut live_blocks = blocks;
    // The MRSE sums in f64, whatever the lanes' type.
    let mut sum = [V::Sums::default(); BLOCKS];
    let mut sums = [MetricSums {
        tau_sq: zero,
        peak: zero,
        tv: zero,
        max_e: zero,
        tau_prev: [zero; N],
    }; BLOCKS];

    let n = p.steps;
    let h = p.dt;
    let hl = V::splat(h);
    let bound = p.divergence_bound;
    for i in 0..n {
        let t0 = i as f64 * h;
        let t1 = (i + 1) as f64 * h;
        let refh = (p.reference)(t0 + 0.5 * h).splat::<V>();
        let ref1 = (p.reference)(t1).splat::<V>();
        // A sampled controller samples again at t_{i+1}: sample k.
        let sample_k = p
            .sample_steps
            .filter(|m| (i + 1) % m == 0)
            .map(|m| (i + 1) / m);
        for b in 0..blocks {
            if alive[b] == zero {
                continue;
            }
            // The torque the arm received over this step, where a metric or the record reads
            // it: the one held since the last sample, or the live law's stages averaged.
            let torque = with_metrics || (b == 0 && observe.is_some());
            let (mut xn, stage_tau) = if sampled {
                let f = Held {
                    dynamics: p.dynamics,
                    tau: &held[b],
                };
                rk4(&f, &ref0, &refh, &ref1, &x[b], hl, false)
            } else {
                let f = Live {
                    dynamics: p.dynamics,
                    law: &laws[b],
                    limit: &limit,
                };
                rk4(&f, &ref0, &refh, &ref1, &x[b], hl, torque)
            };
            let tau = if sampled && torque {
                held[b]
            } else {
                stage_tau
            };
            if let Some(k) = sample_k {
                let (n_q, n_qdot) = noise_at::<V, D, N>(p, k as usize);
                held[b] = sample(&laws[b], &limit, ts, &ref1, &n_q, &n_qdot, &mut xn);
            }
            let norm = tracking_error_norm(&ref1, &xn);
            if with_metrics {
                sums[b].add(&tau, norm, i > 0);
            }
            let died = kill_diverged(&xn, &mut alive[b], &mut sum[b], norm, bound);
            x[b] = xn;
            if b == 0 && alive[0].get(0) == 1.0 {
                if let Some(obs) = observe.as_deref_mut() {
                    obs(t1, &x[0], &tau, &ref1);
                }
            }
            if died {
                park_dead(&mut x[b], &x0, &alive[b]);
                if alive[b] == zero {
                    live_blocks -= 1;
                }
            }
        }
        if live_blocks == 0 {
            break;
        }
        ref0 = ref1;
    }
    write_outputs(p, out, &sum, &alive, &sums, with_metrics);
}

impl<V: LaneVec, const N: usize> MetricSums<V, N> {
    /// Adds the sample of one step: the torque τ(t_i) the arm received and ‖e1‖; `tv`
    /// counts from the second sample on.
    #[inline(always)]
    fn add(&mut self, tau: &[V; N], norm: V, second: bool) {
        self.tau_sq = self.tau_sq + sum_sq(tau);
        self.peak = self.peak.max_of(max_abs(tau));
        if second {
            self.tv = self.tv + l1_diff(tau, &self.tau_prev);
        }
        self.tau_prev = *tau;
        self.max_e = self.max_e.max_of(norm);
    }
}

/// Marks dead the lanes of `alive` whose state `xn` left the bound (or is not finite) and adds
/// ‖e1‖ to the MRSE sum of those still alive; whether a lane died.
#[inline(always)]
fn kill_diverged<V: LaneVec, const N: usize>(
    xn: &State<V, N>,
    alive: &mut V,
    sum: &mut V::Sums,
    norm: V,
    bound: f64,
) -> bool {
    let mut died = false;
    for l in 0..V::WIDTH {
        let mut ok = true;
        for j in 0..N {
            ok &= xn.q[j].get(l).abs() <= bound;
            ok &= xn.qdot[j].get(l).abs() <= bound;
            ok &= xn.nu[j].get(l).abs() <= bound;
        }
        if alive.get(l) == 1.0 && !ok {
            alive.set(l, 0.0);
            died = true;
        }
        if alive.get(l) == 1.0 {
            sum[l] += norm.get(l);
        }
    }
    died
}

/// Parks the dead lanes of `x` at x(0): finite, and never counted again.
#[inline(always)]
fn park_dead<V: LaneVec, const N: usize>(x: &mut State<V, N>, x0: &State<V, N>, alive: &V) {
    for l in 0..V::WIDTH {
        if alive.get(l) == 0.0 {
            for j in 0..N {
                x.q[j].set(l, x0.q[j].get(l));
                x.qdot[j].set(l, x0.qdot[j].get(l));
                x.nu[j].set(l, x0.nu[j].get(l));
            }
        }
    }
}

/// The results of the gain sets into `out`: each one's metrics from its sums (the MRSE alone
/// without metrics), its fitness, and +∞ / [`Metrics::DIVERGED`] for a diverged run.
#[inline(always)]
fn write_outputs<D, const N: usize, V: LaneVec>(
    p: &Problem<D, N>,
    mut out: Outputs,
    sum: &[V::Sums; BLOCKS],
    alive: &[V; BLOCKS],
    sums: &[MetricSums<V, N>; BLOCKS],
    with_metrics: bool,
) {
    let n_gains = out
        .fitness
        .as_ref()
        .map(|f| f.len())
        .or(out.metrics.as_ref().map(|m| m.len()))
        .unwrap_or(0);
    let n = p.steps;
    let inv_t = 1.0 / p.horizon;
    for k in 0..n_gains {
        let (b, l) = (k / V::WIDTH, k % V::WIDTH);
        let v = sum[b][l] / n as f64;
        let ok = alive[b].get(l) == 1.0 && v.is_finite();
        let metrics = if !ok {
            Metrics::DIVERGED
        } else if with_metrics {
            let m = &sums[b];
            Metrics {
                mrse: v,
                rms_tau: (m.tau_sq.get(l) / n as f64).sqrt(),
                peak_tau: m.peak.get(l),
                tv_tau: m.tv.get(l) * inv_t,
                max_e: m.max_e.get(l),
            }
        } else {
            Metrics {
                mrse: v,
                ..Metrics::DIVERGED
            }
        };
        if let Some(f) = out.fitness.as_deref_mut() {
            f[k] = if !ok {
                f64::INFINITY
            } else if with_metrics {
                p.cost.of(&metrics)
            } else {
                v
            };
        }
        if let Some(m) = out.metrics.as_deref_mut() {
            m[k] = metrics;
        }
    }
}
