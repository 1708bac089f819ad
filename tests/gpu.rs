//! The WGSL shader against the CPU reference, on whatever adapter wgpu finds (in CI: Mesa's
//! lavapipe). With RISE_PSO_REQUIRE_GPU set, no adapter is a failure; without it, these tests
//! say loudly that they skipped.

mod common;
#[path = "common/precision.rs"]
mod precision;
use common::random_gains;
use precision::*;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rise_pso::config::Config;
use rise_pso::eval::cpu::CpuEvaluator;
use rise_pso::eval::gpu::{list_adapters, GpuContext, GpuEvaluator, GpuOptions, Precision};
use rise_pso::model::controller::ControllerParams;
use rise_pso::model::controller::Kind;
use rise_pso::model::robot::RobotParams;
use rise_pso::model::scenario::{Scenario, Start};
use rise_pso::sim::ClosedLoop;
use rise_pso::{Ensemble, Evaluator, Gains};

/// None (after saying so) when there is no adapter and none is required.
fn gpu_available(precision: Precision) -> bool {
    let all = list_adapters();
    let ok = all.iter().any(|a| precision == Precision::F32 || a.f64);
    if !ok {
        let msg = format!(
            "no GPU adapter with {} found (adapters: {:?})",
            precision.name(),
            all.iter().map(|a| &a.name).collect::<Vec<_>>()
        );
        if std::env::var_os("RISE_PSO_REQUIRE_GPU").is_some() {
            panic!("RISE_PSO_REQUIRE_GPU is set but {msg}");
        }
        eprintln!("\n!!!!! SKIPPED GPU TEST: {msg} !!!!!\n");
    }
    ok
}

fn gpu(cl: &ClosedLoop, precision: Precision) -> GpuEvaluator {
    GpuEvaluator::new(
        cl.clone(),
        GpuOptions {
            precision,
            ..GpuOptions::default()
        },
    )
    .unwrap()
}

/// The shader in `precision` as a backend under test.
fn shader(precision: Precision) -> Backend {
    Backend {
        precision: precision.name(),
        make: Box::new(move |cl| Box::new(gpu(cl, precision))),
    }
}

/// [`check_gains_with`] on the shader in `precision`, unless no adapter has it.
fn check_gains_on(
    precision: Precision,
    tol: Tolerance,
    loops: &[(String, ClosedLoop)],
    gains: &[Gains],
    min_diverged: usize,
) {
    if !gpu_available(precision) {
        return;
    }
    check_gains_with(&shader(precision), tol, loops, gains, min_diverged);
}

fn check_precision(precision: Precision, tol: Tolerance) {
    check_precision_on(precision, tol, &paper_loops());
}

/// Every closed loop of `loops` on 300 random gain sets, diverging ones included: the
/// shader's fitness against the CPU reference's.
fn check_precision_on(precision: Precision, tol: Tolerance, loops: &[(String, ClosedLoop)]) {
    check_gains_on(precision, tol, loops, &random_gains(2024, 300), 20);
}

#[test]
fn f32_shader_matches_cpu_reference() {
    // Measured on lavapipe: median <= 8e-6 in all four scenarios; worst 1.3e-3 from the zero
    // start, 1.6e-2 / 8.3e-3 from the trajectory start (alpha1 = 1 / 5), where the f64
    // reference run on the shader's f32-rounded inputs is itself off by 1.2e-2 / 8.2e-3 (see
    // docs/accuracy.md, "Conditioning: why the tail is about 1e-2").
    check_precision(
        Precision::F32,
        Tolerance {
            worst: 5e-3,
            p95: 5e-3,
            median: 2e-4,
            input_rounding_factor: Some(3.0),
            verdict_flips: VERDICT_FLIPS,
            ill_conditioned: None,
        },
    );
}

#[test]
fn f64_shader_matches_cpu_reference() {
    check_precision(
        Precision::F64,
        Tolerance {
            worst: 1e-7,
            p95: 1e-9,
            median: 1e-12,
            input_rounding_factor: None,
            verdict_flips: VERDICT_FLIPS,
            ill_conditioned: None,
        },
    );
}

#[test]
fn real_arm_f64_shader_matches_cpu_reference() {
    check_precision_on(
        Precision::F64,
        Tolerance {
            worst: 1e-7,
            p95: 1e-9,
            median: 1e-12,
            input_rounding_factor: None,
            verdict_flips: ARM_VERDICT_FLIPS,
            ill_conditioned: None,
        },
        &arm_loops(),
    );
}

