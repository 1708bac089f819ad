//! The CPU reference: the closed loop of eqs. (1) and (5)–(8) integrated by classic RK4 on
//! the 9-state x = [q, q̇, ν], and its MRSE (eq. 10).
//!
//! Stage by stage this is the twin of `shaders/closed_loop.wgsl`: `closed_loop_rhs`,
//! `rk4_step` and the sample loop of `simulate_group` have the same names and the same order of
//! terms there.
//!
//! Choices the paper leaves open, made here:
//! - the sign term is evaluated at every RK4 stage (no zero-order hold);
//! - the MRSE averages ‖e1(t_i)‖ over the N = T/dt samples t_i = i·dt, i = 1..N (t = 0 is
//!   excluded);
//! - a run is diverged once a state component exceeds `scenario.divergence_bound` (1e6 by
//!   default) in magnitude or stops being finite: its integration stops and its fitness is +∞.

use crate::error::Result;
use crate::model::rise::{errors, ControllerParams, Gains, RiseLaw};
use crate::model::robot::{forward_dynamics, Plant, RobotParams};
use crate::model::scenario::{Reference, Scenario};

/// x = [q1, q2, q3, q̇1, q̇2, q̇3, ν1, ν2, ν3].
pub type State = [f64; 9];

/// Everything a closed-loop run needs except the gains: validated once.
#[derive(Clone, Debug)]
pub struct ClosedLoop {
    pub robot: RobotParams,
    pub plant: Plant,
    pub scenario: Scenario,
    pub controller: ControllerParams,
}

impl ClosedLoop {
    pub fn new(
        robot: &RobotParams,
        scenario: &Scenario,
        controller: &ControllerParams,
    ) -> Result<Self> {
        robot.validate()?;
        scenario.validate()?;
        controller.validate()?;
        Ok(ClosedLoop {
            robot: robot.clone(),
            plant: Plant::new(robot),
            scenario: scenario.clone(),
            controller: controller.clone(),
        })
    }

    pub fn steps(&self) -> u64 {
        self.scenario.steps()
    }

    /// x(0) and the control law of one gain set.
    pub fn initial(&self, gains: &Gains) -> (State, RiseLaw) {
        let (q0, qdot0) = self.scenario.initial_state();
        let r0 = self.scenario.reference(0.0);
        let law = RiseLaw::new(gains, self.controller.alpha1, &r0, &q0, &qdot0);
        let mut x = [0.0; 9];
        x[0..3].copy_from_slice(&q0);
        x[3..6].copy_from_slice(&qdot0);
        (x, law)
    }
}

#[inline(always)]
fn split(x: &State) -> ([f64; 3], [f64; 3], [f64; 3]) {
    ([x[0], x[1], x[2]], [x[3], x[4], x[5]], [x[6], x[7], x[8]])
}

/// ẋ = [q̇, q̈, ν̇] of the closed loop at reference r.
#[inline(always)]
pub fn closed_loop_rhs(plant: &Plant, law: &RiseLaw, r: &Reference, x: &State) -> State {
    let (q, qdot, nu) = split(x);
    let err = errors(law.alpha1, r, &q, &qdot);
    let tau = law.torque(&err.e2, &nu);
    let qddot = forward_dynamics(plant, &q, &qdot, &tau, &r.tau_d);
    let nu_dot = law.nu_dot(&err.e2);
    [
        qdot[0], qdot[1], qdot[2], qddot[0], qddot[1], qddot[2], nu_dot[0], nu_dot[1], nu_dot[2],
    ]
}

