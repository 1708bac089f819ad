//! The CPU reference: the closed loop of eqs. (1) and (5)–(8) integrated by classic RK4 on
//! the state x = [q, q̇, ν], and its MRSE (eq. 10).
//!
//! Written once for N joints over [`Real`](crate::model::real::Real): [`step`] has the state,
//! the controller seam ([`step::Law`], [`step::Limit`]), the right-hand sides and RK4;
//! [`group`] integrates a group of gain sets side by side on lane vectors for any
//! [`Dynamics`](crate::model::dynamics::Dynamics) and reduces them to fitness and metrics.
//! [`ClosedLoop`] is the paper's arm (or a perturbed one) with its task and controller; it
//! hands the loop a [`group::Problem`]. `shaders/closed_loop.wgsl` computes the same loop
//! (as deviations from the reference, which in exact arithmetic is the same computation).
//!
//! Choices the paper leaves open, made here:
//! - the sign term is evaluated at every RK4 stage (no zero-order hold), unless
//!   `controller.sample_period` asks for a sampled controller ([`step::sample`]);
//! - the MRSE averages ‖e1(t_i)‖ over the N = T/dt samples t_i = i·dt, i = 1..N (t = 0 is
//!   excluded);
//! - a run is diverged once a state component exceeds `scenario.divergence_bound` (1e6 by
//!   default) in magnitude or stops being finite: its integration stops and its fitness is +∞.

pub mod batch;
pub mod chain;
pub mod gains;
pub mod group;
pub mod records;
pub mod step;
pub(crate) mod tables;

use std::sync::Arc;

