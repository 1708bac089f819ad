//! Throughput of both backends against the number of particles and of steps.
//!
//! `cargo bench --bench throughput` (the GPU groups run when wgpu finds an adapter, e.g.
//! lavapipe). Criterion reports elements/s, one element being a particle-step: one RK4 step
//! of one closed loop, fitness included. The scenario is `rise-pso bench`'s: start on the
//! trajectory, alpha1 = 1, so no gain set of the box diverges.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use rise_pso::app::bench_gains;
use rise_pso::eval::cpu::CpuEvaluator;
use rise_pso::eval::gpu::{list_adapters, GpuEvaluator, GpuOptions, Precision};
use rise_pso::model::rise::ControllerParams;
use rise_pso::model::robot::RobotParams;
use rise_pso::model::scenario::{Scenario, Start};
use rise_pso::sim::ClosedLoop;
use rise_pso::Evaluator;

fn closed_loop(steps: u64) -> ClosedLoop {
    let scenario = Scenario {
        start: Start::Trajectory,
        horizon: steps as f64 * 1e-3,
        ..Scenario::default()
    };
    ClosedLoop::new(
        &RobotParams::default(),
        &scenario,
        &ControllerParams { alpha1: 1.0 },
    )
    .unwrap()
}

type Make = fn(ClosedLoop) -> Option<Box<dyn Evaluator>>;

fn backends() -> Vec<(&'static str, Make)> {
    let mut v: Vec<(&'static str, Make)> = vec![("cpu-f64", |cl| {
        Some(Box::new(CpuEvaluator::new(cl, None).ok()?))
    })];
    let adapters = list_adapters();
    if !adapters.is_empty() {
        v.push(("gpu-f32", |cl| {
            Some(Box::new(GpuEvaluator::new(cl, GpuOptions::default()).ok()?))
        }));
    }
    if adapters.iter().any(|a| a.f64) {
        v.push(("gpu-f64", |cl| {
            let opts = GpuOptions {
                precision: Precision::F64,
                ..GpuOptions::default()
            };
            Some(Box::new(GpuEvaluator::new(cl, opts).ok()?))
        }));
    }
    v
}

fn run(c: &mut Criterion, group: &str, cases: &[(usize, u64)]) {
    let mut g = c.benchmark_group(group);
    g.sample_size(10);
    for (name, make) in backends() {
        for &(particles, steps) in cases {
            let Some(mut ev) = make(closed_loop(steps)) else {
                continue;
            };
            let gains = bench_gains(particles, 1);
            ev.prepare(particles).unwrap();
            g.throughput(Throughput::Elements(particles as u64 * steps));
            let id = BenchmarkId::new(name, format!("{particles}x{steps}"));
            g.bench_function(id, |b| b.iter(|| ev.evaluate(&gains).unwrap()));
        }
    }
    g.finish();
}

fn particles(c: &mut Criterion) {
    let cases: Vec<(usize, u64)> = [100, 1_000, 10_000, 100_000, 1_000_000]
        .iter()
        .map(|&p| (p, 100))
        .collect();
    run(c, "particles", &cases);
}

fn steps(c: &mut Criterion) {
    run(c, "steps", &[(1_000, 100), (1_000, 1_000), (1_000, 10_000)]);
}

criterion_group!(benches, particles, steps);
criterion_main!(benches);