#[test]
fn real_arm_f32_shader_matches_cpu_reference() {
    check_precision_on(
        Precision::F32,
        Tolerance {
            worst: 5e-3,
            p95: 5e-3,
            median: 2e-4,
            input_rounding_factor: Some(3.0),
            verdict_flips: ARM_VERDICT_FLIPS,
            ill_conditioned: None,
        },
        &arm_loops(),
    );
}

#[test]
fn controllers_f64_shader_matches_cpu_reference() {
    for kind in [Kind::Pd, Kind::Position, Kind::Smc, Kind::SmcSat] {
        let (loops, gains) = controller_loops(kind);
        let tol = Tolerance {
            worst: 1e-7,
            p95: 1e-9,
            median: 1e-12,
            input_rounding_factor: None,
            verdict_flips: ARM_VERDICT_FLIPS,
            ill_conditioned: Some(1e-9),
        };
        check_gains_on(Precision::F64, tol, &loops, &gains, 0);
    }
}

#[test]
fn controllers_f32_shader_matches_cpu_reference() {
    for kind in [Kind::Pd, Kind::Position, Kind::Smc, Kind::SmcSat] {
        let (loops, gains) = controller_loops(kind);
        let tol = Tolerance {
            worst: 5e-3,
            p95: 5e-3,
            median: 2e-4,
            input_rounding_factor: Some(3.0),
            verdict_flips: ARM_VERDICT_FLIPS,
            ill_conditioned: None,
        };
        check_gains_on(Precision::F32, tol, &loops, &gains, 0);
    }
}

/// The metrics, computed on the device, against the CPU's: every metric of every run that
/// tracks (MRSE < 1), f64 to 1e-9 relative at the median and 1e-6 at worst; f32 to 1e-3 at the
/// median. Diverged runs are +∞ in every metric on both.
#[test]
fn real_arm_metrics_match_cpu() {
    for precision in [Precision::F64, Precision::F32] {
        if !gpu_available(precision) {
            return;
        }
        let loops: Vec<_> = arm_loops().into_iter().chain(paper_loops()).collect();
        let (median, worst) = match precision {
            Precision::F64 => (1e-9, 1e-6),
            Precision::F32 => (1e-3, f64::INFINITY),
        };
        check_metrics_with(
            &shader(precision),
            &loops,
            &random_gains(77, 120),
            median,
            worst,
        );
    }
}

/// The real-arm kernel with every feature off computes the paper kernel's MRSE: its metrics'
/// MRSE against the paper kernel's fitness, both lane files, both precisions.
#[test]
fn real_arm_kernel_with_features_off_equals_the_paper_kernel() {
    for precision in [Precision::F32, Precision::F64] {
        if !gpu_available(precision) {
            return;
        }
        let gains = random_gains(5, 200);
        for (name, cl) in paper_loops() {
            for loops in [1, 4] {
                let mut g = GpuEvaluator::new(
                    cl.clone(),
                    GpuOptions {
                        precision,
                        loops_per_invocation: Some(loops),
                        ..GpuOptions::default()
                    },
                )
                .unwrap();
                let paper = g.evaluate(&gains).unwrap();
                let arm = g.evaluate_metrics(&gains).unwrap();
                let same = paper
                    .iter()
                    .zip(&arm)
                    .filter(|(p, a)| p.to_bits() == a.mrse.to_bits())
                    .count();
                let worst = paper
                    .iter()
                    .zip(&arm)
                    .filter(|(p, _)| p.is_finite() && **p < 1.0)
                    .map(|(p, a)| ((a.mrse - p) / p).abs())
                    .fold(0.0, f64::max);
                eprintln!(
                    "{} {name}, {loops} loops: {same} of {} bit-equal, worst {worst:.2e} where MRSE < 1",
                    precision.name(),
                    gains.len()
                );
                assert_eq!(same, gains.len(), "{} {name}", precision.name());
            }
        }
    }
}

/// The f64 path's own sin/cos (lavapipe's built-ins return NaN for f64) to near f64 accuracy,
/// over the range the arm's angles reach and beyond.
#[test]
fn f64_sin_cos_is_accurate() {
    if !gpu_available(Precision::F64) {
        return;
    }
    let g = gpu(&closed_loop(Start::Zero, 5.0, 0.01), Precision::F64);
    let mut xs: Vec<f64> = (0..4001).map(|i| -200.0 + 0.1 * i as f64 + 1e-3).collect();
    xs.extend([
        0.0,
        -0.0,
        1e-300,
        std::f64::consts::FRAC_PI_4,
        1e5 + 0.3,
        -1e6 + 0.7,
    ]);
    let sc = g.sin_cos(&xs).unwrap();
    let mut worst: f64 = 0.0;
    for (x, (s, c)) in xs.iter().zip(sc) {
        let (es, ec) = x.sin_cos();
        // Absolute error against std, scaled by the argument's ulp (reduction error grows with |x|).
        let tol = 4.0 * f64::EPSILON * (1.0 + x.abs() * 1e-3);
        let err = (s - es).abs().max((c - ec).abs());
        assert!(err <= tol, "sin_cos({x}) = ({s}, {c}), want ({es}, {ec})");
        worst = worst.max(err);
    }
    eprintln!("f64 sin_cos worst absolute error {worst:.2e}");
}

