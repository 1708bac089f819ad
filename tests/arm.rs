//! The real arm (torque limits, anti-windup, a sampled controller, sensor noise, the metrics
//! and the cost) against scalar f64 loops written here from the paper's equations, and its
//! properties: the features off give the paper's bits, σ = 0 is no noise, the noise is common
//! to every gain set, and bad settings are refused before any work.

mod common;
use common::paper_arm::{reference, Arm};
use common::*;

use rise_pso::config::Config;
use rise_pso::eval::cpu::CpuEvaluator;
use rise_pso::model::controller::Kind;
use rise_pso::model::cost::{Cost, Metrics};
use rise_pso::model::scenario::Start;
use rise_pso::sim::{self, ClosedLoop};
use rise_pso::{Evaluator, Gains};

fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The settings of a scalar run.
#[derive(Clone, Copy)]
struct Setup {
    start: Start,
    limit: Option<f64>,
    anti_windup: bool,
    /// Steps per controller sample (None: continuous).
    sample_steps: Option<usize>,
    /// A stateless law and its gains instead of RISE.
    law: Option<(Kind, [f64; 4])>,
}

/// The PD and sliding-mode laws as the issue writes them, joint by joint: PD τ = Kp e1 + Kd ė1;
/// SMC s = ė1 + λ e1, τ = k s + η sgn(s); SMC-sat τ = k s + η sat(s/φ), sat = clamp to ±1;
/// MuJoCo's position servo τ = kp e1 − kv q̇ (q̇ as measured).
fn static_law(kind: Kind, g: &[f64; 4], e1: f64, e1_dot: f64, qdot: f64) -> f64 {
    match kind {
        Kind::Pd => g[0] * e1 + g[1] * e1_dot,
        Kind::Position => g[0] * e1 - g[1] * qdot,
        Kind::Smc => {
            let s = e1_dot + g[0] * e1;
            g[1] * s + g[2] * sgn(s)
        }
        Kind::SmcSat => {
            let s = e1_dot + g[0] * e1;
            g[1] * s + g[2] * (s / g[3]).clamp(-1.0, 1.0)
        }
        Kind::Rise => unreachable!("RISE is not a stateless law"),
    }
}

/// Everything of one scalar run: the metrics and the torque over each step i = 0..N − 1.
struct Run {
    metrics: Metrics,
    tau: Vec<[f64; 3]>,
}

