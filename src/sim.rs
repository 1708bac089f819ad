//! The CPU reference: the closed loop of eqs. (1) and (5)–(8) integrated by classic RK4 on
//! the 9-state x = [q, q̇, ν], and its MRSE (eq. 10).
//!
//! Stage by stage this is the twin of `shaders/closed_loop.wgsl`: `closed_loop_rhs`,
//! `rk4_step` and the sample loop of `simulate_group` have the same names and take the same RK4
//! stages there; the shader carries the state as deviations from the reference (see its
//! header), which in exact arithmetic is the same computation.
//!
//! The model is written once, generic over [`Real`]: `f64` for single runs and analysis,
//! [`Lanes`] (8 runs in one AVX-512 register) for the batch, which [`simulate_group`] compiles
//! for AVX-512, AVX2 or baseline x86-64 and picks at run time.
//!
//! Choices the paper leaves open, made here:
//! - the sign term is evaluated at every RK4 stage (no zero-order hold), unless
//!   `controller.sample_period` asks for a sampled controller (see [`sample_law`]);
//! - the MRSE averages ‖e1(t_i)‖ over the N = T/dt samples t_i = i·dt, i = 1..N (t = 0 is
//!   excluded);
//! - a run is diverged once a state component exceeds `scenario.divergence_bound` (1e6 by
//!   default) in magnitude or stops being finite: its integration stops and its fitness is +∞.

use std::sync::Arc;

use crate::error::{Error, Result};
use crate::model::controller::StaticLaw;
use crate::model::cost::{Cost, Metrics};
use crate::model::real::{each, Lanes, Real, LANES};
use crate::model::rise::{errors, AntiWindup, ControllerParams, Gains, RiseLaw};
use crate::model::robot::{forward_dynamics, Plant, RobotParams};
use crate::model::scenario::Scenario;

/// Everything a closed-loop run needs except the gains: validated once.
#[derive(Clone, Debug)]
pub struct ClosedLoop {
    /// The arm's parameters (Table 1).
    pub robot: RobotParams,
    /// The constants of the dynamics derived from `robot` (d1..d6 of eq. 3, gravity terms).
    pub plant: Plant,
    /// The task: q_d, τ_d, initial state, horizon, step and divergence bound.
    pub scenario: Scenario,
    /// The controller's untuned settings (α1; torque limits, sample period).
    pub controller: ControllerParams,
    /// What a run is scored by (the paper's MRSE unless `[cost]` says otherwise).
    pub cost: Cost,
    /// The measurement noise of every controller sample, drawn once from
    /// `scenario.noise` (None without noise).
    pub noise: Option<Arc<[[f64; 6]]>>,
}

impl ClosedLoop {
    /// Validates the three parts and derives the plant; the error names the first bad value.
    /// The cost is the paper's MRSE ([`ClosedLoop::with_cost`] changes it).
    pub fn new(
        robot: &RobotParams,
        scenario: &Scenario,
        controller: &ControllerParams,
    ) -> Result<Self> {
        robot.validate()?;
        scenario.validate()?;
        controller.validate()?;
        let sample_steps = match controller.sample_period {
            None => None,
            Some(ts) => Some(sample_steps(ts, scenario.dt, scenario.horizon)?),
        };
        let noise = match (&scenario.noise, sample_steps) {
            (None, _) => None,
            (Some(_), None) => {
                return Err(Error::config(
                    "scenario.noise needs controller.sample_period: noise is added to what a sampled controller measures",
                ))
            }
            (Some(n), Some(m)) => {
                n.validate()?;
                Some(n.realization((scenario.steps() / m) as usize + 1).into())
            }
        };
        Ok(ClosedLoop {
            robot: robot.clone(),
            plant: Plant::new(robot),
            scenario: scenario.clone(),
            controller: controller.clone(),
            cost: Cost::default(),
            noise,
        })
    }

    /// The same closed loop scored by `cost` (validated).
    pub fn with_cost(mut self, cost: Cost) -> Result<Self> {
        cost.validate()?;
        self.cost = cost;
        Ok(self)
    }

    /// N = T/dt, the RK4 steps of one run and the samples of its MRSE (eq. 10).
    pub fn steps(&self) -> u64 {
        self.scenario.steps()
    }

    /// Steps per controller sample, Ts/dt; None for the paper's continuous law.
    pub fn sample_steps(&self) -> Option<u64> {
        let ts = self.controller.sample_period?;
        Some((ts / self.scenario.dt).round() as u64)
    }

    /// Whether this is the paper's closed loop: continuous, unlimited control scored by the
    /// MRSE alone (no real-arm feature on).
    pub fn is_paper_loop(&self) -> bool {
        self.controller.torque_limit.is_none()
            && self.controller.sample_period.is_none()
            && self.cost.is_mrse()
            && self.controller.kind.is_rise()
    }
}

