//! The closed loop of a robot read from its URDF: a [`ChainModel`] of N joints, its task
//! ([`ChainTask`], in `model::chain_task`) and its controller, run by the same batched loop as
//! the paper's arm ([`super::group`]) with the chain's articulated-body dynamics ([`Chain`])
//! behind the `Dynamics` seam.
//!
//! The joint count is a run-time property of the file and a compile-time one of the loop:
//! `with_capacity!` picks the loop compiled for a capacity N ≥ the chain's joints.

use std::sync::Arc;

use crate::error::{Error, Result};
use crate::model::chain::{Chain, ChainModel, MAX_JOINTS};
use crate::model::chain_task::ChainTask;
use crate::model::controller::{Gains, Hold, Kind, RISE_UPPER};
use crate::model::cost::{Cost, Metrics};
use crate::model::scenario::Start;
use crate::model::uncertainty::{Aggregate, ChainUncertainty, Perturbation};

use super::group::{simulate_problem_any, GainSets, Observer, Outputs, Problem, GROUP};
use super::step::{applied_torque, Clamped, Ref, State};
pub use super::ChainSample;
use crate::model::controller::StaticLaw;
use crate::model::real::{LaneVec, Lanes};

/// Runs `$body` with `$N` the capacity of the loop compiled for a chain of `$n` joints
/// (1..=12): 3, 6, 7 or 12. A chain of fewer joints pads the rest ([`Chain`]); the results are
/// the same bits at any capacity, because a padded joint adds exact zeros to every sum. Four
/// capacities rather than twelve exact counts keep the build short: each is one copy of the
/// kernel per instruction set.
macro_rules! with_capacity {
    ($n:expr, $N:ident => $body:expr) => {
        match $n {
            0..=3 => {
                const $N: usize = 3;
                $body
            }
            4..=6 => {
                const $N: usize = 6;
                $body
            }
            7 => {
                const $N: usize = 7;
                $body
            }
            _ => {
                const $N: usize = MAX_JOINTS;
                $body
            }
        }
    };
}

/// The loop's capacity for a chain of `n` joints: the N the loop is compiled for (3, 6, 7 or
/// 12; `with_capacity!`).
pub const fn capacity(n: usize) -> usize {
    match n {
        0..=3 => 3,
        4..=6 => 6,
        7 => 7,
        _ => MAX_JOINTS,
    }
}

/// A chain's controller settings (the gains are tuned).
#[derive(Clone, Debug, PartialEq)]
pub struct ChainController {
    /// RISE, PD, SMC or SMC-sat.
    pub kind: Kind,
    /// The scalar a of α1 = a·I.
    pub alpha1: f64,
    /// Per-joint limits L: the arm receives clamp(τ, −L, L) (∞: that joint unlimited).
    pub torque_limit: Option<Vec<f64>>,
    /// Conditional anti-windup on clamped joints.
    pub anti_windup: bool,
    /// The sample period of a zero-order-hold controller (None: continuous).
    pub sample_period: Option<f64>,
    /// What it holds between samples: the torque, or the setpoint.
    pub hold: Hold,
    /// One value of each gain per joint (gain by gain: ks_1..ks_N, beta1_1..beta1_N, ...)
    /// instead of gains the joints share.
    pub per_joint: bool,
}

/// Everything a chain's closed loop needs but the gains, validated.
#[derive(Clone, Debug)]
pub struct ChainLoop {
    /// The robot.
    pub model: ChainModel,
    /// The task.
    pub task: ChainTask,
    /// The controller.
    pub controller: ChainController,
    /// What a run is scored by.
    pub cost: Cost,
    /// The noise of every controller sample (see `JointNoise::realization`).
    noise: Option<Arc<[f64]>>,
}

