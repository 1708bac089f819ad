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
//! - the sign term is evaluated at every RK4 stage (no zero-order hold);
//! - the MRSE averages ‖e1(t_i)‖ over the N = T/dt samples t_i = i·dt, i = 1..N (t = 0 is
//!   excluded);
//! - a run is diverged once a state component exceeds `scenario.divergence_bound` (1e6 by
//!   default) in magnitude or stops being finite: its integration stops and its fitness is +∞.

use crate::error::Result;
use crate::model::real::{each, Lanes, Real, LANES};
use crate::model::rise::{errors, ControllerParams, Gains, RiseLaw};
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
    /// The controller's untuned settings (α1).
    pub controller: ControllerParams,
}

impl ClosedLoop {
    /// Validates the three parts and derives the plant; the error names the first bad value.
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

    /// N = T/dt, the RK4 steps of one run and the samples of its MRSE (eq. 10).
    pub fn steps(&self) -> u64 {
        self.scenario.steps()
    }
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

/// One classic RK4 step of size h from t (r0 = reference at t, rh at t + h/2, r1 at t + h).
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
    let half = T::splat(0.5) * h;
    let two = T::splat(2.0);
    let k1 = closed_loop_rhs(plant, law, r0, x);
    let x2: State<T> = each(|i| x[i] + half * k1[i]);
    let k2 = closed_loop_rhs(plant, law, rh, &x2);
    let x3: State<T> = each(|i| x[i] + half * k2[i]);
    let k3 = closed_loop_rhs(plant, law, rh, &x3);
    let x4: State<T> = each(|i| x[i] + h * k3[i]);
    let k4 = closed_loop_rhs(plant, law, r1, &x4);
    let sixth = h / T::splat(6.0);
    each(|i| x[i] + sixth * (k1[i] + two * k2[i] + two * k3[i] + k4[i]))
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

/// What an observer of [`simulate_group`] sees after each step: t_i, then block 0's state,
/// law and reference (lane 0 is the first gain set).
pub type Observer<'a> = dyn FnMut(f64, &State<Lanes>, &RiseLaw<Lanes>, &Ref<Lanes>) + 'a;

/// Integrates up to [`GROUP`] gain sets side by side and writes their MRSE into `mrse`
/// (+∞ for a diverged run).
pub fn simulate_group(
    cl: &ClosedLoop,
    gains: &[Gains],
    mrse: &mut [f64],
    observe: Option<&mut Observer>,
) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the features were detected above.
            return unsafe { simulate_group_avx512(cl, gains, mrse, observe) };
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the features were detected above.
            return unsafe { simulate_group_avx2(cl, gains, mrse, observe) };
        }
    }
    simulate_group_body(cl, gains, mrse, observe)
}