/// Ts/dt, refused unless Ts is a whole multiple of dt no longer than the horizon.
fn sample_steps(ts: f64, dt: f64, horizon: f64) -> Result<u64> {
    let m = ts / dt;
    if m.round() < 1.0 || (m - m.round()).abs() > 1e-6 * m.max(1.0) {
        return Err(Error::config(format!(
            "sample_period ({ts}) must be a whole multiple of dt ({dt})"
        )));
    }
    if ts > horizon {
        return Err(Error::config(format!(
            "sample_period ({ts}) must not exceed the horizon ({horizon})"
        )));
    }
    Ok(m.round() as u64)
}

/// x = [q1, q2, q3, q̇1, q̇2, q̇3, ν1, ν2, ν3].
pub type State<T> = [T; 9];

#[inline(always)]
fn split<T: Copy>(x: &State<T>) -> ([T; 3], [T; 3], [T; 3]) {
    ([x[0], x[1], x[2]], [x[3], x[4], x[5]], [x[6], x[7], x[8]])
}

/// q_d, q̇_d and τ_d at one instant in the model's number type (the same in every lane).
#[derive(Clone, Copy, Debug)]
pub struct Ref<T> {
    /// Desired joint angles q_d \[rad\].
    pub qd: [T; 3],
    /// Desired joint velocities q̇_d [rad/s].
    pub qd_dot: [T; 3],
    /// Disturbance torques τ_d [N m] (eq. 1).
    pub tau_d: [T; 3],
}

impl<T: Real> Ref<T> {
    /// The scenario's reference at time `t` \[s\], in every lane.
    #[inline(always)]
    pub fn at(scenario: &Scenario, t: f64) -> Ref<T> {
        let r = scenario.reference(t);
        Ref {
            qd: r.qd.map(T::splat),
            qd_dot: r.qd_dot.map(T::splat),
            tau_d: r.tau_d.map(T::splat),
        }
    }
}

/// ẋ = [q̇, q̈, ν̇] of the closed loop at reference r.
#[inline(always)]
pub fn closed_loop_rhs<T: Real>(
    plant: &Plant,
    law: &RiseLaw<T>,
    r: &Ref<T>,
    x: &State<T>,
) -> State<T> {
    let (q, qdot, nu) = split(x);
    let err = errors(law.alpha1, &r.qd, &r.qd_dot, &q, &qdot);
    let tau = law.torque(&err.e2, &nu);
    let qddot = forward_dynamics(plant, &q, &qdot, &tau, &r.tau_d);
    let nu_dot = law.nu_dot(&err.e2);
    [
        qdot[0], qdot[1], qdot[2], qddot[0], qddot[1], qddot[2], nu_dot[0], nu_dot[1], nu_dot[2],
    ]
}

/// The closed loop with per-joint torque limits: the arm receives clamp(τ, −L, L); ν̇ as in
/// eq. (8), or held at 0 on a clamped joint while it would push further into the limit
/// (`anti_windup`).
#[inline(always)]
pub fn closed_loop_rhs_limited<T: Real>(
    plant: &Plant,
    law: &RiseLaw<T>,
    limit: &[T; 3],
    anti_windup: bool,
    r: &Ref<T>,
    x: &State<T>,
) -> State<T> {
    let (q, qdot, nu) = split(x);
    let err = errors(law.alpha1, &r.qd, &r.qd_dot, &q, &qdot);
    let tau = law.torque(&err.e2, &nu);
    let applied: [T; 3] = each(|j| tau[j].clamp_abs(limit[j]));
    let qddot = forward_dynamics(plant, &q, &qdot, &applied, &r.tau_d);
    let mut nu_dot = law.nu_dot(&err.e2);
    if anti_windup {
        nu_dot = each(|j| nu_dot[j].unless_winding(tau[j], limit[j]));
    }
    [
        qdot[0], qdot[1], qdot[2], qddot[0], qddot[1], qddot[2], nu_dot[0], nu_dot[1], nu_dot[2],
    ]
}

/// The arm under a held torque (a sampled controller between samples): ν is constant.
#[inline(always)]
pub fn held_rhs<T: Real>(plant: &Plant, tau: &[T; 3], r: &Ref<T>, x: &State<T>) -> State<T> {
    let (q, qdot, _) = split(x);
    let qddot = forward_dynamics(plant, &q, &qdot, tau, &r.tau_d);
    let z = T::splat(0.0);
    [
        qdot[0], qdot[1], qdot[2], qddot[0], qddot[1], qddot[2], z, z, z,
    ]
}