/// One closed loop stepped by hand: RK4 at dt = 1e-3 over T = 10 s, the RISE law of eq. (8)
/// (continuous at every stage, or held between samples), τ clamped to ±L, ν's rate held at 0
/// on a clamped joint pushing further (anti-windup), the noise `noise[k]` added to what sample
/// k measures, and the metrics as model/cost.rs defines them.
fn scalar_run(arm: &Arm, g: Gains, a1: f64, s: Setup, noise: Option<&[[f64; 6]]>) -> Run {
    let (h, n) = (1e-3, 10_000usize);
    let ks1 = g.ks + 1.0;
    let (qd0, qd_dot0, _) = reference(0.0);
    let (mut q, mut w) = match s.start {
        Start::Zero => ([0.0; 3], [0.0; 3]),
        Start::Trajectory => (qd0, qd_dot0),
    };
    let clamp = |x: f64| match s.limit {
        Some(l) => x.clamp(-l, l),
        None => x,
    };
    let winding = |tau: f64, rate: f64| match s.limit {
        Some(l) if s.anti_windup => (tau > l && rate > 0.0) || (tau < -l && rate < 0.0),
        _ => false,
    };
    let nz = |k: usize| noise.map_or([0.0; 6], |v| v[k]);
    // e2 of a measured state at t.
    let e2_of = |t: f64, q: &[f64; 3], w: &[f64; 3], n: [f64; 6]| -> [f64; 3] {
        let (qd, qd_dot, _) = reference(t);
        std::array::from_fn(|j| (qd_dot[j] - (w[j] + n[3 + j])) + a1 * (qd[j] - (q[j] + n[j])))
    };
    // τ of a stateless law at a measured state at t.
    let static_tau = |t: f64, q: &[f64; 3], w: &[f64; 3], n: [f64; 6]| -> Option<[f64; 3]> {
        let (kind, g) = s.law?;
        let (qd, qd_dot, _) = reference(t);
        Some(std::array::from_fn(|j| {
            clamp(static_law(
                kind,
                &g,
                qd[j] - (q[j] + n[j]),
                qd_dot[j] - (w[j] + n[3 + j]),
                w[j] + n[3 + j],
            ))
        }))
    };
    let e2_0 = e2_of(
        0.0,
        &q,
        &w,
        if s.sample_steps.is_some() {
            nz(0)
        } else {
            [0.0; 6]
        },
    );
    let mut nu = [0.0; 3];
    // A sample: the held torque, and ν integrated.
    let sample = |t: f64, q: &[f64; 3], w: &[f64; 3], nu: &mut [f64; 3], k: usize| {
        if let Some(held) = static_tau(t, q, w, nz(k)) {
            return held;
        }
        let e2 = e2_of(t, q, w, nz(k));
        let ts = h * s.sample_steps.unwrap() as f64;
        let mut held = [0.0; 3];
        for j in 0..3 {
            let tau = ks1 * (e2[j] - e2_0[j]) + nu[j];
            let rate = ks1 * g.alpha2 * e2[j] + g.beta1 * sgn(e2[j]);
            held[j] = clamp(tau);
            if !winding(tau, rate) {
                nu[j] += ts * rate;
            }
        }
        held
    };
    let mut held = [0.0; 3];
    if s.sample_steps.is_some() {
        held = sample(0.0, &q, &w, &mut nu, 0);
    }
    // ẋ of x = [q, q̇, ν] at t, and the torque the arm receives there.
    let rhs = |t: f64, x: &[f64; 9], held: &[f64; 3]| -> ([f64; 9], [f64; 3]) {
        let (q, w, nu) = ([x[0], x[1], x[2]], [x[3], x[4], x[5]], [x[6], x[7], x[8]]);
        let (_, _, tau_d) = reference(t);
        let mut tau = *held;
        let mut rate = [0.0; 3];
        if let (None, Some(law)) = (s.sample_steps, static_tau(t, &q, &w, [0.0; 6])) {
            tau = law;
        } else if s.sample_steps.is_none() {
            let e2 = e2_of(t, &q, &w, [0.0; 6]);
            for j in 0..3 {
                let law = ks1 * (e2[j] - e2_0[j]) + nu[j];
                rate[j] = ks1 * g.alpha2 * e2[j] + g.beta1 * sgn(e2[j]);
                if winding(law, rate[j]) {
                    rate[j] = 0.0;
                }
                tau[j] = clamp(law);
            }
        }
        let a = arm.qddot(q, w, tau, tau_d);
        (
            [
                w[0], w[1], w[2], a[0], a[1], a[2], rate[0], rate[1], rate[2],
            ],
            tau,
        )
    };
    let mut x = [q[0], q[1], q[2], w[0], w[1], w[2], nu[0], nu[1], nu[2]];
    let (mut sum, mut sq, mut peak, mut tv, mut max_e) = (0.0, 0.0, 0.0f64, 0.0, 0.0f64);
    let mut taus = Vec::with_capacity(n);
    for i in 0..n {
        let t = i as f64 * h;
        let (k1, tau1) = rhs(t, &x, &held);
        let (k2, tau2) = rhs(
            t + h / 2.0,
            &std::array::from_fn(|v| x[v] + h / 2.0 * k1[v]),
            &held,
        );
        let (k3, tau3) = rhs(
            t + h / 2.0,
            &std::array::from_fn(|v| x[v] + h / 2.0 * k2[v]),
            &held,
        );
        let (k4, tau4) = rhs(t + h, &std::array::from_fn(|v| x[v] + h * k3[v]), &held);
        x = std::array::from_fn(|v| x[v] + h / 6.0 * (k1[v] + 2.0 * k2[v] + 2.0 * k3[v] + k4[v]));
        // The torque the arm received over this step: held since the last sample, or the
        // stages' torques weighted as RK4 weighs the stages.
        let tau: [f64; 3] = match s.sample_steps {
            Some(_) => held,
            None => {
                std::array::from_fn(|j| (tau1[j] + 2.0 * tau2[j] + 2.0 * tau3[j] + tau4[j]) / 6.0)
            }
        };
        let t1 = (i + 1) as f64 * h;
        (q, w, nu) = ([x[0], x[1], x[2]], [x[3], x[4], x[5]], [x[6], x[7], x[8]]);
        if let Some(m) = s.sample_steps {
            if (i + 1) % m == 0 {
                held = sample(t1, &q, &w, &mut nu, (i + 1) / m);
                x[6..9].copy_from_slice(&nu);
            }
        }
        if x.iter().any(|v| v.is_nan() || v.abs() > 1e6) {
            return Run {
                metrics: Metrics::DIVERGED,
                tau: taus,
            };
        }
        let (qd, _, _) = reference(t1);
        let e = (0..3).map(|j| (qd[j] - q[j]).powi(2)).sum::<f64>().sqrt();
        sum += e;
        max_e = max_e.max(e);
        sq += tau.iter().map(|v| v * v).sum::<f64>();
        peak = tau.iter().fold(peak, |p, v| p.max(v.abs()));
        if let Some(prev) = taus.last() {
            tv += (0..3).map(|j| (tau[j] - prev[j]).abs()).sum::<f64>();
        }
        taus.push(tau);
    }
    Run {
        metrics: Metrics {
            mrse: sum / n as f64,
            rms_tau: (sq / n as f64).sqrt(),
            peak_tau: peak,
            tv_tau: tv / 10.0,
            max_e,
        },
        tau: taus,
    }
}