// The same code compiled for wider registers. Rust never contracts a·b + c into an FMA, so
// every path gives the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
fn simulate_group_avx512(
    cl: &ClosedLoop,
    gains: &[Gains],
    mrse: &mut [f64],
    observe: Option<&mut Observer>,
) {
    simulate_group_body(cl, gains, mrse, observe)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn simulate_group_avx2(
    cl: &ClosedLoop,
    gains: &[Gains],
    mrse: &mut [f64],
    observe: Option<&mut Observer>,
) {
    simulate_group_body(cl, gains, mrse, observe)
}

#[inline(always)]
fn simulate_group_body(
    cl: &ClosedLoop,
    gains: &[Gains],
    mrse: &mut [f64],
    mut observe: Option<&mut Observer>,
) {
    let n_gains = gains.len();
    assert!(n_gains <= GROUP && mrse.len() == n_gains && n_gains > 0);
    let blocks = n_gains.div_ceil(LANES);
    // Lanes past the last gain set repeat it; their results are dropped.
    let gain = |b: usize, l: usize| gains[(b * LANES + l).min(n_gains - 1)];
    let lane = |f: &dyn Fn(&Gains) -> f64, b: usize| Lanes(std::array::from_fn(|l| f(&gain(b, l))));

    let (q0, qdot0) = cl.scenario.initial_state();
    let r0 = cl.scenario.reference(0.0);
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

    let mut x = [x0; BLOCKS];
    let mut law = [RiseLaw::<Lanes>::default(); BLOCKS];
    for b in 0..blocks {
        // α1 per lane: the controller's, or the gain set's own when it is tuned.
        let alpha1 = lane(&|g| g.alpha1_or(default_alpha1), b);
        let e2_0 = errors(
            alpha1,
            &r0.qd.map(Lanes::splat),
            &r0.qd_dot.map(Lanes::splat),
            &q0.map(Lanes::splat),
            &qdot0.map(Lanes::splat),
        )
        .e2;
        law[b] = RiseLaw::new(
            lane(&|g| g.ks, b),
            lane(&|g| g.beta1, b),
            lane(&|g| g.alpha2, b),
            alpha1,
            e2_0,
        );
    }
    // 1.0 while a lane is alive, 0.0 once it diverged.
    let mut alive = [Lanes::splat(1.0); BLOCKS];
    let mut live_blocks = blocks;
    let mut sum = [Lanes::splat(0.0); BLOCKS];

    let n = cl.steps();
    let h = cl.scenario.dt;
    let bound = cl.scenario.divergence_bound;
    let mut ref0 = Ref::<Lanes>::at(&cl.scenario, 0.0);
    for i in 0..n {
        let t0 = i as f64 * h;
        let t1 = (i + 1) as f64 * h;
        let refh = Ref::at(&cl.scenario, t0 + 0.5 * h);
        let ref1 = Ref::at(&cl.scenario, t1);
        for b in 0..blocks {
            if alive[b] == Lanes::splat(0.0) {
                continue;
            }
            let xn = rk4_step(
                &cl.plant,
                &law[b],
                &ref0,
                &refh,
                &ref1,
                &x[b],
                Lanes::splat(h),
            );
            let norm = tracking_error_norm(&ref1, &xn);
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
        if let Some(obs) = observe.as_deref_mut() {
            if alive[0].0[0] == 1.0 {
                obs(t1, &x[0], &law[0], &ref1);
            }
        }
        if live_blocks == 0 {
            break;
        }
        ref0 = ref1;
    }
    for (k, m) in mrse.iter_mut().enumerate() {
        let (b, l) = (k / LANES, k % LANES);
        let v = sum[b].0[l] / n as f64;
        *m = if alive[b].0[l] == 1.0 && v.is_finite() {
            v
        } else {
            f64::INFINITY
        };
    }
}

/// The MRSE (eq. 10) of one gain set; +∞ if the run diverged.
pub fn mrse(cl: &ClosedLoop, gains: &Gains) -> f64 {
    let mut out = [0.0];
    simulate_group(cl, std::slice::from_ref(gains), &mut out, None);
    out[0]
}

/// One run with its trajectory: every sample t_i = i·dt, i = 0..N (the first is x(0)), and the
/// MRSE. A diverged run's trajectory ends at its last finite sample.
pub fn simulate_recorded(cl: &ClosedLoop, gains: &Gains) -> (Vec<Sample>, f64) {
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
    // τ(0) = (ks+1)(e2(0) − e2(0)) + ν(0) = 0.
    samples.push(Sample {
        t: 0.0,
        q: q0,
        qd: r0.qd,
        e1: err0.e1,
        tau: [0.0; 3],
    });
    let lane0 = |a: &[Lanes; 3]| [a[0].0[0], a[1].0[0], a[2].0[0]];
    let mut record = |t: f64, x: &State<Lanes>, law: &RiseLaw<Lanes>, r: &Ref<Lanes>| {
        let (q, qdot, nu) = split(x);
        let err = errors(law.alpha1, &r.qd, &r.qd_dot, &q, &qdot);
        samples.push(Sample {
            t,
            q: lane0(&q),
            qd: lane0(&r.qd),
            e1: lane0(&err.e1),
            tau: lane0(&law.torque(&err.e2, &nu)),
        });
    };
    let mut out = [0.0];
    simulate_group(cl, std::slice::from_ref(gains), &mut out, Some(&mut record));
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