/// The f32 path's own sin/cos: relative accuracy for the small half-angle deviations the
/// shader feeds it (WGSL promises built-ins only an absolute 2^-11 on [−π, π]), and absolute
/// accuracy over the range a failing arm's angles reach.
#[test]
fn f32_sin_cos_is_accurate() {
    if !gpu_available(Precision::F32) {
        return;
    }
    let g = gpu(&closed_loop(Start::Zero, 5.0, 0.01), Precision::F32);
    let f32s = |v: &[f64]| v.iter().map(|&x| f64::from(x as f32)).collect::<Vec<_>>();
    // Small arguments, both signs: 1e-9 .. 0.78 rad.
    let small: Vec<f64> = (0..400)
        .map(|i| 10f64.powf(-9.0 + 9.0 * i as f64 / 400.0) * 0.78)
        .flat_map(|x| [x, -x])
        .collect();
    let small = f32s(&small);
    let mut worst_rel: f64 = 0.0;
    for (x, (s, c)) in small.iter().zip(g.sin_cos(&small).unwrap()) {
        let rel = ((s - x.sin()) / x.sin()).abs();
        assert!(
            rel <= 4.0 * f64::from(f32::EPSILON),
            "sin({x}) = {s}: rel {rel}"
        );
        assert!(
            (c - x.cos()).abs() <= 2.0 * f64::from(f32::EPSILON),
            "cos({x}) = {c}"
        );
        worst_rel = worst_rel.max(rel);
    }
    let wide = f32s(
        &(0..4001)
            .map(|i| -200.0 + 0.1 * i as f64 + 1e-3)
            .collect::<Vec<_>>(),
    );
    let mut worst_abs: f64 = 0.0;
    for (x, (s, c)) in wide.iter().zip(g.sin_cos(&wide).unwrap()) {
        let err = (s - x.sin()).abs().max((c - x.cos()).abs());
        // The reduction's error grows with |x| (k·π/2 with π/2 in three f32 parts).
        let tol = 4.0 * f64::from(f32::EPSILON) * (1.0 + x.abs() * 1e-2);
        assert!(err <= tol, "sin_cos({x}) = ({s}, {c}): error {err}");
        worst_abs = worst_abs.max(err);
    }
    eprintln!("f32 sin_cos: small arguments worst relative {worst_rel:.2e}; [-200, 200] worst absolute {worst_abs:.2e}");
}

/// A batch split into several chunks, and a horizon split into several dispatches (with a
/// reference table refilled between them), give the same fitness as one chunk and one dispatch.
#[test]
fn chunks_and_split_horizons_agree() {
    if !gpu_available(Precision::F32) {
        return;
    }
    let cl = closed_loop(Start::Trajectory, 5.0, 20.0);
    let gains = random_gains(7, 700);
    let whole = gpu(&cl, Precision::F32).evaluate(&gains).unwrap();
    let mut split = GpuEvaluator::new(
        cl.clone(),
        GpuOptions {
            max_chunk: Some(256),
            work_per_dispatch: 256 * 1500,
            ..GpuOptions::default()
        },
    )
    .unwrap();
    assert_eq!(split.chunk_capacity(), 256);
    let parts = split.evaluate(&gains).unwrap();
    assert_eq!(whole.len(), 700);
    for (a, b) in whole.iter().zip(&parts) {
        assert_eq!(a.to_bits(), b.to_bits(), "{a} vs {b}");
    }
    // And the evaluator is reusable: a smaller batch after a larger one.
    let again = split.evaluate(&gains[..10]).unwrap();
    assert_eq!(&again[..], &parts[..10]);
    // The 20 s horizon exceeds the 16384-step table: this is the refilled-table path.
    let cpu = CpuEvaluator::new(cl, None)
        .unwrap()
        .evaluate(&gains)
        .unwrap();
    let c = compare(&cpu, &parts, &gains, "f32 20 s");
    eprintln!(
        "f32 20 s: worst {:.3e}, p95 {:.3e}, median {:.3e}",
        c.worst, c.p95, c.median
    );
    assert!(
        c.worst <= 3e-2 && c.p95 <= 5e-3 && c.median <= 2e-4,
        "worst {} p95 {} median {}",
        c.worst,
        c.p95,
        c.median
    );
}