fn closed_loop(toml: &str) -> ClosedLoop {
    Config::parse(toml).unwrap().closed_loop().unwrap()
}

fn settings_toml(s: Setup) -> String {
    let mut t = format!("[scenario]\nstart = \"{}\"\n[controller]\n", s.start.name());
    if let Some(l) = s.limit {
        t.push_str(&format!("torque_limit = [{l:?}, {l:?}, {l:?}]\n"));
    }
    if s.anti_windup {
        t.push_str("anti_windup = \"conditional\"\n");
    }
    if let Some(m) = s.sample_steps {
        t.push_str(&format!("sample_period = {:?}\n", m as f64 * 1e-3));
    }
    if let Some((kind, _)) = s.law {
        t.push_str(&format!("kind = \"{kind}\"\n"));
    }
    t
}

fn assert_close(what: &str, got: &Metrics, want: &Metrics, rel: f64) {
    for ((name, g), w) in Metrics::NAMES.iter().zip(got.values()).zip(want.values()) {
        let r = ((g - w) / w).abs();
        assert!(r <= rel, "{what}: {name} = {g}, by hand {w} (rel {r:.2e})");
    }
}

const GAINS: [Gains; 4] = [
    Gains::PAPER,
    Gains::new(10.0, 3.0, 5.0),
    Gains::new(5.0, 1.0, 2.0),
    Gains::new(20.0, 10.0, 12.0),
];

/// Torque-limited continuous control, with and without anti-windup, against the scalar loop;
/// the limit must actually bite (peak τ = L) and change the result.
#[test]
fn saturated_runs_match_a_scalar_loop() {
    for start in Start::ALL {
        for anti_windup in [false, true] {
            let s = Setup {
                start,
                limit: Some(50.0),
                anti_windup,
                sample_steps: None,
                law: None,
            };
            let cl = closed_loop(&settings_toml(s));
            let free = closed_loop(&settings_toml(Setup {
                limit: None,
                anti_windup: false,
                ..s
            }));
            let mut bit = 0;
            for g in GAINS {
                let got = sim::metrics(&cl, &g);
                let want = scalar_run(&Arm::of(&cl), g, 5.0, s, None).metrics;
                let what = format!("{start} limit 50 anti_windup {anti_windup} {g:?}");
                eprintln!("{what}: {got:?}");
                assert!(got.finite(), "{what}");
                assert_close(&what, &got, &want, 1e-8);
                if got.peak_tau == 50.0 {
                    bit += 1;
                    assert_ne!(got, sim::metrics(&free, &g), "{what}");
                }
            }
            assert!(bit >= 2, "{start}: the limit never bit");
        }
    }
}