/// The torque the arm receives at state x from the continuous law: eq. (8), clamped where
/// limited.
#[inline(always)]
pub fn applied_torque<T: Real>(
    law: &RiseLaw<T>,
    limit: Option<&[T; 3]>,
    r: &Ref<T>,
    x: &State<T>,
) -> [T; 3] {
    let (q, qdot, nu) = split(x);
    let err = errors(law.alpha1, &r.qd, &r.qd_dot, &q, &qdot);
    let tau = law.torque(&err.e2, &nu);
    match limit {
        Some(l) => each(|j| tau[j].clamp_abs(l[j])),
        None => tau,
    }
}

/// One sample t_k of the zero-order-hold controller: it measures q + n_q and q̇ + n_q̇
/// (`n` = [n_q, n_q̇]), forms e2_k, and returns the torque it holds until the next sample,
/// τ_k = (ks+1)(e2_k − e2_0) + ν_k (clamped where limited); ν in `x` becomes
/// ν_{k+1} = ν_k + Ts·[(ks+1) α2 e2_k + β1 sgn(e2_k)] (that rate held at 0 on a clamped joint
/// pushing further into its limit, with conditional anti-windup).
#[inline(always)]
pub fn sample_law<T: Real>(
    law: &RiseLaw<T>,
    limit: Option<&[T; 3]>,
    anti_windup: bool,
    ts: T,
    r: &Ref<T>,
    n: &[T; 6],
    x: &mut State<T>,
) -> [T; 3] {
    let (q, qdot, nu) = split(x);
    let qm: [T; 3] = each(|j| q[j] + n[j]);
    let qdot_m: [T; 3] = each(|j| qdot[j] + n[3 + j]);
    let e2 = errors(law.alpha1, &r.qd, &r.qd_dot, &qm, &qdot_m).e2;
    let tau = law.torque(&e2, &nu);
    let mut rate = law.nu_dot(&e2);
    let applied = match limit {
        Some(l) => {
            if anti_windup {
                rate = each(|j| rate[j].unless_winding(tau[j], l[j]));
            }
            each(|j| tau[j].clamp_abs(l[j]))
        }
        None => tau,
    };
    for j in 0..3 {
        x[6 + j] = nu[j] + ts * rate[j];
    }
    applied
}

/// The closed loop under a stateless law (PD, SMC, SMC-sat; `model::controller`): τ from e1
/// and ė1, clamped where limited; ν stays 0.
#[inline(always)]
pub fn static_rhs<T: Real>(
    plant: &Plant,
    law: &StaticLaw<T>,
    limit: Option<&[T; 3]>,
    r: &Ref<T>,
    x: &State<T>,
) -> State<T> {
    let (q, qdot, _) = split(x);
    let tau = static_torque(law, limit, r, &q, &qdot);
    let qddot = forward_dynamics(plant, &q, &qdot, &tau, &r.tau_d);
    let z = T::splat(0.0);
    [
        qdot[0], qdot[1], qdot[2], qddot[0], qddot[1], qddot[2], z, z, z,
    ]
}

/// The torque a stateless law gives at (q, q̇) against the reference, clamped where limited.
#[inline(always)]
pub fn static_torque<T: Real>(
    law: &StaticLaw<T>,
    limit: Option<&[T; 3]>,
    r: &Ref<T>,
    q: &[T; 3],
    qdot: &[T; 3],
) -> [T; 3] {
    let e1: [T; 3] = each(|j| r.qd[j] - q[j]);
    let e1_dot: [T; 3] = each(|j| r.qd_dot[j] - qdot[j]);
    let tau = law.torque(&e1, &e1_dot);
    match limit {
        Some(l) => each(|j| tau[j].clamp_abs(l[j])),
        None => tau,
    }
}

/// One sample of a stateless law under zero-order hold: the torque it holds until the next
/// sample, from q + n_q and q̇ + n_q̇.
#[inline(always)]
pub fn sample_static<T: Real>(
    law: &StaticLaw<T>,
    limit: Option<&[T; 3]>,
    r: &Ref<T>,
    n: &[T; 6],
    x: &State<T>,
) -> [T; 3] {
    let (q, qdot, _) = split(x);
    let qm: [T; 3] = each(|j| q[j] + n[j]);
    let qdot_m: [T; 3] = each(|j| qdot[j] + n[3 + j]);
    static_torque(law, limit, r, &qm, &qdot_m)
}

