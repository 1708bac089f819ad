//! The accepted accuracy criterion for an f32 (or f64) backend against the f64 CPU reference:
//! the closed loops of the paper and of the real arm, 300 random gain sets, the
//! conditioning-aware tolerance. Shared by tests/gpu.rs (the shader) and tests/cpu_f32.rs (the
//! CPU's f32 path).
#![allow(dead_code)]

use rise_pso::config::Config;
use rise_pso::eval::cpu::CpuEvaluator;
use rise_pso::model::controller::ControllerParams;
use rise_pso::model::controller::Kind;
use rise_pso::model::robot::RobotParams;
use rise_pso::model::scenario::{Scenario, Start};
use rise_pso::sim::ClosedLoop;
use rise_pso::{Ensemble, Evaluator, Gains};

/// Makes a backend's evaluator for one closed loop.
pub type MakeEvaluator = Box<dyn Fn(&ClosedLoop) -> Box<dyn Evaluator>>;

/// A backend under test: its precision's name and how it is made for a closed loop.
pub struct Backend {
    pub precision: &'static str,
    pub make: MakeEvaluator,
}

pub fn closed_loop(start: Start, alpha1: f64, horizon: f64) -> ClosedLoop {
    let scenario = Scenario {
        start,
        horizon,
        ..Scenario::default()
    };
    ClosedLoop::new(
        &RobotParams::default(),
        &scenario,
        &ControllerParams::with_alpha1(alpha1),
    )
    .unwrap()
}

/// The closed loop the f32 shader is given, in f64: the plant's constants d1..d6 and gc1..gc3
/// and the initial errors e1(0), ė1(0) rounded to f32, as they are uploaded. Zero components of
/// e1(0), ė1(0) stay zero, as they do in every precision: from the trajectory start they are
/// all zero and sgn(e2(0)) = 0, a sign any nonzero offset, however small, would change.
pub fn as_uploaded(cl: &ClosedLoop) -> ClosedLoop {
    let mut s = cl.scenario.clone();
    let (q0, qdot0) = s.initial_state();
    let r0 = s.reference(0.0);
    for j in 0..3 {
        let e1 = r0.qd[j] - q0[j];
        let e1_dot = r0.qd_dot[j] - qdot0[j];
        s.initial_offset.q[j] += e1 - f64::from(e1 as f32);
        s.initial_offset.qdot[j] += e1_dot - f64::from(e1_dot as f32);
    }
    let mut out = ClosedLoop::new(&cl.robot, &s, &cl.controller)
        .unwrap()
        .with_cost(cl.cost)
        .unwrap();
    for x in out.plant.d.iter_mut().chain(&mut out.plant.gc) {
        *x = f64::from(*x as f32);
    }
    out
}

/// The gain sets as uploaded to the f32 shader: each gain rounded to f32.
pub fn gains_as_uploaded(gains: &[Gains]) -> Vec<Gains> {
    let r = |x: f64| f64::from(x as f32);
    gains
        .iter()
        .map(|g| Gains {
            ks: r(g.ks),
            beta1: r(g.beta1),
            alpha2: r(g.alpha2),
            alpha1: g.alpha1.map(r),
        })
        .collect()
}

pub struct Comparison {
    pub worst: f64,
    pub p95: f64,
    pub median: f64,
    pub compared: usize,
    pub diverged: usize,
    /// Runs one side calls diverged and the other failed but finite (MRSE >= 1).
    pub verdict_flips: usize,
}

/// Relative differences where the CPU's MRSE < 1, and the divergence verdicts. A run whose
/// MRSE is >= 1 has failed to track: the arm slips over and whirls, and near the upright
/// position rounding decides which way it falls, so its value is not compared (as the issue
/// asks: "agrees wherever MRSE < 1"). Its verdict may differ only as a failure either way: one
/// side diverged, the other finite with MRSE >= 1; such flips are counted.
pub fn compare(cpu: &[f64], gpu: &[f64], gains: &[Gains], what: &str) -> Comparison {
    let mut rel = Vec::new();
    let mut diverged = 0;
    let mut verdict_flips = 0;
    for ((c, g), k) in cpu.iter().zip(gpu).zip(gains) {
        assert!(!g.is_nan(), "{what} {k:?}: NaN");
        diverged += usize::from(c.is_infinite());
        if *c < 1.0 {
            assert!(g.is_finite(), "{what} {k:?}: cpu {c}, gpu diverged");
            rel.push((((g - c) / c).abs(), *k, *c, *g));
        } else if c.is_infinite() != g.is_infinite() {
            let finite = if c.is_finite() { *c } else { *g };
            assert!(finite >= 1.0, "{what} {k:?}: cpu {c}, gpu {g}");
            verdict_flips += 1;
        }
    }
    rel.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (r, k, c, g) in rel.iter().rev().take(2) {
        eprintln!("  {what}: largest: {k:?} cpu {c} gpu {g} rel {r:.2e}");
    }
    Comparison {
        worst: rel.last().unwrap().0,
        p95: rel[(rel.len() * 95) / 100].0,
        median: rel[rel.len() / 2].0,
        compared: rel.len(),
        diverged,
        verdict_flips,
    }
}