/// The sampled controller at Ts = dt (from the zero start) and Ts = 5 dt (from the
/// trajectory, with gains low enough for 200 Hz: higher ones limit-cycle there), with
/// limits and noise, against the scalar loop: τ(t_i) step by step for the first 50 steps to
/// 1e-12, then the whole run.
#[test]
fn sampled_controller_matches_a_hand_stepped_discrete_loop() {
    let noise = "[scenario.noise]\nq = [1e-3, 2e-3, 1e-3]\nqdot = [1e-2, 1e-2, 2e-2]\nseed = 5\n";
    for (sample_steps, start, gains) in [
        (1, Start::Zero, [GAINS[1], GAINS[2]]),
        (
            5,
            Start::Trajectory,
            [Gains::new(4.0, 0.1, 1.0), Gains::new(4.0, 1.0, 1.0)],
        ),
    ] {
        for (limit, with_noise) in [(None, false), (Some(50.0), false), (Some(50.0), true)] {
            let s = Setup {
                start,
                limit,
                anti_windup: limit.is_some(),
                sample_steps: Some(sample_steps),
                law: None,
            };
            let mut toml = settings_toml(s);
            if with_noise {
                toml.push_str(noise);
            }
            let cl = closed_loop(&toml);
            assert_eq!(cl.noise.is_some(), with_noise);
            for g in gains {
                let what =
                    format!("Ts = {sample_steps} dt, limit {limit:?}, noise {with_noise}, {g:?}");
                let want = scalar_run(&Arm::of(&cl), g, 5.0, s, cl.noise.as_deref());
                let (samples, got) = sim::simulate_recorded(&cl, &g);
                for (i, (sample, hand)) in samples[1..=50].iter().zip(&want.tau).enumerate() {
                    for (j, (a, b)) in sample.tau.iter().zip(hand).enumerate() {
                        assert!(
                            (a - b).abs() <= 1e-12 * b.abs().max(1.0),
                            "{what}: τ{j}(t_{}) = {a}, by hand {b}",
                            i + 1
                        );
                    }
                }
                // Held: constant between samples.
                // Held: the torque of sample 0 over steps 0..m − 1 (records 1..=m), then sample 1's.
                if sample_steps > 1 {
                    assert_eq!(samples[1].tau, samples[sample_steps].tau, "{what}");
                    assert_ne!(samples[sample_steps].tau, samples[sample_steps + 1].tau);
                }
                eprintln!("{what}: {got:?}");
                if std::env::var_os("ARM_DEBUG").is_some() {
                    for w in (0..10_000).step_by(500) {
                        let d = (w..w + 500)
                            .map(|i| {
                                (0..3)
                                    .map(|j| (samples[i + 1].tau[j] - want.tau[i][j]).abs())
                                    .fold(0.0, f64::max)
                            })
                            .fold(0.0, f64::max);
                        eprintln!("  t {:.1}: max |dtau| {d:.3e}", w as f64 * 1e-3);
                    }
                }
                assert_close(&what, &got, &want.metrics, 1e-8);
            }
        }
    }
}

/// PD, the position servo, SMC and SMC-sat against the scalar loop: continuous, torque-limited, and sampled at
/// 1 kHz with limits and noise; τ(t_i) step by step for the first 50 steps to 1e-10 (the
/// boundary layer's k/φ, up to 600, amplifies the last bits of the state), then the whole
/// run's metrics.
#[test]
fn each_controller_matches_a_scalar_loop() {
    let noise = "[scenario.noise]\nq = [1e-3, 2e-3, 1e-3]\nqdot = [1e-2, 1e-2, 2e-2]\nseed = 5\n";
    let laws: [(Kind, [[f64; 4]; 2]); 4] = [
        (Kind::Pd, [[150.0, 30.0, 0.0, 0.0], [400.0, 20.0, 0.0, 0.0]]),
        (
            Kind::Position,
            [[150.0, 30.0, 0.0, 0.0], [400.0, 20.0, 0.0, 0.0]],
        ),
        (Kind::Smc, [[5.0, 30.0, 10.0, 0.0], [10.0, 20.0, 5.0, 0.0]]),
        (
            Kind::SmcSat,
            [[5.0, 30.0, 10.0, 0.05], [10.0, 20.0, 5.0, 0.5]],
        ),
    ];
    for (kind, sets) in laws {
        for (limit, sample_steps, with_noise) in [
            (None, None, false),
            (Some(50.0), None, false),
            (Some(50.0), Some(1), true),
        ] {
            for start in Start::ALL {
                for g in sets {
                    let s = Setup {
                        start,
                        limit,
                        anti_windup: false,
                        sample_steps,
                        law: Some((kind, g)),
                    };
                    let mut toml = settings_toml(s);
                    if with_noise {
                        toml.push_str(noise);
                    }
                    let cl = closed_loop(&toml);
                    let gains = kind.gains(&g[..kind.dim()]).unwrap();
                    let what = format!("{kind} {start} {g:?} limit {limit:?} Ts {sample_steps:?}");
                    let want =
                        scalar_run(&Arm::of(&cl), Gains::default(), 5.0, s, cl.noise.as_deref());
                    let (samples, got) = sim::simulate_recorded(&cl, &gains);
                    for (i, (sample, hand)) in samples[1..=50].iter().zip(&want.tau).enumerate() {
                        for (j, (a, b)) in sample.tau.iter().zip(hand).enumerate() {
                            assert!(
                                (a - b).abs() <= 1e-10 * b.abs().max(1.0),
                                "{what}: τ{j}(t_{}) = {a}, by hand {b}",
                                i + 1
                            );
                        }
                    }
                    eprintln!("{what}: {got:?}");
                    assert!(got.finite(), "{what}");
                    assert_close(&what, &got, &want.metrics, 1e-8);
                }
            }
        }
    }
}