/// One classic RK4 step of size h from t of ẋ = `rhs`(r, x) (r0 = reference at t, rh at
/// t + h/2, r1 at t + h).
#[inline(always)]
pub fn rk4_with<T: Real>(
    rhs: impl Fn(&Ref<T>, &State<T>) -> State<T>,
    r0: &Ref<T>,
    rh: &Ref<T>,
    r1: &Ref<T>,
    x: &State<T>,
    h: T,
) -> State<T> {
    let half = T::splat(0.5) * h;
    let two = T::splat(2.0);
    let k1 = rhs(r0, x);
    let x2: State<T> = each(|i| x[i] + half * k1[i]);
    let k2 = rhs(rh, &x2);
    let x3: State<T> = each(|i| x[i] + half * k2[i]);
    let k3 = rhs(rh, &x3);
    let x4: State<T> = each(|i| x[i] + h * k3[i]);
    let k4 = rhs(r1, &x4);
    let sixth = h / T::splat(6.0);
    each(|i| x[i] + sixth * (k1[i] + two * k2[i] + two * k3[i] + k4[i]))
}

/// One classic RK4 step of the paper's closed loop ([`closed_loop_rhs`]).
#[inline(always)]
pub fn rk4_step<T: Real>(
    plant: &Plant,
    law: &RiseLaw<T>,
    r0: &Ref<T>,
    rh: &Ref<T>,
    r1: &Ref<T>,
    x: &State<T>,
    h: T,
) -> State<T> {
    rk4_with(|r, x| closed_loop_rhs(plant, law, r, x), r0, rh, r1, x, h)
}

/// ‖e1‖ at a sample: the summand of eq. (10).
#[inline(always)]
pub fn tracking_error_norm<T: Real>(r: &Ref<T>, x: &State<T>) -> T {
    let e0 = r.qd[0] - x[0];
    let e1 = r.qd[1] - x[1];
    let e2 = r.qd[2] - x[2];
    (e0 * e0 + e1 * e1 + e2 * e2).sqrt()
}

/// Floating-point operations of one particle-step of this kernel, as `flops_per_particle_step`
/// counts them (sin_cos at its 49; see `model::real`).
pub const FLOPS_PER_PARTICLE_STEP: u64 = 1504;

/// Lane vectors integrated in lockstep by [`simulate_group`]; the reference, the same for all
/// of them, is computed once per stage time for the whole group.
pub const BLOCKS: usize = 8;
/// Gain sets per group.
pub const GROUP: usize = BLOCKS * LANES;

/// One sample of a recorded trajectory.
#[derive(Clone, Copy, Debug)]
pub struct Sample {
    /// Time t_i \[s\].
    pub t: f64,
    /// Joint angles q \[rad\].
    pub q: [f64; 3],
    /// Desired joint angles q_d \[rad\].
    pub qd: [f64; 3],
    /// Tracking error e1 = q_d − q \[rad\] (eq. 5).
    pub e1: [f64; 3],
    /// Control torque τ [N m] (eq. 8).
    pub tau: [f64; 3],
}

/// What an observer of [`simulate_group`] sees after each step: t_i, then block 0's state, the
/// torque its arm receives at t_i and the reference (lane 0 is the first gain set).
pub type Observer<'a> = dyn FnMut(f64, &State<Lanes>, &[Lanes; 3], &Ref<Lanes>) + 'a;

/// Where [`simulate_group`] writes its results: the fitness of each gain set (the MRSE, or
/// the `[cost]`'s weighted sum), its metrics, or both; +∞ for a diverged run.
pub struct Outputs<'a> {
    /// One fitness per gain set.
    pub fitness: Option<&'a mut [f64]>,
    /// One set of metrics per gain set.
    pub metrics: Option<&'a mut [Metrics]>,
}

/// Integrates up to [`GROUP`] gain sets side by side and writes their fitness into `fitness`
/// (+∞ for a diverged run).
pub fn simulate_group(
    cl: &ClosedLoop,
    gains: &[Gains],
    fitness: &mut [f64],
    observe: Option<&mut Observer>,
) {
    let out = Outputs {
        fitness: Some(fitness),
        metrics: None,
    };
    simulate_group_into(cl, gains, out, observe)
}

/// [`simulate_group`] writing fitness, metrics or both.
pub fn simulate_group_into(
    cl: &ClosedLoop,
    gains: &[Gains],
    out: Outputs,
    observe: Option<&mut Observer>,
) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the features were detected above.
            return unsafe { simulate_group_avx512(cl, gains, out, observe) };
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the features were detected above.
            return unsafe { simulate_group_avx2(cl, gains, out, observe) };
        }
    }
    simulate_group_body(cl, gains, out, observe)
}