use crate::error::{Error, Result};
use crate::model::controller::StaticLaw;
use crate::model::controller::{AntiWindup, ControllerParams, Gains, Hold};
use crate::model::cost::{Cost, Metrics};
use crate::model::real::Lanes;
use crate::model::real::Same;
use crate::model::rise::errors;
use crate::model::robot::{Plant, RobotParams};
use crate::model::scenario::{Integrator, Scenario};
use group::{simulate_problem, Problem};
pub use group::{Observer, Outputs, BLOCKS, GROUP};
use step::{sample, Ref, State, Unlimited};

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
        if scenario.noise.is_some() && controller.hold == Hold::Setpoint {
            return Err(setpoint_noise());
        }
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

    /// Steps per controller sample of a held torque, Ts/dt; None for the paper's continuous
    /// law and for a held setpoint.
    pub fn sample_steps(&self) -> Option<u64> {
        let ts = self.controller.sample_period?;
        (self.controller.hold == Hold::Torque).then(|| (ts / self.scenario.dt).round() as u64)
    }

    /// Steps per sample of a held setpoint (`hold = "setpoint"`), Ts/dt; None otherwise.
    pub fn setpoint_steps(&self) -> Option<u64> {
        let ts = self.controller.sample_period?;
        (self.controller.hold == Hold::Setpoint).then(|| (ts / self.scenario.dt).round() as u64)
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

/// The refusal of sensor noise with a held setpoint.
pub(crate) fn setpoint_noise() -> Error {
    Error::config(
        "scenario.noise needs controller.hold = \"torque\": the noise is drawn per sample of what a sampled law measures, and a held setpoint's feedback is continuous",
    )
}

/// The refusal of a held setpoint on a backend that does not have it.
pub(crate) fn setpoint_elsewhere(backend: &str) -> Error {
    Error::config(format!(
        "controller.hold = \"setpoint\" runs on the CPU's loop (--backend cpu; a robot from a file in f32 too), not on {backend}"
    ))
}

/// The refusal of an integrator other than RK4 on a backend that does not have it.
pub(crate) fn integrator_elsewhere(integrator: Integrator, backend: &str) -> Error {
    Error::config(format!(
        "scenario.integrator = \"{integrator}\" runs on the CPU's f64 loop, and for a robot from a URDF or MJCF file in f32 and on the GPU too; not on {backend} (use --backend cpu, or rk4)"
    ))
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

/// Floating-point operations of one particle-step of this kernel, as `flops_per_particle_step`
/// counts them (sin_cos at its 49; see `model::real`).
pub const FLOPS_PER_PARTICLE_STEP: u64 = 1504;

/// One sample of a recorded trajectory.
#[derive(Clone, Copy, Debug)]
pub struct Sample {
    /// Time t_i \[s\].
    pub t: f64,
    /// Joint angles q \[rad\].
    pub q: [f64; 3],
    /// Joint velocities q̇ [rad/s].
    pub qdot: [f64; 3],
    /// Desired joint angles q_d \[rad\].
    pub qd: [f64; 3],
    /// Desired joint velocities q̇_d [rad/s].
    pub qd_dot: [f64; 3],
    /// Tracking error e1 = q_d − q \[rad\] (eq. 5).
    pub e1: [f64; 3],
    /// Control torque τ [N m] (eq. 8).
    pub tau: [f64; 3],
}

/// One sample of a chain's recorded trajectory.
#[derive(Clone, Debug, Default)]
pub struct ChainSample {
    /// t \[s\].
    pub t: f64,
    /// q.
    pub q: Vec<f64>,
    /// q̇.
    pub qdot: Vec<f64>,
    /// q_d.
    pub qd: Vec<f64>,
    /// q̇_d.
    pub qd_dot: Vec<f64>,
    /// e1 = q_d − q.
    pub e1: Vec<f64>,
    /// The torque the arm receives.
    pub tau: Vec<f64>,
    /// With sensor noise: the q the controller measured at its last sample (empty without).
    pub q_meas: Vec<f64>,
    /// With sensor noise: the q̇ it measured there.
    pub qdot_meas: Vec<f64>,
}

/// Fills the measured q and q̇ of each sample of a recorded run from the noise realization
/// `noise` (n values of n_q then n of n_q̇ per controller sample, every `steps` steps): what
/// the controller saw at its last sample, q(t_k) + n_q(k) and q̇(t_k) + n_q̇(k).
pub fn with_measured(samples: &mut [ChainSample], noise: &[f64], steps: usize, n: usize) {
    for i in 0..samples.len() {
        let k = i / steps;
        let at = &samples[k * steps];
        let z = &noise[2 * n * k..2 * n * (k + 1)];
        let q: Vec<f64> = (0..n).map(|j| at.q[j] + z[j]).collect();
        let qdot: Vec<f64> = (0..n).map(|j| at.qdot[j] + z[n + j]).collect();
        samples[i].q_meas = q;
        samples[i].qdot_meas = qdot;
    }
}

/// Integrates up to [`GROUP`] gain sets side by side and writes their fitness into `fitness`
/// (+∞ for a diverged run).
pub fn simulate_group(
    cl: &ClosedLoop,
    gains: &[Gains],
    fitness: &mut [f64],
    observe: Option<&mut Observer<3>>,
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
    observe: Option<&mut Observer<3>>,
) {
    let reference = |t: f64| reference_at(cl, t);
    simulate_problem(&cl.problem(&reference), gains, out, observe)
}

/// The scenario's q_d, q̇_d and τ_d at time t.
fn reference_at(cl: &ClosedLoop, t: f64) -> Ref<f64, 3> {
    let r = cl.scenario.reference(t);
    Ref {
        qd: r.qd,
        qd_dot: r.qd_dot,
        tau_d: r.tau_d,
    }
}

impl ClosedLoop {
    /// The plain inputs of the batched loop ([`group::Problem`]), with `reference` the
    /// scenario's q_d, q̇_d and τ_d.
    fn problem<'a>(&'a self, reference: &'a dyn Fn(f64) -> Ref<f64, 3>) -> Problem<'a, Plant, 3> {
        let (q0, qdot0) = self.scenario.initial_state();
        Problem {
            dynamics: &self.plant,
            reference,
            q0,
            qdot0,
            alpha1: self.controller.alpha1,
            static_kind: self.controller.kind.static_kind(),
            limit: self.controller.torque_limit,
            anti_windup: self.controller.anti_windup == AntiWindup::Conditional,
            sample_steps: self.sample_steps(),
            setpoint_steps: self.setpoint_steps(),
            ts: self.controller.sample_period.unwrap_or(0.0),
            noise: self.noise.as_deref().map(|n| n.as_flattened()),
            integrator: self.scenario.integrator,
            steps: self.steps(),
            dt: self.scenario.dt,
            horizon: self.scenario.horizon,
            divergence_bound: self.scenario.divergence_bound,
            cost: &self.cost,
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
        Same(gains.alpha1_or(cl.controller.alpha1)),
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
                Same(gains.ks),
                Same(gains.beta1),
                Same(gains.alpha2),
                Same(gains.alpha1.unwrap_or(1.0)),
            );
            let n = match (&cl.noise, cl.sample_steps()) {
                (Some(n), Some(_)) => n[0],
                _ => [0.0; 6],
            };
            let mut x0 = State {
                q: q0,
                qdot: qdot0,
                nu: [0.0; 3],
            };
            let r = reference_at(cl, 0.0);
            let (n_q, n_qdot) = ([n[0], n[1], n[2]], [n[3], n[4], n[5]]);
            match cl.controller.torque_limit {
                None => sample(&law, &Unlimited, 0.0, &r, &n_q, &n_qdot, &mut x0),
                Some(limit) => {
                    let limit = step::Clamped {
                        limit,
                        anti_windup: false,
                    };
                    sample(&law, &limit, 0.0, &r, &n_q, &n_qdot, &mut x0)
                }
            }
        }
    };
    samples.push(Sample {
        t: 0.0,
        q: q0,
        qdot: qdot0,
        qd: r0.qd,
        qd_dot: r0.qd_dot,
        e1: err0.e1,
        tau: tau0,
    });
    let lane0 = |a: &[Lanes; 3]| [a[0].0[0], a[1].0[0], a[2].0[0]];
    let mut record = |t: f64, x: &State<Lanes, 3>, tau: &[Lanes; 3], r: &Ref<Lanes, 3>| {
        samples.push(Sample {
            t,
            q: lane0(&x.q),
            qdot: lane0(&x.qdot),
            qd: lane0(&r.qd),
            qd_dot: lane0(&r.qd_dot),
            e1: std::array::from_fn(|j| r.qd[j].0[0] - x.q[j].0[0]),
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
    use crate::model::rise::RiseLaw;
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
            Same(Counted(10.0)),
            Same(Counted(5.0)),
            Same(Counted(20.0)),
            Same(Counted(5.0)),
            [Counted(0.1); 3],
        );
        let r0 = reference_at(&c, 0.0).splat::<Counted>();
        let rh = reference_at(&c, 0.0005).splat::<Counted>();
        let r1 = reference_at(&c, 0.001).splat::<Counted>();
        let x = State {
            q: [Counted(0.2); 3],
            qdot: [Counted(0.2); 3],
            nu: [Counted(0.2); 3],
        };
        let f = step::Live {
            dynamics: &c.plant,
            law: &law,
            limit: &Unlimited,
        };
        take();
        let (xn, _) = step::rk4(&f, &r0, &rh, &r1, &x, Counted(1e-3), false);
        let step = take();
        step::tracking_error_norm(&r1, &xn);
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