/// The real-arm kernel over chunks, dispatches and table refills: the same bits as in one
/// piece, fitness and metrics, for every feature (sampled with noise, limits, anti-windup, the
/// cost) and every controller, f32 and f64, one and four loops per invocation.
#[test]
fn real_arm_chunks_and_split_horizons_agree() {
    for precision in [Precision::F32, Precision::F64] {
        if !gpu_available(precision) {
            return;
        }
        for kind in Kind::ALL {
            let text = format!(
                "[scenario]\nhorizon = 3.0\n[controller]\nkind = \"{kind}\"\n\
                 torque_limit = [50.0, 40.0, 30.0]\nanti_windup = \"conditional\"\n\
                 sample_period = 0.002\n[cost]\ntv_tau = 1e-5\n[scenario.noise]\n\
                 q = [1e-3, 1e-3, 1e-3]\nqdot = [1e-2, 1e-2, 1e-2]\nseed = 3\n"
            );
            let cl = Config::parse(&text).unwrap().closed_loop().unwrap();
            let (lo, hi) = kind.default_box();
            let gains: Vec<Gains> = rise_pso::pso::uniform_in_box(&lo, &hi, 300, 5)
                .chunks_exact(kind.dim())
                .map(|g| kind.gains(g).unwrap())
                .collect();
            for loops in [1, 4] {
                let opts = GpuOptions {
                    precision,
                    loops_per_invocation: Some(loops),
                    ..GpuOptions::default()
                };
                let mut whole = GpuEvaluator::new(cl.clone(), opts.clone()).unwrap();
                let mut split = GpuEvaluator::new(
                    cl.clone(),
                    GpuOptions {
                        max_chunk: Some(77),
                        work_per_dispatch: 77 * 333,
                        max_table_steps: Some(500),
                        ..opts
                    },
                )
                .unwrap();
                let what = format!("{} {kind} {loops} loops", precision.name());
                let (a, b) = (
                    whole.evaluate(&gains).unwrap(),
                    split.evaluate(&gains).unwrap(),
                );
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&a), bits(&b), "{what}: fitness");
                let (ma, mb) = (
                    whole.evaluate_metrics(&gains).unwrap(),
                    split.evaluate_metrics(&gains).unwrap(),
                );
                for (x, y) in ma.iter().zip(&mb) {
                    assert_eq!(bits(&x.values()), bits(&y.values()), "{what}: metrics");
                }
                assert!(a.iter().any(|c| c.is_finite()), "{what}");
            }
        }
    }
}

/// Five million gain sets in one call (a short horizon keeps it quick on a software adapter).
#[test]
fn five_million_gain_sets() {
    if !gpu_available(Precision::F32) {
        return;
    }
    let scenario = Scenario {
        horizon: 0.002,
        ..Scenario::default()
    };
    let cl = ClosedLoop::new(
        &RobotParams::default(),
        &scenario,
        &ControllerParams::default(),
    )
    .unwrap();
    let n = 5_000_000;
    let gains: Vec<Gains> = (0..n)
        .map(|i| Gains::new((i % 31) as f64, (i % 17) as f64, (i % 29) as f64))
        .collect();
    let mut g = gpu(&cl, Precision::F32);
    let got = g.evaluate(&gains).unwrap();
    assert_eq!(got.len(), n);
    let cpu = CpuEvaluator::new(cl, None).unwrap();
    let mut cpu = cpu;
    for i in [0, 1, 4_999_999, 2_345_678, 1_048_575, 1_048_576] {
        let want = cpu.evaluate(&gains[i..=i]).unwrap()[0];
        assert!(
            ((got[i] - want) / want).abs() < 1e-4,
            "{i}: {} vs {want}",
            got[i]
        );
    }
    eprintln!("5e6 gain sets in chunks of {}", g.chunk_capacity());
}

#[test]
fn cli_gpu_backend_agrees_on_the_shared_reference() {
    if !gpu_available(Precision::F64) {
        return;
    }
    let (_, cases) = common::evaluate_reference(
        "mrse_reference.json",
        &["--backend", "gpu", "--precision", "f64"],
    );
    for c in &cases {
        for (g, w) in c.got.iter().zip(&c.want) {
            match w {
                None => assert_eq!(*g, f64::INFINITY),
                Some(w) => assert!(
                    ((g - w) / w).abs() <= 1e-7,
                    "{} {}: {g} vs {w}",
                    c.start,
                    c.alpha1
                ),
            }
        }
    }
}

