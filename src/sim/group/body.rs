//! The loop itself, written once ([`run_body`]): every step of every live lane vector, its
//! MRSE term, its metrics, divergence, and the results; compiled into the copies the parent
//! module picks per law, limit, control and instruction set.

use crate::model::cost::Metrics;
use crate::model::dynamics::Dynamics;
use crate::model::real::LaneVec;

use super::{Observer, Outputs, Problem, BLOCKS};
use crate::model::scenario::Integrator;
use crate::sim::step::{
    l1_diff, max_abs, rk4, sample, semi_implicit, sum_sq, tracking_error_norm, Held, Law, Limit,
    Live, Ref, State,
};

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

/// n_q and n_q̇ of sample k in every lane (0 without noise).
#[inline(always)]
pub(super) fn noise_at<V: LaneVec, D, const N: usize>(
    p: &Problem<D, N>,
    k: usize,
) -> ([V; N], [V; N]) {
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

/// The loop itself, written once: every step of every live lane vector, its MRSE term, its
/// metrics, divergence, and the results.
#[inline(always)]
pub(super) fn run_body<D: Dynamics<N>, const N: usize, V: LaneVec, C: Law<V, N>, L: Limit<V, N>>(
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
    let mut setpoint = ref0;
    for i in 0..n {
        let t0 = i as f64 * h;
        let t1 = (i + 1) as f64 * h;
        let refh = (p.reference)(t0 + 0.5 * h).splat::<V>();
        let ref1 = (p.reference)(t1).splat::<V>();
        // What the law sees at the stages: the reference there, or the held setpoint.
        let at_setpoint = held_setpoint(p.setpoint_steps, i, &mut setpoint, [&ref0, &refh, &ref1]);
        let stages = match &at_setpoint {
            None => [&ref0, &refh, &ref1],
            Some(s) => [&s[0], &s[1], &s[2]],
        };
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
            let (mut xn, stage_tau) = step(
                p,
                (&laws[b], &limit, &held[b]),
                &x[b],
                [&ref0, &refh, &ref1],
                stages,
                hl,
                (sampled, torque),
            );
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

/// One step of one lane vector's state x of size h, and the torque its arm received: RK4 (of
/// the held torque between the true references `refs`, or of the live law between the
/// references its `stages` see), or MuJoCo's semi-implicit Euler at the step's start
/// (`implicitfast` taking the position law's kv implicitly). `(sampled, torque)`: whether the
/// torque is held, and whether the live law's torque is wanted.
#[inline(always)]
fn step<D: Dynamics<N>, const N: usize, V: LaneVec, C: Law<V, N>, L: Limit<V, N>>(
    p: &Problem<D, N>,
    (law, limit, held): (&C, &L, &[V; N]),
    x: &State<V, N>,
    refs: [&Ref<V, N>; 3],
    stages: [&Ref<V, N>; 3],
    h: V,
    (sampled, torque): (bool, bool),
) -> (State<V, N>, [V; N]) {
    let held_f = Held {
        dynamics: p.dynamics,
        tau: held,
    };
    let live_f = Live {
        dynamics: p.dynamics,
        law,
        limit,
    };
    let kv = p.integrator == Integrator::ImplicitFast;
    match (p.integrator, sampled) {
        (Integrator::Rk4, true) => rk4(&held_f, refs[0], refs[1], refs[2], x, h, false),
        (Integrator::Rk4, false) => rk4(&live_f, stages[0], stages[1], stages[2], x, h, torque),
        (_, true) => semi_implicit(&held_f, refs[0], x, h, kv),
        (_, false) => semi_implicit(&live_f, stages[0], x, h, kv),
    }
}

/// Step i's stages' references under a setpoint held over `steps` steps (`hold =
/// "setpoint"`; None: the reference itself): q_d and q̇_d of the last sample, which step i
/// takes when it is one, and τ_d of the stage's own time.
#[inline(always)]
fn held_setpoint<V: LaneVec, const N: usize>(
    steps: Option<u64>,
    i: u64,
    setpoint: &mut Ref<V, N>,
    stages: [&Ref<V, N>; 3],
) -> Option<[Ref<V, N>; 3]> {
    if i.is_multiple_of(steps?) {
        *setpoint = *stages[0];
    }
    Some(stages.map(|r| Ref {
        qd: setpoint.qd,
        qd_dot: setpoint.qd_dot,
        tau_d: r.tau_d,
    }))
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