/// σ = 0 is no noise, bit for bit; the default cost is the MRSE bit for bit; a limit no run
/// reaches is no limit, bit for bit.
#[test]
fn features_off_give_the_same_bits() {
    let sampled = "[controller]\nsample_period = 0.002\n";
    let base = closed_loop(sampled);
    let zero = closed_loop(&format!(
        "{sampled}[scenario.noise]\nq = [0.0, 0.0, 0.0]\nqdot = [0.0, 0.0, 0.0]\nseed = 9\n"
    ));
    let paper = closed_loop("");
    let unreached = closed_loop("[controller]\ntorque_limit = [1e9, 1e9, 1e9]\n");
    let weighted = closed_loop("[cost]\nmrse = 1.0\nrms_tau = 0.0\ntv_tau = 0.0\n");
    let gains = random_gains(11, 64);
    let eval = |cl: &ClosedLoop| {
        CpuEvaluator::new(cl.clone(), Some(2))
            .unwrap()
            .evaluate(&gains)
            .unwrap()
    };
    let bits = |v: Vec<f64>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(eval(&base)), bits(eval(&zero)));
    let p = bits(eval(&paper));
    assert_eq!(p, bits(eval(&unreached)));
    assert_eq!(p, bits(eval(&weighted)));
    // The metrics' MRSE is the fitness.
    let m = CpuEvaluator::new(paper.clone(), None)
        .unwrap()
        .evaluate_metrics(&gains)
        .unwrap();
    assert_eq!(p, bits(m.iter().map(|x| x.mrse).collect()));
    assert!(
        p.iter().any(|b| f64::from_bits(*b).is_infinite()),
        "no diverged run"
    );
}

/// The same noise for every gain set on a plant (a gain set's result does not depend on its
/// place in the batch), another realization on another plant, the same from run to run.
#[test]
fn noise_is_common_to_gain_sets_and_drawn_per_plant() {
    let toml = "[controller]\nsample_period = 0.001\n\
        [scenario.noise]\nq = [1e-3, 1e-3, 1e-3]\nqdot = [1e-2, 1e-2, 1e-2]\nseed = 2\n\
        [uncertainty]\ninclude_nominal = true\n[[uncertainty.plant]]\nmass = [0.0, 0.0, 0.0]\n";
    let cfg = Config::parse(toml).unwrap();
    let e = cfg.ensemble().unwrap();
    assert_eq!(e.plants(), 2);
    // Plant 1 is the nominal arm again, with its own realization.
    assert_ne!(e.loops[0].noise, e.loops[1].noise);
    // Gains that track at 1 kHz (most of the paper's box diverges there).
    let gains: Vec<Gains> = random_gains(3, 40)
        .iter()
        .map(|g| Gains::new(10.0 + g.ks * 2.0 / 3.0, g.beta1, 5.0 + g.alpha2 * 5.0 / 6.0))
        .collect();
    let mut ev = CpuEvaluator::with_ensemble(e.clone(), Some(2)).unwrap();
    let all = ev.evaluate_each(&gains).unwrap();
    for (k, g) in gains.iter().enumerate().step_by(7) {
        let alone = ev.evaluate_each(std::slice::from_ref(g)).unwrap();
        assert_eq!(alone[0].to_bits(), all[2 * k].to_bits(), "{g:?}");
        assert_eq!(alone[1].to_bits(), all[2 * k + 1].to_bits(), "{g:?}");
    }
    let finite = (0..gains.len()).filter(|k| all[2 * k].is_finite()).count();
    let differ = (0..gains.len())
        .filter(|k| all[2 * k].is_finite() && all[2 * k] != all[2 * k + 1])
        .count();
    assert!(finite >= 20, "only {finite} runs track");
    assert_eq!(differ, finite, "two realizations gave the same costs");
    let again = CpuEvaluator::with_ensemble(cfg.ensemble().unwrap(), Some(1))
        .unwrap()
        .evaluate_each(&gains)
        .unwrap();
    assert_eq!(all, again);
}