// The same code compiled for wider registers. Rust never contracts a·b + c into an FMA, so
// every path gives the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
fn simulate_group_avx512(
    cl: &ClosedLoop,
    gains: &[Gains],
    out: Outputs,
    observe: Option<&mut Observer>,
) {
    simulate_group_body(cl, gains, out, observe)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn simulate_group_avx2(
    cl: &ClosedLoop,
    gains: &[Gains],
    out: Outputs,
    observe: Option<&mut Observer>,
) {
    simulate_group_body(cl, gains, out, observe)
}

/// The running sums of the metrics of one lane vector (see `model::cost`).
#[derive(Clone, Copy, Default)]
struct MetricSums {
    /// Σ ‖τ(t_i)‖².
    tau_sq: Lanes,
    /// max |τ_j(t_i)|.
    peak: Lanes,
    /// Σ ‖τ(t_{i+1}) − τ(t_i)‖₁.
    tv: Lanes,
    /// max ‖e1(t_i)‖.
    max_e: Lanes,
    /// τ(t_i) of the last sample.
    tau_prev: [Lanes; 3],
}

#[inline(always)]
fn simulate_group_body(
    cl: &ClosedLoop,
    gains: &[Gains],
    mut out: Outputs,
    mut observe: Option<&mut Observer>,
) {
    let n_gains = gains.len();
    assert!(n_gains <= GROUP && n_gains > 0);
    assert!(out.fitness.as_ref().is_none_or(|f| f.len() == n_gains));
    assert!(out.metrics.as_ref().is_none_or(|m| m.len() == n_gains));
    let blocks = n_gains.div_ceil(LANES);
    // Lanes past the last gain set repeat it; their results are dropped.
    let gain = |b: usize, l: usize| gains[(b * LANES + l).min(n_gains - 1)];
    let lane = |f: &dyn Fn(&Gains) -> f64, b: usize| Lanes(std::array::from_fn(|l| f(&gain(b, l))));

    // The real arm: torque limits, a sampled controller and what it measures.
    let limit = cl.controller.torque_limit.map(|l| l.map(Lanes::splat));
    let anti_windup = cl.controller.anti_windup == AntiWindup::Conditional;
    let sample_steps = cl.sample_steps();
    let ts = Lanes::splat(cl.controller.sample_period.unwrap_or(0.0));
    let noise_at = |k: usize| -> [Lanes; 6] {
        match &cl.noise {
            Some(n) => n[k].map(Lanes::splat),
            None => [Lanes::splat(0.0); 6],
        }
    };
    let with_metrics = out.metrics.is_some() || !cl.cost.is_mrse();
    // PD or sliding mode instead of RISE.
    let static_kind = cl.controller.kind.static_kind();
    let mut slaw = [StaticLaw::<Lanes>::default(); BLOCKS];

    let (q0, qdot0) = cl.scenario.initial_state();
    let default_alpha1 = cl.controller.alpha1;
    let x0: State<Lanes> = std::array::from_fn(|i| {
        Lanes::splat(if i < 3 {
            q0[i]
        } else if i < 6 {
            qdot0[i - 3]
        } else {
            0.0
        })
    });
    // e2(0) from what the controller measures at t = 0: the true state, unless a sampled
    // controller reads it with noise (only a sampled controller has noise).
    let n0 = noise_at(0);
    let q0_m: [Lanes; 3] = each(|j| Lanes::splat(q0[j]) + n0[j]);
    let qdot0_m: [Lanes; 3] = each(|j| Lanes::splat(qdot0[j]) + n0[3 + j]);

    let mut x = [x0; BLOCKS];
    let mut law = [RiseLaw::<Lanes>::default(); BLOCKS];
    // The torque a sampled controller holds.
    let mut held = [[Lanes::splat(0.0); 3]; BLOCKS];
    let ref0_lanes = Ref::<Lanes>::at(&cl.scenario, 0.0);
    for b in 0..blocks {
        // α1 per lane: the controller's, or the gain set's own when it is tuned.
        let alpha1 = lane(&|g| g.alpha1_or(default_alpha1), b);
        let e2_0 = errors(alpha1, &ref0_lanes.qd, &ref0_lanes.qd_dot, &q0_m, &qdot0_m).e2;
        law[b] = RiseLaw::new(
            lane(&|g| g.ks, b),
            lane(&|g| g.beta1, b),
            lane(&|g| g.alpha2, b),
            alpha1,
            e2_0,
        );
        if let Some(k) = static_kind {
            slaw[b] = StaticLaw::new(
                k,
                lane(&|g| g.ks, b),
                lane(&|g| g.beta1, b),
                lane(&|g| g.alpha2, b),
                lane(&|g| g.alpha1.unwrap_or(1.0), b),
            );
        }
        if sample_steps.is_some() {
            held[b] = match static_kind {
                Some(_) => sample_static(&slaw[b], limit.as_ref(), &ref0_lanes, &n0, &x[b]),
                None => sample_law(
                    &law[b],
                    limit.as_ref(),
                    anti_windup,
                    ts,
                    &ref0_lanes,
                    &n0,
                    &mut x[b],
                ),
            };
        }
    }
    // 1.0 while a lane is alive, 0.0 once it diverged.
    let mut alive = [Lanes::splat(1.0); BLOCKS];
    let mut live_blocks = blocks;
    let mut sum = [Lanes::splat(0.0); BLOCKS];
    let mut sums = [MetricSums::default(); BLOCKS];

    let n = cl.steps();
    let h = cl.scenario.dt;
    let bound = cl.scenario.divergence_bound;
    let mut ref0 = ref0_lanes;
    for i in 0..n {
        let t0 = i as f64 * h;
        let t1 = (i + 1) as f64 * h;
        let refh = Ref::at(&cl.scenario, t0 + 0.5 * h);
        let ref1 = Ref::at(&cl.scenario, t1);
        // A sampled controller samples again at t_{i+1}: sample k.
        let sample_k = sample_steps
            .filter(|m| (i + 1) % m == 0)
            .map(|m| (i + 1) / m);
        let hl = Lanes::splat(h);
        for b in 0..blocks {
            if alive[b] == Lanes::splat(0.0) {
                continue;
            }
            let mut xn = match (sample_steps, &limit) {
                (None, _) if static_kind.is_some() => rk4_with(
                    |r, x| static_rhs(&cl.plant, &slaw[b], limit.as_ref(), r, x),
                    &ref0,
                    &refh,
                    &ref1,
                    &x[b],
                    hl,
                ),
                (Some(_), _) => rk4_with(
                    |r, x| held_rhs(&cl.plant, &held[b], r, x),
                    &ref0,
                    &refh,
                    &ref1,
                    &x[b],
                    hl,
                ),
                (None, Some(l)) => rk4_with(
                    |r, x| closed_loop_rhs_limited(&cl.plant, &law[b], l, anti_windup, r, x),
                    &ref0,
                    &refh,
                    &ref1,
                    &x[b],
                    hl,
                ),
                (None, None) => rk4_step(&cl.plant, &law[b], &ref0, &refh, &ref1, &x[b], hl),
            };
            if let Some(k) = sample_k {
                let n = noise_at(k as usize);
                held[b] = match static_kind {
                    Some(_) => sample_static(&slaw[b], limit.as_ref(), &ref1, &n, &xn),
                    None => {
                        sample_law(&law[b], limit.as_ref(), anti_windup, ts, &ref1, &n, &mut xn)
                    }
                };
            }
            let norm = tracking_error_norm(&ref1, &xn);
            let tau = if with_metrics || (b == 0 && observe.is_some()) {
                match (sample_steps, static_kind) {
                    (Some(_), _) => held[b],
                    (None, Some(_)) => {
                        let (q, qdot, _) = split(&xn);
                        static_torque(&slaw[b], limit.as_ref(), &ref1, &q, &qdot)
                    }
                    (None, None) => applied_torque(&law[b], limit.as_ref(), &ref1, &xn),
                }
            } else {
                [Lanes::splat(0.0); 3]
            };
            if with_metrics {
                let m = &mut sums[b];
                m.tau_sq = m.tau_sq + (tau[0] * tau[0] + tau[1] * tau[1] + tau[2] * tau[2]);
                m.peak = m
                    .peak
                    .max_of(tau[0].abs().max_of(tau[1].abs()).max_of(tau[2].abs()));
                if i > 0 {
                    let d: [Lanes; 3] = each(|j| (tau[j] - m.tau_prev[j]).abs());
                    m.tv = m.tv + (d[0] + d[1] + d[2]);
                }
                m.tau_prev = tau;
                m.max_e = m.max_e.max_of(norm);
            }
            let mut died = false;
            for l in 0..LANES {
                let ok = xn.iter().all(|v| v.0[l].abs() <= bound);
                if alive[b].0[l] == 1.0 && !ok {
                    alive[b].0[l] = 0.0;
                    died = true;
                }
                if alive[b].0[l] == 1.0 {
                    sum[b].0[l] += norm.0[l];
                }
            }
            x[b] = xn;
            if b == 0 && alive[0].0[0] == 1.0 {
                if let Some(obs) = observe.as_deref_mut() {
                    obs(t1, &x[0], &tau, &ref1);
                }
            }
            if died {
                // Park dead lanes at x(0): finite, and never counted again.
                for l in 0..LANES {
                    if alive[b].0[l] == 0.0 {
                        for v in 0..9 {
                            x[b][v].0[l] = x0[v].0[l];
                        }
                    }
                }
                if alive[b] == Lanes::splat(0.0) {
                    live_blocks -= 1;
                }
            }
        }
        if live_blocks == 0 {
            break;
        }
        ref0 = ref1;
    }
    let inv_t = 1.0 / cl.scenario.horizon;
    for k in 0..n_gains {
        let (b, l) = (k / LANES, k % LANES);
        let v = sum[b].0[l] / n as f64;
        let ok = alive[b].0[l] == 1.0 && v.is_finite();
        let metrics = if !ok {
            Metrics::DIVERGED
        } else if with_metrics {
            let m = &sums[b];
            Metrics {
                mrse: v,
                rms_tau: (m.tau_sq.0[l] / n as f64).sqrt(),
                peak_tau: m.peak.0[l],
                tv_tau: m.tv.0[l] * inv_t,
                max_e: m.max_e.0[l],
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
                cl.cost.of(&metrics)
            } else {
                v
            };
        }
        if let Some(m) = out.metrics.as_deref_mut() {
            m[k] = metrics;
        }
    }
}

/// The fitness of one gain set (the MRSE of eq. 10 unless `[cost]` says otherwise); +∞ if the
/// run diverged.
pub fn mrse(cl: &ClosedLoop, gains: &Gains) -> f64 {
    let mut out = [0.0];
    simulate_group(cl, std::slice::from_ref(gains), &mut out, None);
    out[0]
}

/// The metrics of one gain set (`model::cost`); every one +∞ if the run diverged.
pub fn metrics(cl: &ClosedLoop, gains: &Gains) -> Metrics {
    let mut m = [Metrics::DIVERGED];
    let out = Outputs {
        fitness: None,
        metrics: Some(&mut m),
    };
    simulate_group_into(cl, std::slice::from_ref(gains), out, None);
    m[0]
}

/// One run with its trajectory: every sample t_i = i·dt, i = 0..N (the first is x(0)), and its
/// metrics. A diverged run's trajectory ends at its last finite sample.
pub fn simulate_recorded(cl: &ClosedLoop, gains: &Gains) -> (Vec<Sample>, Metrics) {
    let mut samples = Vec::with_capacity(cl.steps() as usize + 1);
    let (q0, qdot0) = cl.scenario.initial_state();
    let r0 = cl.scenario.reference(0.0);
    let err0 = errors(
        gains.alpha1_or(cl.controller.alpha1),
        &r0.qd,
        &r0.qd_dot,
        &q0,
        &qdot0,
    );
    // RISE: τ(0) = (ks+1)(e2(0) − e2(0)) + ν(0) = 0, continuous or sampled. A stateless law
    // acts on the (measured) error at once.
    let tau0 = match cl.controller.kind.static_kind() {
        None => [0.0; 3],
        Some(k) => {
            let law = StaticLaw::new(
                k,
                gains.ks,
                gains.beta1,
                gains.alpha2,
                gains.alpha1.unwrap_or(1.0),
            );
            let n = match (&cl.noise, cl.sample_steps()) {
                (Some(n), Some(_)) => n[0],
                _ => [0.0; 6],
            };
            let x0: State<f64> = [
                q0[0], q0[1], q0[2], qdot0[0], qdot0[1], qdot0[2], 0.0, 0.0, 0.0,
            ];
            sample_static(
                &law,
                cl.controller.torque_limit.as_ref(),
                &Ref::at(&cl.scenario, 0.0),
                &n,
                &x0,
            )
        }
    };
    samples.push(Sample {
        t: 0.0,
        q: q0,
        qd: r0.qd,
        e1: err0.e1,
        tau: tau0,
    });
    let lane0 = |a: &[Lanes; 3]| [a[0].0[0], a[1].0[0], a[2].0[0]];
    let mut record = |t: f64, x: &State<Lanes>, tau: &[Lanes; 3], r: &Ref<Lanes>| {
        let (q, _, _) = split(x);
        samples.push(Sample {
            t,
            q: lane0(&q),
            qd: lane0(&r.qd),
            e1: each(|j| r.qd[j].0[0] - q[j].0[0]),
            tau: lane0(tau),
        });
    };
    let mut m = [Metrics::DIVERGED];
    let out = Outputs {
        fitness: None,
        metrics: Some(&mut m),
    };
    simulate_group_into(cl, std::slice::from_ref(gains), out, Some(&mut record));
    (samples, m[0])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::scenario::Start;

    fn cl(start: Start, alpha1: f64) -> ClosedLoop {
        let scenario = Scenario {
            start,
            ..Scenario::default()
        };
        ClosedLoop::new(
            &RobotParams::default(),
            &scenario,
            &ControllerParams::with_alpha1(alpha1),
        )
        .unwrap()
    }

    /// The floating-point work of one particle-step (one RK4 step of the reference kernel plus
    /// its MRSE term), counted by running it on a counting number type. docs/performance.md's ceiling
    /// arithmetic uses this figure; the reference (q_d, q̇_d, τ_d), shared by all particles, is
    /// not included.
    #[test]
    fn flops_per_particle_step() {
        use crate::model::real::counting::{take, Counted};
        let c = cl(Start::Trajectory, 5.0);
        let law = RiseLaw::new(
            Counted(10.0),
            Counted(5.0),
            Counted(20.0),
            Counted(5.0),
            [Counted(0.1); 3],
        );
        let r0 = Ref::<Counted>::at(&c.scenario, 0.0);
        let rh = Ref::<Counted>::at(&c.scenario, 0.0005);
        let r1 = Ref::<Counted>::at(&c.scenario, 0.001);
        let x = [Counted(0.2); 9];
        take();
        let xn = rk4_step(&c.plant, &law, &r0, &rh, &r1, &x, Counted(1e-3));
        let step = take();
        tracking_error_norm(&r1, &xn);
        let sample = take();
        eprintln!("flops: rk4 step {step}, mrse term {sample}");
        assert_eq!(step + sample, FLOPS_PER_PARTICLE_STEP);
    }

    /// A gain set's own alpha1 is the same as the controller's set to it, bit for bit.
    #[test]
    fn per_gain_alpha1_equals_controller_alpha1() {
        let g = Gains::new(12.0, 7.0, 20.0);
        for start in Start::ALL {
            let own = mrse(&cl(start, 5.0), &g.with_alpha1(1.0));
            let controller = mrse(&cl(start, 1.0), &g);
            assert_eq!(own.to_bits(), controller.to_bits());
            assert_ne!(own, mrse(&cl(start, 5.0), &g));
        }
    }

    #[test]
    fn group_equals_single_runs() {
        let c = cl(Start::Trajectory, 5.0);
        let gains: Vec<Gains> = (0..5)
            .map(|i| Gains::new(3.0 * i as f64, 30.0 - 5.0 * i as f64, 1.0 + i as f64))
            .collect();
        let mut together = vec![0.0; gains.len()];
        simulate_group(&c, &gains, &mut together, None);
        for (g, m) in gains.iter().zip(&together) {
            assert_eq!(mrse(&c, g).to_bits(), m.to_bits());
        }
    }

    #[test]
    fn divergence_is_infinite_and_stops() {
        // Known to diverge (shared reference: zero start, alpha1 = 5).
        let c = cl(Start::Zero, 5.0);
        assert_eq!(mrse(&c, &Gains::new(0.1, 0.1, 29.9)), f64::INFINITY);
        let (samples, m) = simulate_recorded(&c, &Gains::new(0.1, 0.1, 29.9));
        assert_eq!(m, Metrics::DIVERGED);
        assert!(
            samples.len() < 10_001,
            "integration went on after divergence"
        );
        assert!(samples.iter().all(|s| s.q.iter().all(|v| v.is_finite())));
    }

    #[test]
    fn recorded_run_matches_mrse() {
        let c = cl(Start::Zero, 5.0);
        let (samples, m) = simulate_recorded(&c, &Gains::PAPER);
        assert_eq!(samples.len(), 10_001);
        let norm = |e: &[f64; 3]| (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
        let mean = samples[1..].iter().map(|s| norm(&s.e1)).sum::<f64>() / 10_000.0;
        assert!((mean - m.mrse).abs() <= 1e-12 * m.mrse);
        // τ(0) = 0 by construction of eq. (8).
        assert!(samples[0].tau.iter().all(|v| v.abs() < 1e-15));
        // The other metrics from the recorded torques and errors (model::cost's definitions).
        let s = &samples[1..];
        let rms = (s.iter().map(|x| norm(&x.tau).powi(2)).sum::<f64>() / 10_000.0).sqrt();
        let peak = s
            .iter()
            .flat_map(|x| x.tau.map(f64::abs))
            .fold(0.0, f64::max);
        let tv = s
            .windows(2)
            .map(|w| {
                (0..3)
                    .map(|j| (w[1].tau[j] - w[0].tau[j]).abs())
                    .sum::<f64>()
            })
            .sum::<f64>()
            / 10.0;
        let max_e = s.iter().map(|x| norm(&x.e1)).fold(0.0, f64::max);
        for (got, want) in [
            (m.rms_tau, rms),
            (m.peak_tau, peak),
            (m.tv_tau, tv),
            (m.max_e, max_e),
        ] {
            assert!((got - want).abs() <= 1e-12 * want, "{got} vs {want}");
        }
        assert!(m.peak_tau > 100.0 && m.tv_tau > 100.0);
    }
}