/// One classic RK4 step of size h from t (r0 = reference at t, rh at t + h/2, r1 at t + h).
#[inline(always)]
pub fn rk4_step(
    plant: &Plant,
    law: &RiseLaw,
    r0: &Reference,
    rh: &Reference,
    r1: &Reference,
    x: &State,
    h: f64,
) -> State {
    let k1 = closed_loop_rhs(plant, law, r0, x);
    let x2: State = std::array::from_fn(|i| x[i] + 0.5 * h * k1[i]);
    let k2 = closed_loop_rhs(plant, law, rh, &x2);
    let x3: State = std::array::from_fn(|i| x[i] + 0.5 * h * k2[i]);
    let k3 = closed_loop_rhs(plant, law, rh, &x3);
    let x4: State = std::array::from_fn(|i| x[i] + h * k3[i]);
    let k4 = closed_loop_rhs(plant, law, r1, &x4);
    std::array::from_fn(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

/// ‖e1‖ at a sample: the summand of eq. (10).
#[inline(always)]
pub fn tracking_error_norm(r: &Reference, x: &State) -> f64 {
    let e0 = r.qd[0] - x[0];
    let e1 = r.qd[1] - x[1];
    let e2 = r.qd[2] - x[2];
    (e0 * e0 + e1 * e1 + e2 * e2).sqrt()
}

/// False once any component exceeds the bound in magnitude or is NaN.
#[inline(always)]
pub fn within_bound(x: &State, bound: f64) -> bool {
    x.iter().all(|v| v.abs() <= bound)
}

/// Particles integrated in lockstep by [`simulate_group`]: the reference (q_d, q̇_d, τ_d), the
/// same for all of them, is computed once per stage time for the whole group.
pub const GROUP: usize = 16;

/// One sample of a recorded trajectory.
#[derive(Clone, Copy, Debug)]
pub struct Sample {
    pub t: f64,
    pub q: [f64; 3],
    pub qd: [f64; 3],
    pub e1: [f64; 3],
    pub tau: [f64; 3],
}

/// Integrates up to [`GROUP`] gain sets side by side and writes their MRSE into `mrse`
/// (+∞ for a diverged run). `on_sample(lane, t_i, x, r)` sees every sample of every live lane.
pub fn simulate_group(
    cl: &ClosedLoop,
    gains: &[Gains],
    mrse: &mut [f64],
    mut on_sample: impl FnMut(usize, f64, &State, &RiseLaw, &Reference),
) {
    let lanes = gains.len();
    assert!(lanes <= GROUP && mrse.len() == lanes);
    let mut x = [[0.0; 9]; GROUP];
    let mut law = [RiseLaw::default(); GROUP];
    for l in 0..lanes {
        (x[l], law[l]) = cl.initial(&gains[l]);
    }
    let mut alive = [false; GROUP];
    alive[..lanes].fill(true);
    let mut live = lanes;
    let mut sum = [0.0f64; GROUP];

    let n = cl.steps();
    let h = cl.scenario.dt;
    let bound = cl.scenario.divergence_bound;
    let mut r0 = cl.scenario.reference(0.0);
    for i in 0..n {
        let t0 = i as f64 * h;
        let t1 = (i + 1) as f64 * h;
        let rh = cl.scenario.reference(t0 + 0.5 * h);
        let r1 = cl.scenario.reference(t1);
        for l in 0..lanes {
            if !alive[l] {
                continue;
            }
            let xn = rk4_step(&cl.plant, &law[l], &r0, &rh, &r1, &x[l], h);
            if within_bound(&xn, bound) {
                x[l] = xn;
                sum[l] += tracking_error_norm(&r1, &xn);
                on_sample(l, t1, &xn, &law[l], &r1);
            } else {
                alive[l] = false;
                live -= 1;
            }
        }
        if live == 0 {
            break;
        }
        r0 = r1;
    }
    for l in 0..lanes {
        let m = sum[l] / n as f64;
        mrse[l] = if alive[l] && m.is_finite() {
            m
        } else {
            f64::INFINITY
        };
    }
}

/// The MRSE (eq. 10) of one gain set; +∞ if the run diverged.
pub fn mrse(cl: &ClosedLoop, gains: &Gains) -> f64 {
    let mut out = [0.0];
    simulate_group(
        cl,
        std::slice::from_ref(gains),
        &mut out,
        |_, _, _, _, _| {},
    );
    out[0]
}

/// One run with its trajectory: every sample t_i = i·dt, i = 0..N (the first is x(0)), and the
/// MRSE. A diverged run's trajectory ends at its last finite sample.
pub fn simulate_recorded(cl: &ClosedLoop, gains: &Gains) -> (Vec<Sample>, f64) {
    let mut samples = Vec::with_capacity(cl.steps() as usize + 1);
    let record = |t: f64, x: &State, law: &RiseLaw, r: &Reference| {
        let (q, qdot, nu) = split(x);
        let err = errors(law.alpha1, r, &q, &qdot);
        Sample {
            t,
            q,
            qd: r.qd,
            e1: err.e1,
            tau: law.torque(&err.e2, &nu),
        }
    };
    let (x0, law0) = cl.initial(gains);
    samples.push(record(0.0, &x0, &law0, &cl.scenario.reference(0.0)));
    let mut out = [0.0];
    simulate_group(
        cl,
        std::slice::from_ref(gains),
        &mut out,
        |_, t, x, law, r| samples.push(record(t, x, law, r)),
    );
    (samples, out[0])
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
            &ControllerParams { alpha1 },
        )
        .unwrap()
    }

    #[test]
    fn group_equals_single_runs() {
        let c = cl(Start::Trajectory, 5.0);
        let gains: Vec<Gains> = (0..5)
            .map(|i| Gains::new(3.0 * i as f64, 30.0 - 5.0 * i as f64, 1.0 + i as f64))
            .collect();
        let mut together = vec![0.0; gains.len()];
        simulate_group(&c, &gains, &mut together, |_, _, _, _, _| {});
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
        assert_eq!(m, f64::INFINITY);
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
        assert!((mean - m).abs() <= 1e-12 * m);
        // τ(0) = 0 by construction of eq. (8).
        assert!(samples[0].tau.iter().all(|v| v.abs() < 1e-15));
    }
}