/// The cost's weighted sum, from the metrics.
#[test]
fn cost_weights_the_metrics() {
    let w = Cost {
        mrse: 2.0,
        rms_tau: 1e-3,
        tv_tau: 1e-4,
    };
    let cl = closed_loop("[cost]\nmrse = 2.0\nrms_tau = 1e-3\ntv_tau = 1e-4\n");
    assert_eq!(cl.cost, w);
    for g in GAINS {
        let m = sim::metrics(&cl, &g);
        assert_eq!(sim::mrse(&cl, &g), w.of(&m));
        assert_eq!(w.of(&m), 2.0 * m.mrse + 1e-3 * m.rms_tau + 1e-4 * m.tv_tau);
    }
}

/// Bad real-arm settings: one line, a non-zero exit, before any work.
#[test]
fn bad_real_arm_settings_are_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "[controller]\ntorque_limit = [50.0, 0.0, 50.0]\n",
            "torque_limit",
        ),
        (
            "[controller]\ntorque_limit = [50.0, -1.0, 50.0]\n",
            "torque_limit",
        ),
        (
            "[controller]\ntorque_limit = [nan, 50.0, 50.0]\n",
            "torque_limit",
        ),
        ("[controller]\ntorque_limit = [50.0, 50.0]\n", "line 2"),
        (
            "[controller]\nanti_windup = \"conditional\"\n",
            "anti_windup",
        ),
        ("[controller]\nanti_windup = \"always\"\n", "line 2"),
        ("[controller]\nsample_period = 0.0015\n", "multiple of dt"),
        ("[controller]\nsample_period = 20.0\n", "horizon"),
        ("[controller]\nsample_period = -0.001\n", "sample_period"),
        (
            "[scenario.noise]\nq = [1e-3, 1e-3, 1e-3]\n",
            "sample_period",
        ),
        (
            "[controller]\nsample_period = 0.001\n[scenario.noise]\nq = [1e-3, -1e-3, 1e-3]\n",
            "noise",
        ),
        ("[cost]\nmrse = 0.0\n", "all zero"),
        ("[cost]\nrms_tau = -1.0\n", "cost.rms_tau"),
        ("[cost]\ntv_tau = nan\n", "cost.tv_tau"),
        ("[cost]\nchattering = 1.0\n", "unknown field"),
        (
            "[controller]\ntorque_limt = [50.0, 50.0, 50.0]\n",
            "unknown field",
        ),
        ("[scenario.noise]\nsigma = 1.0\n", "unknown field"),
    ];
    for (i, (toml, want)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("bad{i}.toml"));
        std::fs::write(&path, toml).unwrap();
        for cmd in ["evaluate", "tune"] {
            let mut args = vec![cmd, "--config", path.to_str().unwrap(), "--backend", "cpu"];
            if cmd == "evaluate" {
                args.extend(["--gains", "1,1,1"]);
            }
            refused_at_once(&args, want, toml);
        }
    }
}

