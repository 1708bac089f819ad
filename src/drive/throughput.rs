//! The throughput benchmark of `rise-pso bench` and `benches/throughput.rs`: its gain sets,
//! the timed batches, and the check of a sample against the CPU reference.

use serde::Serialize;

use crate::config::Config;
use crate::error::Result;
use crate::eval::cpu::CpuEvaluator;
use crate::eval::{Ensemble, Evaluator};
use crate::model::controller::AntiWindup;
use crate::model::controller::Gains;
use crate::model::controller::Kind;
use crate::model::noise::Noise;
use crate::pso::{self, PsoSettings};

/// `n` gain sets uniform in the paper's box [0, 30]^3 from a ChaCha8 stream: the same on every
/// machine.
pub fn bench_gains(n: usize, seed: u64) -> Vec<Gains> {
    let box_ = PsoSettings::default();
    pso::uniform_in_box(&box_.lower, &box_.upper, n, seed)
        .chunks_exact(3)
        .map(Gains::from_slice)
        .collect()
}

/// Evaluates every gain set on every plant `repeat` times after an untimed warm-up; returns
/// the fastest time \[s\] and the MRSE of each (gain set, plant), gain set i on plant k at
/// i·plants + k.
pub fn time_batches(
    ev: &mut dyn Evaluator,
    gains: &[Gains],
    repeat: usize,
) -> Result<(f64, Vec<f64>)> {
    // Warm-up: buffers allocated, threads started, caches warm; not timed.
    ev.prepare(gains.len())?;
    ev.evaluate(&gains[..gains.len().min(64)])?;
    let mut best = f64::INFINITY;
    // Every gain set on every plant: particles × plants closed loops.
    let mut mrse = Vec::new();
    for _ in 0..repeat {
        let t0 = std::time::Instant::now();
        mrse = ev.evaluate_each(gains)?;
        best = best.min(t0.elapsed().as_secs_f64());
    }
    Ok((best, mrse))
}

/// How a backend's MRSE compare with the CPU reference's on a sample of the gain sets.
#[derive(Serialize)]
pub struct BenchCheck {
    /// (gain set, plant) pairs sampled.
    pub sampled: usize,
    /// Pairs finite on both sides, whose MRSE were compared.
    pub compared: usize,
    /// Largest |MRSE − reference| / reference over the compared pairs.
    pub max_rel_diff: f64,
    /// Pairs one side calls diverged (+∞) and the other does not.
    pub verdict_mismatches: usize,
}

/// Compares `mrse` (from [`time_batches`] over `ensemble`) with the CPU reference on 64 gain
/// sets spread over `gains`, on every plant.
pub fn check(
    ensemble: Ensemble,
    threads: Option<usize>,
    gains: &[Gains],
    mrse: &[f64],
) -> Result<BenchCheck> {
    let mut reference = CpuEvaluator::with_ensemble(ensemble, threads)?;
    check_against(&mut reference, gains, mrse)
}

/// [`check`] against any reference evaluator (a URDF robot's: the f64 CPU loop of its chain).
pub fn check_against(
    reference: &mut dyn Evaluator,
    gains: &[Gains],
    mrse: &[f64],
) -> Result<BenchCheck> {
    let plants = reference.plants();
    let idx: Vec<usize> = (0..64.min(gains.len()))
        .map(|k| k * gains.len() / 64.min(gains.len()))
        .collect();
    let sample: Vec<Gains> = idx.iter().map(|&i| gains[i]).collect();
    let reference = reference.evaluate_each(&sample)?;
    // Gain set i on plant k: entry i·M + k of the batch, (position of i in idx)·M + k here.
    let idx: Vec<usize> = idx
        .iter()
        .flat_map(|&i| (0..plants).map(move |k| i * plants + k))
        .collect();
    let mut c = BenchCheck {
        sampled: idx.len(),
        compared: 0,
        max_rel_diff: 0.0,
        verdict_mismatches: 0,
    };
    for (&i, r) in idx.iter().zip(&reference) {
        let g = mrse[i];
        if r.is_infinite() != g.is_infinite() {
            c.verdict_mismatches += 1;
        } else if r.is_finite() {
            c.compared += 1;
            c.max_rel_diff = c.max_rel_diff.max(((g - r) / r).abs());
        }
    }
    Ok(c)
}