/// The runs whose CPU cost stays within `limit` (relative) when every gain moves up by one
/// ulp, with their CPU and GPU costs; says how many were ill-conditioned.
pub fn well_conditioned(
    cl: &ClosedLoop,
    cpu: Vec<f64>,
    got: Vec<f64>,
    gains: &[Gains],
    limit: f64,
    what: &str,
) -> (Vec<f64>, Vec<f64>, Vec<Gains>) {
    let up = |x: f64| f64::from_bits(x.to_bits() + 1);
    let nudged: Vec<Gains> = gains
        .iter()
        .map(|g| Gains {
            ks: up(g.ks),
            beta1: up(g.beta1),
            alpha2: up(g.alpha2),
            alpha1: g.alpha1.map(up),
        })
        .collect();
    let moved = CpuEvaluator::new(cl.clone(), None)
        .unwrap()
        .evaluate(&nudged)
        .unwrap();
    let keep: Vec<usize> = (0..gains.len())
        .filter(|&i| {
            let (a, b) = (cpu[i], moved[i]);
            a.is_infinite() && b.is_infinite() || ((a - b) / a).abs() <= limit
        })
        .collect();
    eprintln!(
        "{what}: {} of {} runs ill-conditioned (a one-ulp change of the gains moves the cost by more than {limit:e}); their values are not compared",
        gains.len() - keep.len(),
        gains.len()
    );
    (
        keep.iter().map(|&i| cpu[i]).collect(),
        keep.iter().map(|&i| got[i]).collect(),
        keep.iter().map(|&i| gains[i]).collect(),
    )
}

/// Tolerances on the relative difference over the runs with MRSE < 1.
pub struct Tolerance {
    pub worst: f64,
    pub p95: f64,
    pub median: f64,
    /// If set: where the f64 reference run on the f32-rounded inputs ([`as_uploaded`],
    /// [`gains_as_uploaded`]) is itself off by more than `worst / factor` somewhere, the worst
    /// allowed is `factor` times its worst instead: no f32 arithmetic can be closer than its
    /// inputs allow.
    pub input_rounding_factor: Option<f64>,
    /// Most runs per closed loop that one side calls diverged and the other failed but finite.
    pub verdict_flips: usize,
    /// If set: runs whose CPU cost moves by more than this (relative) when every gain moves by
    /// one ulp are ill-conditioned (a bang-bang limit cycle: a sampled high-gain law in its
    /// torque limits), and only their verdicts are compared.
    pub ill_conditioned: Option<f64>,
}

/// Most verdict flips among the paper's failed runs (chaotic whirls) per closed loop.
pub const VERDICT_FLIPS: usize = 3;
/// The same for the real arm, whose unlimited 1 kHz controller makes high gains whirl: a
/// twentieth of the 300 runs.
pub const ARM_VERDICT_FLIPS: usize = 15;

/// The paper's closed loops: both starts, α1 = 1 and 5.
pub fn paper_loops() -> Vec<(String, ClosedLoop)> {
    let mut loops = Vec::new();
    for start in Start::ALL {
        for alpha1 in [1.0, 5.0] {
            let cl = closed_loop(start, alpha1, 10.0);
            loops.push((format!("{start} alpha1={alpha1}"), cl));
        }
    }
    loops
}