/// `tune --controller KIND` searches the kind's own box in its own dimension, and reports the
/// gains by name.
#[test]
fn each_controller_tunes_in_its_own_box() {
    for kind in [Kind::Pd, Kind::Position, Kind::Smc, Kind::SmcSat] {
        let v = run_json(&[
            "tune",
            "--controller",
            kind.name(),
            "--backend",
            "cpu",
            "--horizon",
            "1",
            "--particles",
            "10",
            "--iterations",
            "6",
            "--format",
            "json",
        ]);
        assert_eq!(v["controller"], kind.name());
        assert!(v.get("ks").is_none(), "{v}");
        let (lo, hi) = kind.default_box();
        let g = v["gains"].as_object().unwrap();
        assert_eq!(g.len(), kind.dim());
        for (k, name) in kind.gain_names().iter().enumerate() {
            let x = g[*name].as_f64().unwrap();
            assert!((lo[k]..=hi[k]).contains(&x), "{kind} {name} = {x}");
        }
        assert_eq!(v["settings"]["pso"]["lower"], serde_json::json!(lo));
        assert!(v["best_cost"].as_f64().unwrap() < 1.5, "{v}");
        // The text names the gains too.
        let o = run(&[
            "tune",
            "--controller",
            kind.name(),
            "--backend",
            "cpu",
            "--horizon",
            "1",
            "--particles",
            "10",
            "--iterations",
            "6",
            "--quiet",
        ]);
        let text = stdout(&o);
        assert!(text.contains(&format!("controller {kind}")), "{text}");
        assert!(
            text.contains(&format!("{} = ", kind.gain_names()[1])),
            "{text}"
        );
    }
}

/// Bad controller settings: one line, a non-zero exit, before any work.
#[test]
fn bad_controller_settings_are_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let file = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let wrong_len = file("a.toml", "[controller]\nkind = \"pd\"\n[controller.pd]\nlower = [0.0, 0.0, 0.0]\nupper = [1.0, 1.0, 1.0]\n");
    let phi_lo = file("b.toml", "[controller]\nkind = \"smc-sat\"\n[controller.smc-sat]\nlower = [0.0, 0.0, 0.0, 0.0]\nupper = [1.0, 1.0, 1.0, 1.0]\n");
    let pso_box = file(
        "c.toml",
        "[controller]\nkind = \"pd\"\n[pso]\nlower = [1.0, 1.0, 1.0]\n",
    );
    let unknown = file("d.toml", "[controller]\nkind = \"lqr\"\n");
    let header = file("e.csv", "ks,beta1,alpha2\n1,2,3\n");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["evaluate", "--controller", "lqr", "--gains", "1,1"],
            "lqr",
        ),
        (
            vec!["evaluate", "--config", &unknown, "--gains", "1,1"],
            "lqr",
        ),
        (
            vec!["evaluate", "--controller", "pd", "--gains", "1,2,3"],
            "pd takes 2 gains",
        ),
        (
            vec!["evaluate", "--controller", "smc", "--gains", "1,2"],
            "smc takes 3 gains",
        ),
        (
            vec!["evaluate", "--controller", "smc-sat", "--gains", "1,2,3,0"],
            "phi",
        ),
        (
            vec!["simulate", "--controller", "smc-sat", "--gains", "1,2,3,-1"],
            "phi",
        ),
        (
            vec!["evaluate", "--controller", "pd", "--gains-file", &header],
            "kp,kd",
        ),
        (vec!["tune", "--config", &wrong_len], "controller.pd"),
        (vec!["tune", "--config", &phi_lo], "phi"),
        (vec!["tune", "--config", &pso_box], "[controller.pd]"),
        (
            vec!["tune", "--controller", "smc", "--tune-alpha1"],
            "alpha1",
        ),
        (
            vec![
                "study",
                "--controller",
                "pd",
                "--tune-alpha1",
                "--runs",
                "2",
            ],
            "alpha1",
        ),
    ];
    for (args, want) in cases {
        let mut all = args.clone();
        if args[0] != "simulate" {
            all.extend(["--backend", "cpu"]);
        }
        refused_at_once(&all, want, &format!("{args:?}"));
    }
}

/// `args` must fail within 5 s with one stderr line that contains `want` and no panic.
fn refused_at_once(args: &[&str], want: &str, what: &str) {
    let t = std::time::Instant::now();
    let o = run(args);
    let err = stderr(&o);
    assert!(!o.status.success(), "{what}: accepted");
    assert_eq!(err.trim().lines().count(), 1, "{what}: {err}");
    assert!(err.contains(want), "{what}: {err}");
    assert!(!err.contains("panicked"), "{what}: {err}");
    assert!(t.elapsed().as_secs_f64() < 5.0, "{what}: slow refusal");
}