impl ChainLoop {
    /// Validates the parts against each other: the lists have N entries, the step divides the
    /// horizon, a sample period is a whole number of steps.
    pub fn new(
        model: ChainModel,
        task: ChainTask,
        controller: ChainController,
        cost: Cost,
    ) -> Result<ChainLoop> {
        model.validate()?;
        let n = model.joints();
        let steps = task.validate(n)?;
        let (t, dt) = (task.horizon, task.dt);
        if !controller.alpha1.is_finite() {
            return Err(Error::config("controller.alpha1 must be finite"));
        }
        if let Some(l) = &controller.torque_limit {
            if l.len() != n {
                return Err(Error::config(format!(
                    "controller.torque_limit has {} values for a robot of {n} joints",
                    l.len()
                )));
            }
            if l.iter().any(|x| x.is_nan() || *x <= 0.0) {
                return Err(Error::config(format!(
                    "controller.torque_limit: every limit must be > 0, got {l:?}"
                )));
            }
        }
        if controller.anti_windup && controller.torque_limit.is_none() {
            return Err(Error::config(
                "controller.anti_windup needs controller.torque_limit",
            ));
        }
        if let Some(ts) = controller.sample_period {
            let m = ts / dt;
            if !(ts.is_finite() && m.round() >= 1.0 && (m - m.round()).abs() <= 1e-6 * m) || ts > t
            {
                return Err(Error::config(format!(
                    "controller.sample_period ({ts}) must be a whole multiple of dt ({dt}) within the horizon"
                )));
            }
        }
        cost.validate()?;
        if controller.hold == Hold::Setpoint {
            if controller.sample_period.is_none() {
                return Err(Hold::needs_period());
            }
            if task.noise.is_some() {
                return Err(super::setpoint_noise());
            }
        }
        let noise = match (&task.noise, controller.sample_period) {
            (None, _) => None,
            (Some(_), None) => {
                return Err(Error::config(
                    "scenario.noise needs controller.sample_period: noise is added to what a sampled controller measures",
                ))
            }
            (Some(z), Some(ts)) => {
                z.validate(n)?;
                let count = (steps as u64 / (ts / dt).round() as u64) as usize + 1;
                Some(z.realization(n, capacity(n), count).into())
            }
        };
        Ok(ChainLoop {
            model,
            task,
            controller,
            cost,
            noise,
        })
    }

    /// The closed loop on plant `p` (a perturbation of an uncertainty set): the chain's masses
    /// and inertias scaled and the payload added ([`ChainModel::perturbed`]), the disturbance
    /// scaled, the initial state offset, and the noise stream `stream`. Link lengths are not
    /// perturbed on a URDF robot.
    pub fn perturbed(
        &self,
        p: &Perturbation<Vec<f64>>,
        what: &str,
        stream: u64,
    ) -> Result<ChainLoop> {
        let n = self.joints();
        p.check(what, n)?;
        if p.length.iter().any(|&x| x != 0.0) {
            return Err(Error::config(format!(
                "{what}: length: a URDF robot's link lengths are not perturbed (give mass, inertia, payload, disturbance_scale or offsets)"
            )));
        }
        let model = self.model.perturbed(&p.mass, &p.inertia, p.payload, what)?;
        let mut task = self.task.clone();
        if let Some(d) = task.disturbance.as_mut() {
            for a in &mut d.amplitude {
                *a *= p.disturbance_scale;
            }
        }
        task.initial_offset.add(&p.q0_offset, &p.qdot0_offset, n);
        if let Some(z) = task.noise.as_mut() {
            z.stream = stream;
        }
        ChainLoop::new(model, task, self.controller.clone(), self.cost)
            .map_err(|e| Error::config(format!("{what}: {e}")))
    }

