//! The CPU's f32 path (`--backend cpu --precision f32`, `rise_pso::sim_f32`) against the f64
//! CPU reference, with the accepted conditioning-aware criterion the shader meets (see
//! tests/gpu.rs), on the same 300 random gain sets and closed loops; and its own invariants:
//! the same bits whatever the lane width, thread count, chunking and table windows.

mod common;
#[path = "common/precision.rs"]
mod precision;
use common::random_gains;
use precision::*;

use rise_pso::eval::cpu::CpuEvaluator;
use rise_pso::eval::Precision;
use rise_pso::model::controller::Kind;
use rise_pso::model::scenario::Start;
use rise_pso::sim::ClosedLoop;
use rise_pso::sim_f32::{self, ChunkOut, Setup};
use rise_pso::{Ensemble, Evaluator, Gains};

fn f32_cpu(cl: &ClosedLoop) -> Box<dyn Evaluator> {
    Box::new(
        CpuEvaluator::with_precision(Ensemble::nominal(cl.clone()), None, Precision::F32).unwrap(),
    )
}

fn backend() -> Backend {
    Backend {
        precision: "f32 cpu",
        make: Box::new(f32_cpu),
    }
}

/// The tolerance tests/gpu.rs holds the f32 shader to.
fn accepted(verdict_flips: usize) -> Tolerance {
    Tolerance {
        worst: 5e-3,
        p95: 5e-3,
        median: 2e-4,
        input_rounding_factor: Some(3.0),
        verdict_flips,
        ill_conditioned: None,
    }
}

/// Verdict flips among the paper loops' failed runs: one side diverged, the other finite with
/// MRSE >= 1 (a whirl whose direction rounding decides). Measured here 0, 1, 0 and 4 over the
/// four loops (the shader on lavapipe: at most 3).
const CPU_VERDICT_FLIPS: usize = 5;

#[test]
fn f32_cpu_matches_cpu_reference() {
    let loops = paper_loops();
    check_gains_with(
        &backend(),
        accepted(CPU_VERDICT_FLIPS),
        &loops,
        &random_gains(2024, 300),
        20,
    );
}

#[test]
fn real_arm_f32_cpu_matches_cpu_reference() {
    check_gains_with(
        &backend(),
        accepted(ARM_VERDICT_FLIPS),
        &arm_loops(),
        &random_gains(2024, 300),
        20,
    );
}

#[test]
fn controllers_f32_cpu_match_cpu_reference() {
    for kind in [Kind::Pd, Kind::Position, Kind::Smc, Kind::SmcSat] {
        let (loops, gains) = controller_loops(kind);
        check_gains_with(&backend(), accepted(ARM_VERDICT_FLIPS), &loops, &gains, 0);
    }
}

/// Every metric of every run that tracks (MRSE < 1) to 1e-3 at the median against the f64
/// reference's; a diverged run is +∞ in every metric, never NaN.
#[test]
fn metrics_match_cpu_reference() {
    let gains = random_gains(77, 120);
    let loops: Vec<_> = arm_loops().into_iter().chain(paper_loops()).collect();
    check_metrics_with(&backend(), &loops, &gains, 1e-3, f64::INFINITY);
    for (name, cl) in loops {
        let got = f32_cpu(&cl).evaluate_metrics(&gains).unwrap();
        // The fitness the real-arm kernel gives is the metrics' cost, and for a paper loop the
        // paper kernel's MRSE.
        let fitness = f32_cpu(&cl).evaluate(&gains).unwrap();
        for (f, m) in fitness.iter().zip(&got) {
            assert_eq!(f.is_infinite(), !m.finite(), "{name}");
            if cl.is_paper_loop() {
                assert_eq!(f.to_bits(), m.mrse.to_bits(), "{name}");
            }
        }
    }
}

/// Gain sets far outside the box diverge: +∞ in f32 as in f64, and never NaN; the runs that
/// survive agree in verdict.
#[test]
fn diverging_runs_are_infinite_in_both() {
    let cl = closed_loop(Start::Zero, 1.0, 10.0);
    let mut gains = random_gains(9, 64);
    for g in gains.iter_mut().step_by(2) {
        g.ks *= 1e4;
        g.alpha2 *= 1e3;
    }
    let reference = CpuEvaluator::new(cl.clone(), None)
        .unwrap()
        .evaluate(&gains)
        .unwrap();
    let got = f32_cpu(&cl).evaluate(&gains).unwrap();
    let diverged = reference.iter().filter(|f| f.is_infinite()).count();
    assert!(diverged >= 16, "only {diverged} diverged");
    for (i, (r, g)) in reference.iter().zip(&got).enumerate() {
        assert!(!g.is_nan(), "{i}: NaN");
        assert_eq!(r.is_infinite(), g.is_infinite(), "{i}: f64 {r}, f32 {g}");
    }
}