/// The real-arm variants `bench --real-arm` times against the paper's closed loop `base`:
/// its name and configuration, and whether the metrics are computed (the real-arm kernel
/// with every feature off).
pub fn real_arm_variants(base: &Config) -> Vec<(&'static str, Config, bool)> {
    let with = |f: &dyn Fn(&mut Config)| {
        let mut c = base.clone();
        f(&mut c);
        c
    };
    let limit = |c: &mut Config| c.controller.torque_limit = Some([50.0; 3]);
    let sampled = |c: &mut Config| c.controller.sample_period = Some(c.scenario.dt);
    let noise = |c: &mut Config| {
        c.scenario.noise = Some(Noise {
            q: [1e-3; 3],
            qdot: [1e-2; 3],
            seed: 1,
            stream: 0,
        })
    };
    vec![
        ("paper", base.clone(), false),
        ("metrics", base.clone(), true),
        ("torque limit", with(&limit), false),
        (
            "limit + anti-windup",
            with(&|c| {
                limit(c);
                c.controller.anti_windup = AntiWindup::Conditional;
            }),
            false,
        ),
        ("sampled (Ts = dt)", with(&sampled), false),
        (
            "sampled + noise",
            with(&|c| {
                sampled(c);
                noise(c);
            }),
            false,
        ),
        ("pd", with(&|c| c.controller.kind = Kind::Pd), false),
        (
            "position",
            with(&|c| c.controller.kind = Kind::Position),
            false,
        ),
        ("smc", with(&|c| c.controller.kind = Kind::Smc), false),
        (
            "smc-sat",
            with(&|c| c.controller.kind = Kind::SmcSat),
            false,
        ),
        (
            "all, tv_tau in the cost",
            with(&|c| {
                limit(c);
                c.controller.anti_windup = AntiWindup::Conditional;
                sampled(c);
                noise(c);
                c.cost.tv_tau = 1e-4;
            }),
            false,
        ),
    ]
}

/// [`time_batches`] of the fitness, or (`metrics`) of the metrics.
pub fn time_variant(
    ev: &mut dyn Evaluator,
    gains: &[Gains],
    metrics: bool,
) -> Result<(f64, usize)> {
    if !metrics {
        let (t, f) = time_batches(ev, gains, 1)?;
        return Ok((t, f.iter().filter(|m| m.is_infinite()).count()));
    }
    ev.prepare(gains.len())?;
    ev.evaluate_metrics(&gains[..gains.len().min(64)])?;
    let t0 = std::time::Instant::now();
    let m = ev.evaluate_metrics(gains)?;
    Ok((
        t0.elapsed().as_secs_f64(),
        m.iter().filter(|m| !m.finite()).count(),
    ))
}

/// `n` gain sets of `kind` for the benchmark, from the same stream as [`bench_gains`]: RISE's
/// are `bench_gains`; the others' are uniform in a box where none diverges (so that every
/// particle-step is work): PD (and the position servo) Kp ∈ [50, 300], Kd ∈ [10, 60]; SMC λ ∈ [1, 10], k ∈ [10, 40],
/// η ∈ [1, 20]; SMC-sat the same and φ ∈ [0.01, 0.5].
pub fn bench_gains_of(kind: Kind, n: usize, seed: u64) -> Vec<Gains> {
    let (lower, upper): (Vec<f64>, Vec<f64>) = match kind {
        Kind::Rise => return bench_gains(n, seed),
        Kind::Pd | Kind::Position => (vec![50.0, 10.0], vec![300.0, 60.0]),
        Kind::Smc => (vec![1.0, 10.0, 1.0], vec![10.0, 40.0, 20.0]),
        Kind::SmcSat => (vec![1.0, 10.0, 1.0, 0.01], vec![10.0, 40.0, 20.0, 0.5]),
    };
    pso::uniform_in_box(&lower, &upper, n, seed)
        .chunks_exact(kind.dim())
        .map(Gains::from_slice)
        .collect()
}