    /// q(0) and q̇(0): the start, plus the offsets.
    fn initial_state<const N: usize>(&self) -> ([f64; N], [f64; N]) {
        let (mut q0, mut qdot0) = match self.task.start {
            Start::Zero => ([0.0; N], [0.0; N]),
            Start::Trajectory => {
                let r = self.reference::<N>(0.0);
                (r.qd, r.qd_dot)
            }
        };
        let o = &self.task.initial_offset;
        for j in 0..self.joints() {
            q0[j] += o.q.get(j).copied().unwrap_or(0.0);
            qdot0[j] += o.qdot.get(j).copied().unwrap_or(0.0);
        }
        (q0, qdot0)
    }

    /// What the GPU's chain kernel reads of this plant (shaders/chain.wgsl's `load_plant`):
    /// gravity, q(0), q̇(0), then the links with the torque limits
    /// ([`crate::model::chain::device_links`]).
    pub fn device_plant(&self) -> Vec<f64> {
        let n = self.joints();
        let (q0, qdot0) = with_capacity!(n, N => {
            let (q, qd) = self.initial_state::<N>();
            (q[..n].to_vec(), qd[..n].to_vec())
        });
        let limits = self.controller.torque_limit.clone().unwrap_or_default();
        let mut out = vec![self.model.gravity];
        out.extend(q0);
        out.extend(qdot0);
        out.extend(crate::model::chain::device_links(&self.model, &limits));
        out
    }

    /// The reference at steps `step0..=step0 + steps` as the chain kernel reads it: per step
    /// n, q_d and q̇_d at t_n = n·dt and at t_n + dt/2 (N each), the times the CPU loop takes.
    /// With `disturbance`, τ_d at the same two times instead.
    pub fn device_reference(&self, step0: u64, steps: u64, disturbance: bool) -> Vec<f64> {
        let n = self.joints();
        let h = self.task.dt;
        let mut out = Vec::with_capacity((steps as usize + 1) * 4 * n);
        for i in step0..=step0 + steps {
            let t0 = i as f64 * h;
            for t in [t0, t0 + 0.5 * h] {
                if disturbance {
                    let d = self.task.disturbance.as_ref();
                    out.extend((0..n).map(|j| d.map_or(0.0, |d| d.eval(j, t).0)));
                } else {
                    let r: Vec<(f64, f64)> = (0..n).map(|j| self.task.desired.eval(j, t)).collect();
                    out.extend(r.iter().map(|x| x.0));
                    out.extend(r.iter().map(|x| x.1));
                }
            }
        }
        out
    }

    /// Whether a disturbance τ_d acts.
    pub fn disturbed(&self) -> bool {
        self.task.disturbance.is_some()
    }

    /// The sensor-noise realization, N values of n_q then N of n_q̇ per controller sample
    /// (None without noise).
    pub fn device_noise(&self) -> Option<Vec<f64>> {
        let n = self.joints();
        let cap = capacity(n);
        self.noise.as_ref().map(|z| {
            z.chunks_exact(2 * cap)
                .flat_map(|s| s[..n].iter().chain(&s[cap..cap + n]).copied())
                .collect()
        })
    }

    /// Steps per controller sample (None: continuous control).
    pub fn sample_steps_of(&self) -> Option<u64> {
        self.sample_steps()
    }

    /// Moving joints N.
    pub fn joints(&self) -> usize {
        self.model.joints()
    }

    /// RK4 steps of one run.
    pub fn steps(&self) -> u64 {
        (self.task.horizon / self.task.dt).round() as u64
    }

    /// Steps per sample of a held torque (None: continuous, or a held setpoint).
    fn sample_steps(&self) -> Option<u64> {
        self.controller
            .sample_period
            .filter(|_| self.controller.hold == Hold::Torque)
            .map(|ts| (ts / self.task.dt).round() as u64)
    }

    /// Steps per sample of a held setpoint (None: another control).
    pub fn setpoint_steps(&self) -> Option<u64> {
        self.controller
            .sample_period
            .filter(|_| self.controller.hold == Hold::Setpoint)
            .map(|ts| (ts / self.task.dt).round() as u64)
    }

