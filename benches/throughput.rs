//! Throughput of both backends against the number of particles, of steps and of plants (an
//! uncertainty set: every gain set on M perturbed arms).
//!
//! `cargo bench --bench throughput` (the GPU groups run when wgpu finds an adapter, e.g.
//! lavapipe). Criterion reports elements/s, one element being a particle-step: one RK4 step
//! of one closed loop, fitness included. The scenario is `rise-pso bench`'s: start on the
//! trajectory, alpha1 = 1, so no gain set of the box diverges.
//!
//! The `kernel` group is the one to compare before and after a change to a kernel or its
//! loop: every backend (CPU f64, CPU f32, GPU f32 and f64 where an adapter has them) on the
//! same batch, one thread for the CPU so that the loop itself is timed. Criterion keeps the
//! last run under `target/criterion/` and reports the change against it:
//! `cargo bench --bench throughput -- kernel` on the old tree, then on the new one.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use rise_pso::drive::throughput::bench_gains;
use rise_pso::eval::cpu::CpuEvaluator;
use rise_pso::eval::gpu::{list_adapters, GpuEvaluator, GpuOptions, Precision};
use rise_pso::model::controller::ControllerParams;
use rise_pso::model::robot::RobotParams;
use rise_pso::model::scenario::{Scenario, Start};
use rise_pso::model::uncertainty::{Aggregate, Perturbation};
use rise_pso::sim::ClosedLoop;
use rise_pso::{Ensemble, Evaluator};

fn closed_loop(steps: u64) -> ClosedLoop {
    let scenario = Scenario {
        start: Start::Trajectory,
        horizon: steps as f64 * 1e-3,
        ..Scenario::default()
    };
    ClosedLoop::new(
        &RobotParams::default(),
        &scenario,
        &ControllerParams::with_alpha1(1.0),
    )
    .unwrap()
}

/// M plants: the nominal arm's masses scaled by 1 + 0.2·k/M and a payload of 0.5·k/M kg.
fn ensemble(steps: u64, plants: usize) -> Ensemble {
    let cl = closed_loop(steps);
    let loops = (0..plants)
        .map(|k| {
            let f = k as f64 / plants as f64;
            let p = Perturbation {
                mass: [0.2 * f; 3],
                payload: 0.5 * f,
                ..Perturbation::default()
            };
            let (r, s) = p.apply(&cl.robot, &cl.scenario, "bench plant").unwrap();
            ClosedLoop::new(&r, &s, &cl.controller).unwrap()
        })
        .collect();
    Ensemble::new(loops, Aggregate::Mean).unwrap()
}

type Make = fn(Ensemble) -> Option<Box<dyn Evaluator>>;

fn backends() -> Vec<(&'static str, Make)> {
    let mut v: Vec<(&'static str, Make)> = vec![
        ("cpu-f64", |e| {
            Some(Box::new(CpuEvaluator::with_ensemble(e, None).ok()?))
        }),
        ("cpu-f32", |e| {
            Some(Box::new(
                CpuEvaluator::with_precision(e, None, Precision::F32).ok()?,
            ))
        }),
    ];
    let adapters = list_adapters();
    if !adapters.is_empty() {
        v.push(("gpu-f32", |e| {
            Some(Box::new(
                GpuEvaluator::with_ensemble(e, GpuOptions::default()).ok()?,
            ))
        }));
    }
    if adapters.iter().any(|a| a.f64) {
        v.push(("gpu-f64", |e| {
            let opts = GpuOptions {
                precision: Precision::F64,
                ..GpuOptions::default()
            };
            Some(Box::new(GpuEvaluator::with_ensemble(e, opts).ok()?))
        }));
    }
    v
}

/// Cases (particles, steps, plants); one element = one RK4 step of one closed loop.
fn run(c: &mut Criterion, group: &str, cases: &[(usize, u64, usize)]) {
    let mut g = c.benchmark_group(group);
    g.sample_size(10);
    for (name, make) in backends() {
        for &(particles, steps, plants) in cases {
            let Some(mut ev) = make(ensemble(steps, plants)) else {
                continue;
            };
            let gains = bench_gains(particles, 1);
            ev.prepare(particles).unwrap();
            g.throughput(Throughput::Elements(
                particles as u64 * plants as u64 * steps,
            ));
            let id = BenchmarkId::new(name, format!("{particles}x{steps}x{plants}"));
            g.bench_function(id, |b| b.iter(|| ev.evaluate(&gains).unwrap()));
        }
    }
    g.finish();
}

fn particles(c: &mut Criterion) {
    let cases: Vec<(usize, u64, usize)> = [100, 1_000, 10_000, 100_000, 1_000_000]
        .iter()
        .map(|&p| (p, 100, 1))
        .collect();
    run(c, "particles", &cases);
}

fn steps(c: &mut Criterion) {
    run(
        c,
        "steps",
        &[(1_000, 100, 1), (1_000, 1_000, 1), (1_000, 10_000, 1)],
    );
}

/// The same number of closed loops spread over more plants.
fn plants(c: &mut Criterion) {
    run(
        c,
        "plants",
        &[
            (16_000, 100, 1),
            (4_000, 100, 4),
            (1_000, 100, 16),
            (250, 100, 64),
        ],
    );
}

/// Every backend on one batch (2,000 gain sets × 2,000 steps); the CPU on one thread.
fn kernel(c: &mut Criterion) {
    let mut g = c.benchmark_group("kernel");
    g.sample_size(10);
    let (particles, steps) = (2_000, 2_000);
    let gains = bench_gains(particles, 1);
    let mut cases: Vec<(&str, Box<dyn Evaluator>)> = vec![
        (
            "cpu-f64-1t",
            Box::new(CpuEvaluator::with_ensemble(ensemble(steps, 1), Some(1)).unwrap()),
        ),
        (
            "cpu-f32-1t",
            Box::new(
                CpuEvaluator::with_precision(ensemble(steps, 1), Some(1), Precision::F32).unwrap(),
            ),
        ),
    ];
    for (name, make) in backends().into_iter().filter(|(n, _)| n.starts_with("gpu")) {
        if let Some(ev) = make(ensemble(steps, 1)) {
            cases.push((name, ev));
        }
    }
    for (name, mut ev) in cases {
        ev.prepare(particles).unwrap();
        g.throughput(Throughput::Elements(particles as u64 * steps));
        g.bench_function(
            BenchmarkId::new(name, format!("{particles}x{steps}")),
            |b| b.iter(|| ev.evaluate(&gains).unwrap()),
        );
    }
    g.finish();
}

criterion_group!(benches, kernel, particles, steps, plants);
criterion_main!(benches);