/// Every closed loop of `loops` on these gain sets, by `backend` and by the f64 CPU reference,
/// with the accepted tolerance; at least `min_diverged` runs must diverge over all the loops.
pub fn check_gains_with(
    backend: &Backend,
    tol: Tolerance,
    loops: &[(String, ClosedLoop)],
    gains: &[Gains],
    min_diverged: usize,
) {
    let gains = gains.to_vec();
    let mut total_diverged = 0;
    for (name, cl) in loops {
        {
            let cpu = CpuEvaluator::new(cl.clone(), None)
                .unwrap()
                .evaluate(&gains)
                .unwrap();
            let mut g = (backend.make)(cl);
            let got = g.evaluate(&gains).unwrap();
            let what = format!("{} {name}", backend.precision);
            let (cpu, got, gains) = match tol.ill_conditioned {
                None => (cpu, got, gains.clone()),
                Some(limit) => well_conditioned(cl, cpu, got, &gains, limit, &what),
            };
            let c = compare(&cpu, &got, &gains, &what);
            let mut worst_allowed = tol.worst;
            if let Some(factor) = tol.input_rounding_factor {
                // The f32 shader's error in two parts. Input rounding alone: the f64 reference
                // on exactly the numbers the shader is given. f32 arithmetic alone: the shader
                // against the f64 reference on a closed loop whose inputs are f32 numbers.
                let (uploaded, uploaded_gains) = (as_uploaded(cl), gains_as_uploaded(&gains));
                let on_inputs = CpuEvaluator::new(uploaded.clone(), None)
                    .unwrap()
                    .evaluate(&uploaded_gains)
                    .unwrap();
                let ci = compare(
                    &cpu,
                    &on_inputs,
                    &gains,
                    &format!("{what}: f64 on f32 inputs"),
                );
                let arithmetic = (backend.make)(&uploaded).evaluate(&uploaded_gains).unwrap();
                let ca = compare(
                    &on_inputs,
                    &arithmetic,
                    &gains,
                    &format!("{what}: arithmetic"),
                );
                eprintln!(
                    "{what}: input rounding alone (f64 on the f32 shader's inputs): worst {:.3e}, p95 {:.3e}, median {:.3e}; f32 arithmetic alone (f32 inputs): worst {:.3e}, p95 {:.3e}, median {:.3e}",
                    ci.worst, ci.p95, ci.median, ca.worst, ca.p95, ca.median
                );
                worst_allowed = worst_allowed.max(factor * ci.worst);
            }
            eprintln!(
                "{what} on {}: worst {:.3e}, p95 {:.3e}, median {:.3e} over {} runs with MRSE < 1; {} diverged, {} verdict flips among failed runs",
                g.describe(), c.worst, c.p95, c.median, c.compared, c.diverged, c.verdict_flips
            );
            assert!(c.compared >= 50);
            assert!(
                c.verdict_flips <= tol.verdict_flips,
                "{what}: {} verdict flips",
                c.verdict_flips
            );
            assert!(
                c.worst <= worst_allowed,
                "{what}: worst {} > {worst_allowed}",
                c.worst
            );
            assert!(c.p95 <= tol.p95, "{what}: p95 {}", c.p95);
            assert!(c.median <= tol.median, "{what}: median {}", c.median);
            total_diverged += c.diverged;
        }
    }
    assert!(
        total_diverged >= min_diverged,
        "the sample must include diverging runs"
    );
}

/// The real arm with every feature on, from both starts: continuous control with torque
/// limits, anti-windup and a cost that weights effort and chattering; a 1 kHz sampled
/// controller with limits, anti-windup and sensor noise; and the same without limits, where
/// high gains diverge.
pub fn arm_loops() -> Vec<(String, ClosedLoop)> {
    let limited =
        "[controller]\ntorque_limit = [50.0, 40.0, 30.0]\nanti_windup = \"conditional\"\n\
        [cost]\nmrse = 1.0\nrms_tau = 1e-4\ntv_tau = 1e-5\n";
    let noise = "[scenario.noise]\nq = [1e-3, 1e-3, 1e-3]\nqdot = [1e-2, 1e-2, 1e-2]\nseed = 4\n";
    let sampled = format!(
        "[controller]\ntorque_limit = [50.0, 40.0, 30.0]\nanti_windup = \"conditional\"\n\
         sample_period = 0.001\n{noise}"
    );
    let unlimited =
        format!("[controller]\nsample_period = 0.001\n{noise}[cost]\nmrse = 1.0\ntv_tau = 1e-5\n");
    let mut loops = Vec::new();
    for start in Start::ALL {
        for (name, toml) in [
            ("limited", limited),
            ("sampled", sampled.as_str()),
            ("sampled unlimited", unlimited.as_str()),
        ] {
            let text = format!("[scenario]\nstart = \"{}\"\n{toml}", start.name());
            let cl = Config::parse(&text).unwrap().closed_loop().unwrap();
            loops.push((format!("{name} {start}"), cl));
        }
    }
    loops
}