    /// q_d, q̇_d and τ_d at t.
    fn reference<const N: usize>(&self, t: f64) -> Ref<f64, N> {
        let mut r = Ref {
            qd: [0.0; N],
            qd_dot: [0.0; N],
            tau_d: [0.0; N],
        };
        for j in 0..self.joints() {
            (r.qd[j], r.qd_dot[j]) = self.task.desired.eval(j, t);
            if let Some(d) = &self.task.disturbance {
                r.tau_d[j] = d.eval(j, t).0;
            }
        }
        r
    }

    /// Integrates up to [`GROUP`] gain sets side by side (see [`simulate_problem`]).
    fn group<const N: usize, V: LaneVec>(
        &self,
        chain: &Chain<N>,
        gains: GainSets,
        out: Outputs,
        observe: Option<&mut Observer<N, V>>,
    ) {
        let reference = |t: f64| self.reference::<N>(t);
        let (q0, qdot0) = self.initial_state::<N>();
        let limit = self
            .controller
            .torque_limit
            .as_ref()
            .map(|l| std::array::from_fn(|j| l.get(j).copied().unwrap_or(f64::INFINITY)));
        let problem = Problem {
            dynamics: chain,
            reference: &reference,
            q0,
            qdot0,
            alpha1: self.controller.alpha1,
            static_kind: self.controller.kind.static_kind(),
            limit,
            anti_windup: self.controller.anti_windup,
            sample_steps: self.sample_steps(),
            setpoint_steps: self.setpoint_steps(),
            ts: self.controller.sample_period.unwrap_or(0.0),
            noise: self.noise.as_deref(),
            integrator: self.task.integrator,
            steps: self.steps(),
            dt: self.task.dt,
            horizon: self.task.horizon,
            divergence_bound: self.task.divergence_bound,
            cost: &self.cost,
        };
        simulate_problem_any(&problem, gains, out, observe)
    }

    /// The fitness and metrics of `gains` (up to [`GROUP`] of them) into `out`.
    pub fn simulate_group_into(&self, gains: GainSets, out: Outputs) -> Result<()> {
        self.simulate_group_as::<Lanes>(gains, out)
    }

    /// [`ChainLoop::simulate_group_into`] on lanes of `V` (up to `BLOCKS · V::WIDTH` gain
    /// sets): [`Lanes`] is the f64 reference, [`crate::model::real::Lanes32`] the f32 path.
    pub fn simulate_group_as<V: LaneVec>(&self, gains: GainSets, out: Outputs) -> Result<()> {
        with_capacity!(self.joints(), N => {
            let chain = Chain::<N>::new(&self.model)?;
            self.group::<N, V>(&chain, gains, out, None);
        });
        Ok(())
    }

    /// One gain set's trajectory: per step t, q, q_d, e1 = q_d − q and the applied τ (each N
    /// long), and its metrics.
    pub fn simulate_recorded(&self, gains: &Gains) -> Result<(Vec<ChainSample>, Metrics)> {
        self.simulate_recorded_set(GainSets::Shared(std::slice::from_ref(gains)))
    }