/// On an ensemble of perturbed plants, gain set by plant: the accepted tolerance plant by
/// plant against the f64 reference, and the aggregate of the f32 costs.
#[test]
fn ensembles_match_cpu_reference_plant_by_plant() {
    let gains = random_gains(3, 200);
    for start in Start::ALL {
        let e = uncertain_plants(start, 1.0, 2.0);
        let m = e.plants();
        let mut f32_ev = CpuEvaluator::with_precision(e.clone(), None, Precision::F32).unwrap();
        let each = f32_ev.evaluate_each(&gains).unwrap();
        let reference = CpuEvaluator::with_ensemble(e.clone(), None)
            .unwrap()
            .evaluate_each(&gains)
            .unwrap();
        assert_eq!(each.len(), gains.len() * m);
        for k in 0..m {
            // Plant k alone, as its own nominal loop: the same bits as in the ensemble.
            let alone = f32_cpu(&e.loops[k]).evaluate(&gains).unwrap();
            let col: Vec<f64> = (0..gains.len()).map(|g| each[g * m + k]).collect();
            for (a, b) in alone.iter().zip(&col) {
                assert_eq!(a.to_bits(), b.to_bits(), "{start} plant {k}");
            }
            let r: Vec<f64> = (0..gains.len()).map(|g| reference[g * m + k]).collect();
            let mut rel: Vec<f64> = r
                .iter()
                .zip(&col)
                .filter(|(r, _)| **r < 1.0)
                .map(|(r, c)| ((c - r) / r).abs())
                .collect();
            rel.sort_by(f64::total_cmp);
            let median = rel[rel.len() / 2];
            assert!(
                rel.len() >= 50 && median <= 2e-4,
                "{start} plant {k}: {median}"
            );
        }
        let fitness = f32_ev.evaluate(&gains).unwrap();
        assert_eq!(fitness, e.aggregate_each(&each));
    }
}

/// The same bits whatever the thread count, the windows the horizon is split into (the state
/// kept between them), and how the batch is chunked; the same bits at every lane width this
/// CPU has (16, 8, 1).
#[test]
fn same_bits_for_threads_windows_chunks_and_lane_widths() {
    let loops: Vec<(String, ClosedLoop)> = paper_loops()
        .into_iter()
        .take(2)
        .chain(arm_loops().into_iter().take(3))
        .map(|(n, cl)| {
            let mut s = cl.scenario.clone();
            s.horizon = 1.5;
            let c = ClosedLoop::new(&cl.robot, &s, &cl.controller)
                .unwrap()
                .with_cost(cl.cost)
                .unwrap();
            (n, c)
        })
        .collect();
    let gains = random_gains(21, 101);
    for (name, cl) in &loops {
        let e = Ensemble::nominal(cl.clone());
        let run = |threads: usize, window: Option<u64>| {
            let mut ev =
                CpuEvaluator::with_precision(e.clone(), Some(threads), Precision::F32).unwrap();
            if let Some(w) = window {
                ev = ev.with_max_table_steps(w);
            }
            (
                ev.evaluate(&gains).unwrap(),
                ev.evaluate_metrics(&gains).unwrap(),
            )
        };
        let (one, one_m) = run(1, None);
        for (threads, window) in [(2, None), (1, Some(333)), (2, Some(700))] {
            let (other, other_m) = run(threads, window);
            for (i, (a, b)) in one.iter().zip(&other).enumerate() {
                assert_eq!(
                    a.to_bits(),
                    b.to_bits(),
                    "{name} {i}: {threads} threads, {window:?}"
                );
            }
            for (a, b) in one_m.iter().zip(&other_m) {
                assert_eq!(
                    a.values().map(f64::to_bits),
                    b.values().map(f64::to_bits),
                    "{name}"
                );
            }
        }
        // Each lane width on its own, the whole batch as one chunk.
        let setup = Setup::new(&e, false);
        let w = setup.window(&e, 0);
        for width in [16, 8, 1] {
            let mut f = vec![0.0; gains.len()];
            let out = ChunkOut {
                fitness: Some(&mut f),
                metrics: None,
                state: &mut [],
            };
            if !sim_f32::run_chunk_lanes(width, &setup, &w, 0, &gains, out) {
                eprintln!("{name}: this CPU has no {width}-lane path; not compared");
                continue;
            }
            for (i, (a, b)) in one.iter().zip(&f).enumerate() {
                assert_eq!(a.to_bits(), b.to_bits(), "{name} {i}: {width} lanes");
            }
        }
    }
}

/// The f64 reference is what `f64_reference` gives an f32 CPU evaluator (so tune and study
/// report, and --verify-best checks, f64 costs), and f64 stays the CPU's default.
#[test]
fn f32_cpu_has_the_f64_reference() {
    let cl = closed_loop(Start::Zero, 1.0, 1.0);
    let ev = f32_cpu(&cl);
    assert_eq!((ev.backend(), ev.precision()), ("cpu", "f32"));
    let gains: Vec<Gains> = random_gains(1, 10);
    let r = rise_pso::eval::cpu::f64_reference_costs(ev.as_ref(), &gains, None)
        .unwrap()
        .expect("an f32 evaluator has an f64 reference");
    let direct = CpuEvaluator::new(cl.clone(), None)
        .unwrap()
        .evaluate(&gains)
        .unwrap();
    assert_eq!(r, direct);
    let f64_ev = CpuEvaluator::new(cl, None).unwrap();
    assert_eq!(f64_ev.precision(), "f64");
    assert!(rise_pso::eval::cpu::f64_reference(&f64_ev, None)
        .unwrap()
        .is_none());
}