/// `tune` on an f32 backend also gives the tuned gains' cost on the f64 CPU reference: the
/// same number `evaluate --backend cpu` prints for those gains, within 1e-2 of the f32 cost;
/// on f64 backends there is no such field.
#[test]
fn tune_in_f32_reports_the_f64_cost_of_its_gains() {
    if !gpu_available(Precision::F32) {
        return;
    }
    let tune = |extra: &[&str]| {
        let mut args = vec!["tune", "--iterations", "5", "--format", "json"];
        args.extend_from_slice(extra);
        common::run_json(&args)
    };
    let r = tune(&["--backend", "gpu"]);
    assert_eq!(r["precision"], "f32");
    let f32_cost = r["best_cost"].as_f64().unwrap();
    let f64_cost = r["best_cost_f64"].as_f64().unwrap();
    let g = &r["gains"];
    let gains = format!("{},{},{}", g["ks"], g["beta1"], g["alpha2"]);
    let o = common::run(&["evaluate", "--backend", "cpu", "--gains", &gains]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let evaluated = common::mrse_column(&common::stdout(&o));
    assert_eq!(evaluated, [f64_cost]);
    assert!(
        ((f32_cost - f64_cost) / f64_cost).abs() <= 1e-2,
        "{f32_cost} {f64_cost}"
    );
    assert!(tune(&["--backend", "cpu"]).get("best_cost_f64").is_none());
    // With --verify-best every new best was re-evaluated on the reference: the best cost is
    // the reference's, and the history stays monotone.
    let v = tune(&["--backend", "gpu", "--verify-best"]);
    assert_eq!(v["best_cost"], v["best_cost_f64"]);
    let h = common::f64_array(&v["history"]);
    assert!(h.windows(2).all(|w| w[1] <= w[0]), "{h:?}");
    // On an f64 backend it changes nothing.
    let (plain, checked) = (
        tune(&["--backend", "cpu"]),
        tune(&["--backend", "cpu", "--verify-best"]),
    );
    assert_eq!(plain["history"], checked["history"]);
    assert_eq!(plain["gains"], checked["gains"]);
}

/// The paper's table on the GPU in f64 equals the CPU's: same PSO path, costs to 1e-7.
#[test]
fn paper_table_on_gpu_f64_equals_cpu() {
    if !gpu_available(Precision::F64) {
        return;
    }
    let json = |extra: &[&str]| {
        let mut args = vec!["paper", "--seed", "7", "--format", "json"];
        args.extend_from_slice(extra);
        common::run_json(&args)
    };
    let cpu = json(&["--backend", "cpu"]);
    let gpu = json(&["--backend", "gpu", "--precision", "f64"]);
    assert_eq!(gpu["backend"], "gpu");
    let close = |a: &serde_json::Value, b: &serde_json::Value, what: &str| {
        let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
        assert!(
            (a - b).abs() <= 1e-7 * a.abs().max(1e-300),
            "{what}: cpu {a} gpu {b}"
        );
    };
    for (c, g) in cpu["rows"]
        .as_array()
        .unwrap()
        .iter()
        .zip(gpu["rows"].as_array().unwrap())
    {
        for k in ["ks", "beta1", "alpha2", "best_cost", "paper_gains_cost"] {
            close(&c[k], &g[k], k);
        }
        for (hc, hg) in c["history"]
            .as_array()
            .unwrap()
            .iter()
            .zip(g["history"].as_array().unwrap())
        {
            close(hc, hg, "history");
        }
    }
}

#[test]
fn gpu_cli_errors_are_one_line() {
    if !gpu_available(Precision::F32) {
        return;
    }
    for args in [
        &[
            "evaluate",
            "--backend",
            "gpu",
            "--adapter",
            "no-such-adapter-xyz",
            "--gains",
            "1,1,1",
        ][..],
        &[
            "evaluate",
            "--backend",
            "gpu",
            "--workgroup-size",
            "0",
            "--gains",
            "1,1,1",
        ][..],
        &[
            "evaluate",
            "--backend",
            "gpu",
            "--workgroup-size",
            "100000",
            "--gains",
            "1,1,1",
        ][..],
    ] {
        let o = common::run(args);
        let err = common::stderr(&o);
        assert!(!o.status.success(), "{args:?}");
        assert!(!err.contains("panicked"), "{err}");
        let ours: Vec<&str> = err
            .lines()
            .filter(|l| l.starts_with("rise-pso: "))
            .collect();
        assert_eq!(ours.len(), 1, "{args:?}: {err}");
    }
}

/// On the GPU too a study's runs are those of separate tunes: a gain set's fitness does not
/// depend on what else is in the batch.
#[test]
fn gpu_study_equals_separate_tunes() {
    if !gpu_available(Precision::F32) {
        return;
    }
    let small = [
        "--backend",
        "gpu",
        "--particles",
        "8",
        "--iterations",
        "5",
        "--horizon",
        "0.5",
        "--start",
        "trajectory",
    ];
    // Also with --verify-best, whose re-evaluations are batched over the study's swarms.
    for verify in [None, Some("--verify-best")] {
        let mut args = vec!["study", "--runs", "4", "--seed", "3", "--format", "json"];
        args.extend_from_slice(&small);
        args.extend(verify);
        let o = common::run(&args);
        assert!(o.status.success(), "{}", common::stderr(&o));
        let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        for (i, r) in s["results"].as_array().unwrap().iter().enumerate() {
            let seed = (3 + i).to_string();
            let mut t = vec!["tune", "--seed", &seed, "--format", "json"];
            t.extend_from_slice(&small);
            t.extend(verify);
            let o = common::run(&t);
            assert!(o.status.success(), "{}", common::stderr(&o));
            let tune: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
            assert_eq!(r["history"], tune["history"], "run {i} {verify:?}");
            assert_eq!(r["best"][1], tune["gains"]["beta1"], "run {i} {verify:?}");
            // Both give the best gains' cost on the f64 reference, the same number.
            assert!(r["best_cost_f64"].is_f64(), "run {i}");
            assert_eq!(
                r["best_cost_f64"], tune["best_cost_f64"],
                "run {i} {verify:?}"
            );
            if verify.is_some() {
                assert_eq!(r["best_cost_f64"], r["best_cost"], "run {i}");
            }
        }
    }
}

/// alpha1 tuned per gain set (the gains vec4's fourth lane) agrees with the CPU.
#[test]
fn per_gain_alpha1_matches_cpu() {
    if !gpu_available(Precision::F64) {
        return;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let gains: Vec<Gains> = random_gains(78, 200)
        .into_iter()
        .map(|g| g.with_alpha1(rng.random_range(0.5..10.0)))
        .collect();
    let cl = closed_loop(Start::Trajectory, 5.0, 10.0);
    let cpu = CpuEvaluator::new(cl.clone(), None)
        .unwrap()
        .evaluate(&gains)
        .unwrap();
    for (precision, worst, median) in [(Precision::F64, 1e-7, 1e-9), (Precision::F32, 3e-2, 2e-4)] {
        let got = gpu(&cl, precision).evaluate(&gains).unwrap();
        let c = compare(
            &cpu,
            &got,
            &gains,
            &format!("per-gain alpha1 {}", precision.name()),
        );
        eprintln!(
            "per-gain alpha1 {}: worst {:.3e}, median {:.3e} over {}",
            precision.name(),
            c.worst,
            c.median,
            c.compared
        );
        assert!(c.compared >= 50 && c.worst <= worst && c.median <= median);
    }
}

fn gpu_on(e: &Ensemble, opts: GpuOptions) -> GpuEvaluator {
    GpuEvaluator::with_ensemble(e.clone(), opts).unwrap()
}

/// P gain sets × M plants on the GPU against the CPU reference run plant by plant, one
/// ClosedLoop at a time; and the aggregate against one computed here from those costs.
#[test]
fn robust_evaluation_matches_cpu_plant_by_plant() {
    for (precision, tol) in [(Precision::F32, 3e-2), (Precision::F64, 1e-7)] {
        if !gpu_available(precision) {
            continue;
        }
        let gains = random_gains(99, 48);
        for start in Start::ALL {
            let e = uncertain_plants(start, 5.0, 10.0);
            let m = e.plants();
            assert_eq!(m, 9);
            let mut ev = gpu_on(
                &e,
                GpuOptions {
                    precision,
                    ..GpuOptions::default()
                },
            );
            let each = ev.evaluate_each(&gains).unwrap();
            assert_eq!(each.len(), gains.len() * m);
            let mut rel = Vec::new();
            let mut diverged = 0;
            for (k, cl) in e.loops.iter().enumerate() {
                let cpu = CpuEvaluator::new(cl.clone(), None)
                    .unwrap()
                    .evaluate(&gains)
                    .unwrap();
                let gpu_k: Vec<f64> = (0..gains.len()).map(|g| each[g * m + k]).collect();
                let c = compare(
                    &cpu,
                    &gpu_k,
                    &gains,
                    &format!("{precision:?} {start} plant {k}"),
                );
                rel.push((c.worst, c.median));
                diverged += c.diverged;
            }
            let worst = rel.iter().map(|r| r.0).fold(0.0, f64::max);
            let median = rel.iter().map(|r| r.1).fold(0.0, f64::max);
            eprintln!(
                "{precision:?} {start}: per-plant worst {worst:.3e}, largest median {median:.3e}, {diverged} diverged"
            );
            assert!(diverged > 0, "no diverging run among the gain sets");
            assert!(worst <= tol, "{precision:?} {start}: worst {worst}");
            if precision == Precision::F32 {
                assert!(median <= 2e-4, "{start}: median {median}");
            }
            // The aggregates, computed here from the per-plant costs.
            let fitness = ev.evaluate(&gains).unwrap();
            for (g, f) in fitness.iter().enumerate() {
                let costs = &each[g * m..(g + 1) * m];
                let want = if costs.iter().any(|c| c.is_infinite()) {
                    f64::INFINITY
                } else {
                    costs.iter().copied().fold(0.0, f64::max)
                };
                assert_eq!(f.to_bits(), want.to_bits(), "gain set {g}");
            }
        }
    }
}

/// Chunks of gain sets × plants, split horizons and refilled per-plant tables give the
/// same bits as one chunk and one table.
#[test]
fn robust_chunks_and_table_refills_agree() {
    if !gpu_available(Precision::F32) {
        return;
    }
    let e = uncertain_plants(Start::Trajectory, 1.0, 3.0);
    let gains = random_gains(3, 100);
    let whole = gpu_on(&e, GpuOptions::default())
        .evaluate_each(&gains)
        .unwrap();
    let mut split = gpu_on(
        &e,
        GpuOptions {
            max_chunk: Some(37),
            max_table_steps: Some(700),
            work_per_dispatch: 37 * 9 * 450,
            ..GpuOptions::default()
        },
    );
    assert_eq!(split.chunk_capacity(), 37);
    assert_eq!(split.table_steps(), 700);
    let parts = split.evaluate_each(&gains).unwrap();
    assert_eq!(whole.len(), parts.len());
    for (a, b) in whole.iter().zip(&parts) {
        assert_eq!(a.to_bits(), b.to_bits(), "{a} vs {b}");
    }
}

/// The four-loops-per-invocation kernel gives the bits of the one-loop kernel: diverging gain
/// sets, chunks that end inside a workgroup (spread over fewer invocations), several plants,
/// several dispatches per horizon with a table refill; f32 and (where there is f64) f64.
#[test]
fn four_loops_per_invocation_give_the_same_bits() {
    for precision in [Precision::F32, Precision::F64] {
        if !gpu_available(precision) {
            continue;
        }
        // A low divergence bound, so that runs leave it within the short horizon (at different
        // steps, some in the middle of a dispatch).
        let e = uncertain_plants_bounded(Start::Zero, 5.0, 2.0, 300.0);
        // 333 = 5·64 + 13: five full workgroups of one-loop invocations, one partial; with four
        // loops per invocation (256 gain sets per workgroup) the second workgroup is partial.
        let gains = random_gains(11, 333);
        let run = |loops: u32, workgroup_size: u32| {
            let mut ev = gpu_on(
                &e,
                GpuOptions {
                    precision,
                    loops_per_invocation: Some(loops),
                    workgroup_size,
                    max_chunk: Some(300),
                    max_table_steps: Some(900),
                    work_per_dispatch: 300 * 9 * 700,
                    ..GpuOptions::default()
                },
            );
            assert_eq!(ev.loops_per_invocation(), Some(loops));
            ev.evaluate_each(&gains).unwrap()
        };
        let one = run(1, 64);
        let diverged = one.iter().filter(|f| f.is_infinite()).count();
        assert!(
            diverged > 0 && diverged < one.len() * 3 / 4,
            "{diverged} of {} diverged",
            one.len()
        );
        eprintln!(
            "{}: {diverged} of {} closed loops diverged",
            precision.name(),
            one.len()
        );
        for (loops, wg) in [(4, 64), (4, 8), (1, 8)] {
            let other = run(loops, wg);
            assert_eq!(other.len(), one.len());
            for (i, (a, b)) in one.iter().zip(&other).enumerate() {
                assert_eq!(
                    a.to_bits(),
                    b.to_bits(),
                    "{} closed loop {i}: {a} (1 loop, 64) vs {b} ({loops} loops, {wg})",
                    precision.name()
                );
            }
        }
    }
}

/// Loops per invocation: 1 or 4, else a config error; by default 4 on a software adapter.
#[test]
fn loops_per_invocation_is_checked_and_chosen_by_adapter() {
    if !gpu_available(Precision::F32) {
        return;
    }
    let cl = closed_loop(Start::Zero, 1.0, 0.1);
    let bad = GpuEvaluator::new(
        cl.clone(),
        GpuOptions {
            loops_per_invocation: Some(3),
            ..GpuOptions::default()
        },
    );
    let msg = bad
        .err()
        .expect("3 loops per invocation accepted")
        .to_string();
    assert!(msg.contains("1 or 4"), "{msg}");
    let ev = gpu(&cl, Precision::F32);
    let want = if ev.adapter().device_type == "Cpu" {
        4
    } else {
        1
    };
    assert_eq!(ev.loops_per_invocation(), Some(want));
}

/// Evaluators on one shared context (as a sweep, `paper` and `robust` make them) give the bits
/// of evaluators on contexts of their own, whatever their scenarios and plant sets; an f64
/// evaluator on a context opened without f64 is an error, not a panic.
#[test]
fn evaluators_on_one_context_agree_with_their_own() {
    if !gpu_available(Precision::F32) {
        return;
    }
    let ctx = std::sync::Arc::new(GpuContext::new(None, false).unwrap());
    let gains = random_gains(21, 90);
    let sets = [
        Ensemble::nominal(closed_loop(Start::Zero, 5.0, 1.0)),
        uncertain_plants(Start::Trajectory, 1.0, 0.5),
        Ensemble::nominal(closed_loop(Start::Trajectory, 2.0, 1.5)),
    ];
    let mut shared: Vec<GpuEvaluator> = sets
        .iter()
        .map(|e| GpuEvaluator::on(ctx.clone(), e.clone(), GpuOptions::default()).unwrap())
        .collect();
    // Interleaved use, so that no evaluator's buffers or tables leak into another's.
    for round in 0..2 {
        for (e, ev) in sets.iter().zip(shared.iter_mut()) {
            let own = gpu_on(e, GpuOptions::default())
                .evaluate_each(&gains)
                .unwrap();
            let got = ev.evaluate_each(&gains[round * 10..]).unwrap();
            let m = e.plants();
            assert_eq!(got.len(), (gains.len() - round * 10) * m);
            for (a, b) in own[round * 10 * m..].iter().zip(&got) {
                assert_eq!(a.to_bits(), b.to_bits(), "{a} vs {b}");
            }
        }
    }
    let f64_on_f32 = GpuEvaluator::on(
        ctx,
        sets[0].clone(),
        GpuOptions {
            precision: Precision::F64,
            ..GpuOptions::default()
        },
    );
    let msg = f64_on_f32.err().expect("f64 on an f32 context").to_string();
    assert!(msg.contains("without f64"), "{msg}");
}

/// The CPU's f32 path against the f32 shader on this adapter: both compute the shader's
/// arithmetic, but not the same bits on lavapipe, whose compiler treats naga's float
/// operations as reassociable and so folds Kahan's (t − s) − y to 0 (docs/accuracy.md, "The
/// CPU's f32 path"). The stated tolerance: where the f64 reference tracks (MRSE < 1), the same
/// verdict, and the two within the accepted criterion of each other (p95 <= 5e-3, median <=
/// 2e-4, worst <= 2 × 1.6e-2, twice the shader's own worst against f64); no NaN.
#[test]
fn cpu_f32_agrees_with_the_f32_shader() {
    if !gpu_available(Precision::F32) {
        return;
    }
    let gains = random_gains(2024, 300);
    for (name, cl) in paper_loops().into_iter().chain(arm_loops()) {
        let reference = CpuEvaluator::new(cl.clone(), None)
            .unwrap()
            .evaluate(&gains)
            .unwrap();
        let shader = gpu(&cl, Precision::F32).evaluate(&gains).unwrap();
        let cpu = CpuEvaluator::with_precision(Ensemble::nominal(cl.clone()), None, Precision::F32)
            .unwrap()
            .evaluate(&gains)
            .unwrap();
        let same = shader
            .iter()
            .zip(&cpu)
            .filter(|(a, b)| a.is_finite() && a.to_bits() == b.to_bits())
            .count();
        let mut rel = Vec::new();
        for ((r, s), c) in reference.iter().zip(&shader).zip(&cpu) {
            assert!(!c.is_nan() && !s.is_nan(), "{name}: NaN");
            if *r < 1.0 {
                assert!(
                    s.is_finite() && c.is_finite(),
                    "{name}: f64 {r}, shader {s}, cpu {c}"
                );
                rel.push(((c - s) / s).abs());
            }
        }
        rel.sort_by(f64::total_cmp);
        let (worst, p95, median) = (
            rel[rel.len() - 1],
            rel[rel.len() * 95 / 100],
            rel[rel.len() / 2],
        );
        eprintln!(
            "{name}: cpu f32 against the f32 shader: {same} of {} finite runs bit-equal; worst {worst:.2e}, p95 {p95:.2e}, median {median:.2e} over {} runs with MRSE < 1",
            shader.iter().filter(|f| f.is_finite()).count(),
            rel.len()
        );
        assert!(worst <= 3.2e-2 && p95 <= 5e-3 && median <= 2e-4, "{name}");
    }
}