    /// [`ChainLoop::simulate_recorded`] of the first gain set of `gains` (per-joint ones
    /// included).
    pub fn simulate_recorded_set(&self, gains: GainSets) -> Result<(Vec<ChainSample>, Metrics)> {
        let gains = gains.one(0);
        let mut samples = Vec::with_capacity(self.steps() as usize + 1);
        let mut metrics = [Metrics::DIVERGED];
        with_capacity!(self.joints(), N => {
            let chain = Chain::<N>::new(&self.model)?;
            let r0 = self.reference::<N>(0.0);
            let (q0, qdot0) = self.initial_state::<N>();
            let tau0 = self.initial_torque::<N>(gains, &r0, &q0, &qdot0);
            let n = self.joints();
            samples.push(ChainSample {
                t: 0.0,
                q: q0[..n].to_vec(),
                qdot: qdot0[..n].to_vec(),
                qd: r0.qd[..n].to_vec(),
                qd_dot: r0.qd_dot[..n].to_vec(),
                e1: (0..n).map(|j| r0.qd[j] - q0[j]).collect(),
                tau: tau0[..n].to_vec(),
                ..ChainSample::default()
            });
            let mut obs = |t: f64,
                           x: &super::step::State<Lanes, N>,
                           tau: &[Lanes; N],
                           r: &Ref<Lanes, N>| {
                samples.push(ChainSample {
                    t,
                    q: (0..n).map(|j| x.q[j].0[0]).collect(),
                    qdot: (0..n).map(|j| x.qdot[j].0[0]).collect(),
                    qd: (0..n).map(|j| r.qd[j].0[0]).collect(),
                    qd_dot: (0..n).map(|j| r.qd_dot[j].0[0]).collect(),
                    e1: (0..n).map(|j| r.qd[j].0[0] - x.q[j].0[0]).collect(),
                    tau: (0..n).map(|j| tau[j].0[0]).collect(),
                    ..ChainSample::default()
                });
            };
            self.group::<N, Lanes>(
                &chain,
                gains,
                Outputs {
                    fitness: None,
                    metrics: Some(&mut metrics),
                },
                Some(&mut obs),
            );
        });
        Ok((samples, metrics[0]))
    }

    /// τ(0) as the arm receives it: 0 under RISE (τ = (ks+1)(e2 − e2(0)) + ν), a stateless
    /// law's torque at the initial error otherwise.
    fn initial_torque<const N: usize>(
        &self,
        g: GainSets,
        r0: &Ref<f64, N>,
        q0: &[f64; N],
        qdot0: &[f64; N],
    ) -> [f64; N] {
        let Some(k) = self.controller.kind.static_kind() else {
            return [0.0; N];
        };
        let slot = |s: usize, or: f64| -> [f64; N] {
            std::array::from_fn(|j| g.slot(0, s, j).unwrap_or(or))
        };
        let law = StaticLaw::new(k, slot(0, 0.0), slot(1, 0.0), slot(2, 0.0), slot(3, 1.0));
        let x0 = State {
            q: *q0,
            qdot: *qdot0,
            nu: [0.0; N],
        };
        let limit = Clamped {
            limit: match &self.controller.torque_limit {
                Some(l) => std::array::from_fn(|j| l.get(j).copied().unwrap_or(f64::INFINITY)),
                None => [f64::INFINITY; N],
            },
            anti_windup: false,
        };
        applied_torque(&law, &limit, r0, &x0)
    }

    /// M(q) + diag(a), h(q, q̇) and q̈ at one state (the `robot` command; the tests against
    /// Pinocchio).
    pub fn dynamics_at(&self, q: &[f64], qdot: &[f64], tau: &[f64]) -> Result<DynamicsAt> {
        let n = self.joints();
        for (what, v) in [("q", q), ("qdot", qdot), ("tau", tau)] {
            if v.len() != n {
                return Err(Error::input(format!(
                    "{what} has {} values for a robot of {n} joints",
                    v.len()
                )));
            }
            if v.iter().any(|x| !x.is_finite()) {
                return Err(Error::input(format!("{what}: every number must be finite")));
            }
        }
        Ok(with_capacity!(n, N => {
            use crate::model::dynamics::Dynamics;
            let chain = Chain::<N>::new(&self.model)?;
            let pad = |v: &[f64]| -> [f64; N] { std::array::from_fn(|j| v.get(j).copied().unwrap_or(0.0)) };
            let (q, qdot, tau) = (pad(q), pad(qdot), pad(tau));
            let m = chain.mass_matrix(&q);
            DynamicsAt {
                mass_matrix: m[..n].iter().map(|r| r[..n].to_vec()).collect(),
                bias: chain.bias(&q, &qdot)[..n].to_vec(),
                qddot: chain.forward_dynamics(&q, &qdot, &tau, &[0.0; N])[..n].to_vec(),
            }
        }))
    }