/// PD, SMC and SMC-sat: 300 gain sets uniform in each kind's default box, continuous and at
/// 1 kHz with limits and noise, both starts; the shader against the CPU reference.
pub fn controller_loops(kind: Kind) -> (Vec<(String, ClosedLoop)>, Vec<Gains>) {
    let noise = "[scenario.noise]\nq = [1e-3, 1e-3, 1e-3]\nqdot = [1e-2, 1e-2, 1e-2]\nseed = 4\n";
    let mut loops = Vec::new();
    for start in Start::ALL {
        for (name, extra) in [
            ("continuous", String::new()),
            (
                "sampled",
                format!("torque_limit = [50.0, 40.0, 30.0]\nsample_period = 0.001\n{noise}"),
            ),
        ] {
            let text = format!(
                "[scenario]\nstart = \"{}\"\n[controller]\nkind = \"{kind}\"\n{extra}",
                start.name()
            );
            let cl = Config::parse(&text).unwrap().closed_loop().unwrap();
            loops.push((format!("{kind} {name} {start}"), cl));
        }
    }
    let (lo, hi) = kind.default_box();
    let x = rise_pso::pso::uniform_in_box(&lo, &hi, 300, 31);
    let gains = x
        .chunks_exact(kind.dim())
        .map(|g| kind.gains(g).unwrap())
        .collect();
    (loops, gains)
}

/// The metrics of `backend` against the f64 CPU reference's on every loop of `loops`: every
/// metric of every run that tracks (MRSE < 1) within `median` relative at the median and
/// `worst` at worst; a run the backend calls diverged is +∞ in every metric, and a run the
/// reference calls diverged is one the backend diverges on or fails (MRSE >= 1). No NaN.
pub fn check_metrics_with(
    backend: &Backend,
    loops: &[(String, ClosedLoop)],
    gains: &[Gains],
    median: f64,
    worst: f64,
) {
    for (name, cl) in loops {
        let cpu = CpuEvaluator::new(cl.clone(), None)
            .unwrap()
            .evaluate_metrics(gains)
            .unwrap();
        let got = (backend.make)(cl).evaluate_metrics(gains).unwrap();
        let what = format!("{} {name}", backend.precision);
        for (k, metric) in rise_pso::model::cost::Metrics::NAMES.iter().enumerate() {
            let mut rel = Vec::new();
            for (c, g) in cpu.iter().zip(&got) {
                let (cv, gv) = (c.values()[k], g.values()[k]);
                assert!(!gv.is_nan(), "{what} {metric}: NaN");
                if c.mrse < 1.0 {
                    assert!(g.finite(), "{what}: the reference tracks, this diverged");
                    rel.push(((gv - cv) / cv).abs());
                }
                if !c.finite() && g.finite() {
                    assert!(
                        g.mrse >= 1.0,
                        "{what}: the reference diverged, this {}",
                        g.mrse
                    );
                }
                if !g.finite() {
                    assert!(g.values().iter().all(|v| v.is_infinite()), "{what}");
                }
            }
            rel.sort_by(f64::total_cmp);
            let (m, w) = (rel[rel.len() / 2], rel[rel.len() - 1]);
            eprintln!(
                "{what} {metric}: median {m:.2e}, worst {w:.2e} over {} runs",
                rel.len()
            );
            assert!(rel.len() >= 20, "{what}");
            assert!(m <= median && w <= worst, "{what} {metric}");
        }
    }
}

/// Nominal, listed and sampled plants: masses, lengths, inertias, payload, disturbance and
/// initial offsets all perturbed (nine plants, the worst the fitness).
pub fn uncertain_plants(start: Start, alpha1: f64, horizon: f64) -> Ensemble {
    uncertain_plants_bounded(start, alpha1, horizon, Scenario::default().divergence_bound)
}

pub fn uncertain_plants_bounded(start: Start, alpha1: f64, horizon: f64, bound: f64) -> Ensemble {
    let text = "aggregate = \"worst\"\ninclude_nominal = true\n\
        [[plant]]\nmass = [0.2, -0.2, 0.3]\nlength = [0.1, 0.0, -0.1]\npayload = 1.0\n\
        [sample]\ncount = 7\nseed = 5\nmass = 0.3\nlength = 0.15\ninertia = 0.3\n\
        payload = [0.0, 0.8]\ndisturbance_scale = [0.0, 3.0]\nq0_offset = 0.1\nqdot0_offset = 0.2\n";
    let mut cfg = Config::default();
    cfg.scenario.start = start;
    cfg.scenario.horizon = horizon;
    cfg.scenario.divergence_bound = bound;
    cfg.controller.alpha1 = alpha1;
    cfg.uncertainty = Some(toml::from_str(text).unwrap());
    cfg.ensemble().unwrap()
}