    /// Whether the box's largest ks (RISE's default box without `ks_max`) makes the
    /// (ks+1)·ė1 term faster than explicit RK4 is stable at dt, judged at q = 0: the rate
    /// (ks+1)/λ_min of M + diag(a) against RK4's stability limit 2.785/dt on the negative real
    /// axis. Some(warning) naming the joint that moves most in that mode, and what to change.
    pub fn stiffness_warning(&self, ks_max: Option<f64>) -> Option<String> {
        let ks = ks_max.unwrap_or(RISE_UPPER[0]);
        let n = self.joints();
        let (j, d) = with_capacity!(n, N => {
            let chain = Chain::<N>::new(&self.model).ok()?;
            chain.lightest_mode(&[0.0; N])
        });
        let rate = (ks + 1.0) / d;
        let limit = 2.785 / self.task.dt;
        (rate > limit).then(|| {
            format!(
                "joint '{}' is stiff for RK4 at dt = {}: (ks+1)/m = {:.3e} 1/s at ks = {ks}, with \
                 m = {:.3e} the smallest eigenvalue of M + diag(armature), exceeds RK4's limit \
                 2.79/dt = {:.3e}; expect diverged runs (fitness inf): give robot.armature (e.g. \
                 0.1), a smaller dt or a smaller box",
                self.model.bodies[j].joint, self.task.dt, rate, d, limit
            )
        })
    }
}

/// M(q) + diag(a), h(q, q̇) and q̈ at one state.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct DynamicsAt {
    /// M(q) + diag(a), row by row.
    pub mass_matrix: Vec<Vec<f64>>,
    /// h(q, q̇) = C(q, q̇) q̇ + g(q).
    pub bias: Vec<f64>,
    /// q̈ = (M + diag(a))⁻¹ (τ − h − b q̇ − f sgn q̇) by the articulated-body algorithm.
    pub qddot: Vec<f64>,
}

/// The plants of a URDF robot every gain set is evaluated on, and how their costs become one
/// fitness: the nominal closed loop alone, or an uncertainty set's M perturbed ones.
#[derive(Clone, Debug)]
pub struct ChainEnsemble {
    /// The M closed loops, plant 0 first.
    pub loops: Vec<ChainLoop>,
    /// How the M costs of one gain set become its fitness.
    pub aggregate: Aggregate,
}

impl ChainEnsemble {
    /// The nominal plant alone.
    pub fn nominal(cl: ChainLoop) -> ChainEnsemble {
        ChainEnsemble {
            loops: vec![cl],
            aggregate: Aggregate::Mean,
        }
    }

    /// The plants of `u` around the nominal loop `cl` (nominal, listed, sampled, in order).
    pub fn new(cl: &ChainLoop, u: &ChainUncertainty) -> Result<ChainEnsemble> {
        let loops = u
            .perturbations(cl.joints())?
            .iter()
            .enumerate()
            .map(|(k, (what, p))| cl.perturbed(p, what, k as u64))
            .collect::<Result<Vec<_>>>()?;
        Ok(ChainEnsemble {
            loops,
            aggregate: u.aggregate,
        })
    }

    /// M, the number of plants.
    pub fn plants(&self) -> usize {
        self.loops.len()
    }

    /// The first plant.
    pub fn first(&self) -> &ChainLoop {
        &self.loops[0]
    }

    /// One fitness per gain set from the gain-major costs of `Evaluator::evaluate_each`.
    pub fn aggregate_each(&self, each: &[f64]) -> Vec<f64> {
        self.aggregate.each(each, self.plants())
    }
}

/// Gain sets per batched group of a chain (as the paper's arm).
pub const CHAIN_GROUP: usize = GROUP;
