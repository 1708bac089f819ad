//! A URDF robot's WGSL kernel (shaders/chain.wgsl) against the f64 CPU reference, on whatever
//! adapter wgpu finds (in CI: Mesa's lavapipe): the Panda (7 joints), the UR5 (6) and the
//! paper's arm as a URDF (3), every controller and feature, both precisions, chunks and table
//! refills. The URDFs are example-robot-data's (tests/data/urdf/README.md). With
//! RISE_PSO_REQUIRE_GPU set, no adapter is a failure; without it, these tests say loudly that
//! they skipped.

mod common;

use std::path::Path;

use rise_pso::config::chain::{load_setup, ChainConfig, RobotFlags, Source};
use rise_pso::eval::chain::ChainEvaluator;
use rise_pso::eval::gpu::{list_adapters, ChainGpuEvaluator, GpuOptions, Precision};
use rise_pso::sim::chain::ChainEnsemble;
use rise_pso::{Evaluator, Gains};

fn gpu_available(precision: Precision) -> bool {
    let all = list_adapters();
    let ok = all.iter().any(|a| precision == Precision::F32 || a.f64);
    if !ok {
        let msg = format!("no GPU adapter with {} found", precision.name());
        if std::env::var_os("RISE_PSO_REQUIRE_GPU").is_some() {
            panic!("RISE_PSO_REQUIRE_GPU is set but {msg}");
        }
        eprintln!("\n!!!!! SKIPPED GPU TEST: {msg} !!!!!\n");
    }
    ok
}

/// The robots: name, URDF, tip, horizon [s].
const ROBOTS: [(&str, &str, &str, f64); 3] = [
    ("panda", "urdf/panda.urdf", "panda_hand", 0.5),
    ("ur5", "urdf/ur5.urdf", "", 0.5),
    ("paper_arm", "urdf/paper_arm.urdf", "", 1.0),
];

/// The URDF robot `robot` (of [`ROBOTS`]) with armature 0.1, the URDF's effort limits and
/// `extra` TOML appended (whole sections).
fn setup(dir: &Path, robot: &str, extra: &str) -> ChainConfig {
    setup_with(dir, robot, "", extra)
}

/// [`setup`] with `scenario` added to the `[scenario]` section; returns the config file too.
fn setup_with(dir: &Path, robot: &str, scenario: &str, extra: &str) -> ChainConfig {
    load(&write_config(dir, robot, scenario, extra))
}

fn load(path: &Path) -> ChainConfig {
    let setup = load_setup(Source::File(path), RobotFlags::default(), Ok).unwrap();
    setup.chain("this test").unwrap().clone()
}

fn write_config(dir: &Path, robot: &str, scenario: &str, extra: &str) -> std::path::PathBuf {
    let (_, file, tip, horizon) = ROBOTS.iter().find(|r| r.0 == robot).unwrap();
    let tip = if tip.is_empty() {
        String::new()
    } else {
        format!("tip = {tip:?}\n")
    };
    let path = dir.join(format!("{robot}.toml"));
    let text = format!(
        "[robot]\nurdf = {:?}\n{tip}armature = 0.1\n[scenario]\nhorizon = {horizon}\ndt = 0.001\n{scenario}{extra}",
        common::data(file).display().to_string()
    );
    std::fs::write(&path, text).unwrap();
    path
}

fn gpu(plants: ChainEnsemble, precision: Precision, opts: GpuOptions) -> ChainGpuEvaluator {
    ChainGpuEvaluator::new(plants, GpuOptions { precision, ..opts }).unwrap()
}

fn cpu(plants: ChainEnsemble) -> ChainEvaluator {
    ChainEvaluator::with_plants(plants, None).unwrap()
}

/// Whether a and b agree to `tol` relative (both diverged counts).
fn close(a: f64, b: f64, tol: f64) -> bool {
    a == b || (a.is_finite() && b.is_finite() && (a - b).abs() <= tol * a.abs().max(1e-300))
}

/// The costs of `gains` moved by one ulp each: what the CPU's cost does under the smallest
/// change of its inputs.
fn nudged(gains: &[Gains]) -> Vec<Gains> {
    let up = |x: f64| f64::from_bits(x.to_bits() + 1);
    gains
        .iter()
        .map(|g| Gains {
            ks: up(g.ks),
            beta1: up(g.beta1),
            alpha2: up(g.alpha2),
            alpha1: g.alpha1.map(up),
        })
        .collect()
}

/// GPU f64 against CPU f64 on `gains`: equal to 1e-12 relative, diverged runs included;
/// runs whose own CPU cost moves by more than 1e-12 under a one-ulp change of the gains
/// (chattering limit cycles) are compared as ranges (at most ten times the CPU's own spread
/// away from it) and must be few. Returns (compared, diverged, ill-conditioned).
fn check_f64(
    cpu: &mut dyn Evaluator,
    gpu: &mut dyn Evaluator,
    gains: &[Gains],
    what: &str,
) -> (usize, usize, usize) {
    let c = cpu.evaluate(gains).unwrap();
    let g = gpu.evaluate(gains).unwrap();
    let c2 = cpu.evaluate(&nudged(gains)).unwrap();
    let (mut diverged, mut ill, mut worst) = (0, 0, 0.0f64);
    for i in 0..gains.len() {
        assert!(!g[i].is_nan(), "{what} {:?}: NaN", gains[i]);
        if c[i].is_infinite() {
            diverged += 1;
            assert!(
                g[i].is_infinite() || c2[i].is_finite(),
                "{what} {:?}: cpu diverged, gpu {}",
                gains[i],
                g[i]
            );
            continue;
        }
        if !close(c[i], c2[i], 1e-12) {
            ill += 1;
            let spread = (c[i] - c2[i]).abs();
            assert!(
                g[i].is_infinite() == c[i].is_infinite()
                    && (g[i] - c[i]).abs() <= 10.0 * spread + 1e-12 * c[i],
                "{what} {:?}: cpu {} (one ulp: {}), gpu {}",
                gains[i],
                c[i],
                c2[i],
                g[i]
            );
            continue;
        }
        worst = worst.max((g[i] - c[i]).abs() / c[i]);
        assert!(
            close(c[i], g[i], 1e-12),
            "{what} {:?}: cpu {}, gpu {}",
            gains[i],
            c[i],
            g[i]
        );
    }
    eprintln!(
        "{what}: {} gain sets, {diverged} diverged, {ill} ill-conditioned, worst relative difference {worst:.2e}",
        gains.len()
    );
    assert!(
        ill * 10 <= gains.len(),
        "{what}: {ill} ill-conditioned runs"
    );
    (gains.len() - diverged - ill, diverged, ill)
}

#[test]
fn f64_kernel_equals_the_cpu_reference_on_300_random_gain_sets_per_robot() {
    if !gpu_available(Precision::F64) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // The paper's random gain sets, a tenth of them with ks beyond what RK4 at dt = 1 ms
    // keeps stable on these arms (they diverge).
    let mut gains = common::random_gains(2024, 300);
    for (i, g) in gains.iter_mut().enumerate().filter(|(i, _)| i % 10 == 9) {
        g.ks = 300.0 + 97.0 * i as f64;
    }
    let mut diverged = 0;
    for (robot, ..) in ROBOTS {
        let u = setup_with(
            dir.path(),
            robot,
            "divergence_bound = 1000.0\n",
            "[controller]\ntorque_limit = []\n",
        );
        let plants = u.ensemble().unwrap();
        let mut g = gpu(plants.clone(), Precision::F64, GpuOptions::default());
        let (compared, d, _) = check_f64(&mut cpu(plants), &mut g, &gains, robot);
        assert!(compared >= 200, "{robot}: {compared} compared");
        diverged += d;
    }
    assert!(
        diverged >= 20,
        "the sample must include diverging runs ({diverged})"
    );
}

/// Gain sets of `kind`'s kind that track (the box's middle).
fn moderate(n: usize, dim: usize, seed: u64) -> Vec<f64> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..n * dim).map(|_| rng.random_range(1.0..20.0)).collect()
}

#[test]
fn every_feature_of_the_f64_kernel_equals_the_cpu_reference() {
    if !gpu_available(Precision::F64) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let unc = dir.path().join("u.toml");
    std::fs::write(
        &unc,
        "aggregate = \"worst\"\ninclude_nominal = true\n[[plant]]\nmass = [0.1, 0.0, -0.2, 0.0, 0.1, 0.0, 0.3]\n\
         payload = 1.5\ndisturbance_scale = 2.0\nq0_offset = [0.05, 0, 0, 0, 0, 0, -0.02]\n\
         [sample]\ncount = 3\nseed = 2\nmass = 0.2\ninertia = 0.2\npayload = [0.0, 2.0]\n",
    )
    .unwrap();
    let cases = [
        ("pd", "[controller]\nkind = \"pd\"\n".to_string(), 2),
        (
            "per-joint position servo, limited and sampled",
            "[controller]\nkind = \"position\"\nper_joint = true\nsample_period = 0.002\n\
             torque_limit = [30.0, 30.0, 30.0, 30.0, 5.0, 5.0, 5.0]\n"
                .to_string(),
            14,
        ),
        ("smc", "[controller]\nkind = \"smc\"\n".to_string(), 3),
        ("smc-sat", "[controller]\nkind = \"smc-sat\"\n".to_string(), 4),
        (
            "limits and anti-windup",
            "[controller]\ntorque_limit = [30.0, 30.0, 30.0, 30.0, 5.0, 5.0, 5.0]\nanti_windup = \"conditional\"\n".to_string(),
            3,
        ),
        (
            "sampled with noise, offsets, disturbance and a cost",
            "[controller]\nsample_period = 0.002\n[scenario.noise]\nq = [1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4]\nqdot = [1e-3, 0, 1e-3, 0, 1e-3, 0, 1e-3]\nseed = 9\n\
             [scenario.initial_offset]\nq = [0.1, 0, 0, -0.1, 0, 0, 0]\n\
             [scenario.disturbance]\namplitude = [1, 1, 1, 1, 0.2, 0.2, 0.2]\nfrequency = [2, 2, 2, 2, 2, 2, 2]\nphase = [0, 0, 0, 0, 0, 0, 0]\n\
             [cost]\nmrse = 1.0\nrms_tau = 1e-3\ntv_tau = 1e-4\n".to_string(),
            3,
        ),
        ("per-joint RISE with alpha1", "[controller]\nper_joint = true\n".to_string(), 28),
        (
            "an uncertainty set",
            format!("uncertainty_file = {:?}\n", unc.display().to_string()),
            3,
        ),
    ];
    for (what, extra, dim) in cases {
        let extra = if extra.starts_with("uncertainty_file") {
            // The uncertainty file's keys as the config's own section.
            format!(
                "[uncertainty]\n{}",
                std::fs::read_to_string(&unc)
                    .unwrap()
                    .replace("[[plant]]", "[[uncertainty.plant]]")
                    .replace("[sample]", "[uncertainty.sample]")
            )
        } else {
            extra
        };
        let u = setup(dir.path(), "panda", &extra);
        let plants = u.ensemble().unwrap();
        let mut c = cpu(plants.clone());
        let mut g = gpu(plants, Precision::F64, GpuOptions::default());
        let x = moderate(12, dim, 7);
        let cf = c.evaluate_positions(&x, dim).unwrap();
        let gf = g.evaluate_positions(&x, dim).unwrap();
        let ce = c.evaluate_positions_each(&x, dim).unwrap();
        let ge = g.evaluate_positions_each(&x, dim).unwrap();
        let cm = c.evaluate_positions_metrics(&x, dim).unwrap();
        let gm = g.evaluate_positions_metrics(&x, dim).unwrap();
        let finite = cf.iter().filter(|v| v.is_finite()).count();
        eprintln!("{what}: {finite} of {} finite", cf.len());
        assert!(finite >= 6, "{what}: the gain sets must mostly track");
        for (a, b) in cf.iter().zip(&gf).chain(ce.iter().zip(&ge)) {
            assert!(close(*a, *b, 1e-12), "{what}: cpu {a}, gpu {b}");
        }
        for (a, b) in cm.iter().zip(&gm) {
            let (a, b) = (a.values(), b.values());
            for k in 0..5 {
                assert!(
                    close(a[k], b[k], 1e-12),
                    "{what}: metric {k}: cpu {}, gpu {}",
                    a[k],
                    b[k]
                );
            }
        }
    }
}

#[test]
fn chunks_split_horizons_and_table_refills_give_the_same_bits() {
    for p in [Precision::F32, Precision::F64] {
        if !gpu_available(p) {
            continue;
        }
        let dir = tempfile::tempdir().unwrap();
        let u = setup(dir.path(), "ur5", "[controller]\nsample_period = 0.002\n[scenario.noise]\nq = [1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4]\nseed = 3\n");
        let plants = u.ensemble().unwrap();
        let gains = common::random_gains(5, 70);
        let whole = gpu(plants.clone(), p, GpuOptions::default())
            .evaluate_metrics(&gains)
            .unwrap();
        let mut split = gpu(
            plants,
            p,
            GpuOptions {
                max_chunk: Some(9),
                max_table_steps: Some(37),
                work_per_dispatch: 9 * 6 * 11,
                workgroup_size: 4,
                ..GpuOptions::default()
            },
        );
        assert_eq!(split.table_steps(), 37);
        assert_eq!(split.chunk_capacity(), 9);
        let parts = split.evaluate_metrics(&gains).unwrap();
        for (a, b) in whole.iter().zip(&parts) {
            let (a, b) = (a.values(), b.values());
            for k in 0..5 {
                assert_eq!(a[k].to_bits(), b[k].to_bits(), "{} metric {k}", p.name());
            }
        }
        // And again: the same bits on every run.
        assert_eq!(
            split.evaluate(&gains).unwrap(),
            split.evaluate(&gains).unwrap()
        );
    }
}

/// The accepted criterion for f32: every run's f32 cost within 5e-3 (relative) of the range
/// the f64 reference spans when the gains move by less than f32's rounding (four
/// perturbations of ±2^-25 relative), p95 ≤ 5e-3, median ≤ 2e-4, over the runs whose MRSE < 1;
/// failed runs (MRSE ≥ 1 or diverged) may flip verdicts only as failures either way.
#[test]
fn f32_kernel_meets_the_accepted_criterion() {
    if !gpu_available(Precision::F32) {
        return;
    }
    f32_criterion("gpu", &|p| {
        Box::new(gpu(p, Precision::F32, GpuOptions::default()))
    });
}

#[test]
fn cpu_f32_meets_the_accepted_criterion() {
    f32_criterion("cpu", &|p| {
        Box::new(ChainEvaluator::with_precision(p, None, Precision::F32).unwrap())
    });
}

type Make = dyn Fn(ChainEnsemble) -> Box<dyn Evaluator>;

fn f32_criterion(name: &str, make: &Make) {
    let dir = tempfile::tempdir().unwrap();
    let gains = common::random_gains(2024, 300);
    for (robot, ..) in ROBOTS {
        let u = setup(dir.path(), robot, "");
        f32_against(
            &format!("{robot} {name}"),
            u.ensemble().unwrap(),
            &gains,
            make,
        );
    }
}

/// The accepted criterion (see `f32_kernel_meets_the_accepted_criterion`) for `make`'s
/// evaluator on `plants` and `gains`: at least half the runs compared, at most one in twenty
/// verdicts flipped.
fn f32_against(what: &str, plants: ChainEnsemble, gains: &[Gains], make: &Make) {
    let eps = 2f64.powi(-25);
    let mut c = cpu(plants.clone());
    let f = make(plants).evaluate(gains).unwrap();
    let c0 = c.evaluate(gains).unwrap();
    let mut lo = c0.clone();
    let mut hi = c0.clone();
    for (a, b, d) in [
        (1.0, 1.0, 1.0),
        (-1.0, -1.0, -1.0),
        (1.0, -1.0, 1.0),
        (-1.0, 1.0, -1.0),
    ] {
        let moved: Vec<Gains> = gains
            .iter()
            .map(|g| {
                Gains::new(
                    g.ks * (1.0 + a * eps),
                    g.beta1 * (1.0 + b * eps),
                    g.alpha2 * (1.0 + d * eps),
                )
            })
            .collect();
        for (i, v) in c.evaluate(&moved).unwrap().into_iter().enumerate() {
            lo[i] = lo[i].min(v);
            hi[i] = hi[i].max(v);
        }
    }
    let mut rel = Vec::new();
    let mut flips = 0;
    for i in 0..gains.len() {
        assert!(!f[i].is_nan());
        if c0[i] < 1.0 && hi[i] < 1.0 {
            assert!(
                f[i].is_finite(),
                "{what} {:?}: cpu {}, f32 diverged",
                gains[i],
                c0[i]
            );
            let out = (lo[i] - f[i]).max(f[i] - hi[i]).max(0.0);
            rel.push(out / c0[i]);
        } else if c0[i].is_infinite() != f[i].is_infinite() {
            let finite = if c0[i].is_finite() { c0[i] } else { f[i] };
            assert!(
                finite >= 1.0 || hi[i].is_infinite(),
                "{what} {:?}: cpu {}, f32 {}",
                gains[i],
                c0[i],
                f[i]
            );
            flips += 1;
        }
    }
    rel.sort_by(f64::total_cmp);
    let (worst, p95, median) = (
        rel[rel.len() - 1],
        rel[rel.len() * 95 / 100],
        rel[rel.len() / 2],
    );
    eprintln!(
        "{what} f32: {} runs compared, worst {worst:.2e}, p95 {p95:.2e}, median {median:.2e} outside the f64 range; {flips} verdict flips",
        rel.len()
    );
    assert!(
        rel.len() * 2 >= gains.len(),
        "{what}: {} compared",
        rel.len()
    );
    assert!(worst <= 5e-3 && p95 <= 5e-3 && median <= 2e-4, "{what}");
    assert!(flips * 20 <= gains.len(), "{what}: {flips} verdict flips");
}

#[test]
fn the_cli_runs_a_urdf_robot_on_the_gpu_and_refuses_what_it_cannot() {
    if !gpu_available(Precision::F64) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let cfg = write_config(dir.path(), "panda", "", "");
    let base = ["--config", cfg.to_str().unwrap(), "--horizon", "0.3"];
    let eval = |extra: &[&str]| {
        let args: Vec<&str> = ["evaluate", "--quiet"]
            .iter()
            .chain(&base)
            .chain(extra)
            .copied()
            .collect();
        common::run(&args)
    };
    let g = ["--gains", "10,1,5", "--gains", "20,5,10"];
    let c = eval(&[&["--backend", "cpu"][..], &g].concat());
    let d = eval(&[&["--backend", "gpu", "--precision", "f64"][..], &g].concat());
    assert!(
        c.status.success() && d.status.success(),
        "{}",
        common::stderr(&d)
    );
    let (c, d) = (
        common::mrse_column(&common::stdout(&c)),
        common::mrse_column(&common::stdout(&d)),
    );
    for (a, b) in c.iter().zip(&d) {
        assert!(close(*a, *b, 1e-12), "cpu {a}, gpu {b}");
    }
    for (extra, says) in [
        (
            &["--backend", "gpu", "--loops-per-invocation", "4"][..],
            "one closed loop per invocation",
        ),
        (
            &["--backend", "gpu", "--workgroup-size", "0"][..],
            "workgroup size 0",
        ),
    ] {
        let out = eval(&[extra, &g].concat());
        let err = common::stderr(&out);
        assert!(
            !out.status.success() && err.contains(says),
            "{extra:?}: {err}"
        );
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(!err.contains("panicked"));
    }
    // bench --check: a sample of the batch against the f64 CPU reference, on the GPU in f32
    // and f64 and on the CPU in f32.
    for (backend, tol) in [
        (&["--backend", "gpu", "--precision", "f64"][..], 1e-12),
        (&["--backend", "gpu", "--precision", "f32"][..], 1e-3),
        (&["--backend", "cpu", "--precision", "f32"][..], 1e-3),
    ] {
        let args: Vec<&str> = [
            "bench",
            "--config",
            cfg.to_str().unwrap(),
            "--particles",
            "16",
            "--steps",
            "100",
            "--check",
            "--format",
            "json",
        ]
        .iter()
        .chain(backend)
        .copied()
        .collect();
        let j = common::run_json(&args);
        let c = &j["check"];
        assert_eq!(c["sampled"].as_u64(), Some(16), "{backend:?}: {j}");
        assert_eq!(
            c["verdict_mismatches"].as_u64(),
            Some(0),
            "{backend:?}: {j}"
        );
        assert!(
            c["max_rel_diff"].as_f64().unwrap() <= tol,
            "{backend:?}: {j}"
        );
    }
    // tune in f32 with --verify-best: the best gains' f64 cost in the report.
    let args: Vec<&str> = [
        "tune",
        "--quiet",
        "--format",
        "json",
        "--backend",
        "gpu",
        "--precision",
        "f32",
        "--verify-best",
        "--particles",
        "8",
        "--iterations",
        "3",
        "--seed",
        "4",
    ]
    .iter()
    .chain(&base)
    .copied()
    .collect();
    let j = common::run_json(&args);
    let f64_cost = j["best_cost_f64"].as_f64().expect("best_cost_f64");
    let best = j["best_cost"].as_f64().unwrap();
    assert!(
        close(best, f64_cost, 1e-12),
        "verified best {best} vs its f64 cost {f64_cost}"
    );
}

/// The CPU's f32 path: the same bits at any thread count and batch split, every feature within
/// f32's reach of the f64 reference on gain sets that track.
#[test]
fn cpu_f32_is_deterministic_and_has_every_feature() {
    let dir = tempfile::tempdir().unwrap();
    for (what, extra, dim) in [
        ("pd", "[controller]\nkind = \"pd\"\n", 2),
        ("position", "[controller]\nkind = \"position\"\n", 2),
        (
            "sampled, limited, noisy, with a cost",
            "[controller]\nsample_period = 0.002\ntorque_limit = [30.0, 30.0, 30.0, 30.0, 5.0, 5.0, 5.0]\nanti_windup = \"conditional\"\n\
             [scenario.noise]\nq = [1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4]\nseed = 9\n\
             [cost]\nmrse = 1.0\nrms_tau = 1e-3\ntv_tau = 1e-4\n",
            3,
        ),
        ("per-joint RISE", "[controller]\nper_joint = true\n", 21),
    ] {
        let u = setup(dir.path(), "panda", extra);
        let plants = u.ensemble().unwrap();
        let x = moderate(40, dim, 3);
        let f64_ = cpu(plants.clone()).evaluate_positions(&x, dim).unwrap();
        let one = ChainEvaluator::with_precision(plants.clone(), Some(1), Precision::F32)
            .unwrap()
            .evaluate_positions(&x, dim)
            .unwrap();
        let mut two = ChainEvaluator::with_precision(plants, Some(2), Precision::F32).unwrap();
        assert_eq!(two.precision(), "f32");
        let a = two.evaluate_positions(&x, dim).unwrap();
        let b = two.evaluate_positions(&x[..17 * dim], dim).unwrap();
        assert_eq!(one, a, "{what}: 1 and 2 threads");
        assert_eq!(a[..17], b[..], "{what}: a batch split");
        let mut worst = 0.0f64;
        for (c, f) in f64_.iter().zip(&a) {
            assert!(c.is_finite() && f.is_finite(), "{what}: cpu {c}, f32 {f}");
            worst = worst.max(((f - c) / c).abs());
        }
        eprintln!("{what}: cpu f32 within {worst:.2e} of f64 on 40 tracking gain sets");
        assert!(worst <= 5e-3, "{what}: {worst}");
    }
}

// ---- MuJoCo's integrators: euler and implicitfast ------------------------------------------

/// The laws the integrators are compared under: name, `[controller]` TOML (torque limits the
/// file's, 87 N m and 12 N m, but RISE's 30 N m and 5 N m), and the gain sets. The position servo from 0.3 rad off the
/// trajectory saturates while it closes the gap, then tracks inside the limits.
fn integrator_cases() -> Vec<(&'static str, &'static str, Vec<Gains>)> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(77);
    let mut log = |lo: f64, hi: f64| rng.random_range(lo.ln()..hi.ln()).exp();
    // kp up to 5000 and kv up to 500: past what explicit damping keeps stable at 1 ms on the
    // wrist (kv h ≫ its inertia), which implicitfast takes.
    let position: Vec<Gains> = (0..300)
        .map(|_| Gains::new(log(10.0, 5000.0), log(1.0, 500.0), 0.0))
        .collect();
    let pd: Vec<Gains> = (0..300)
        .map(|_| Gains::new(log(5.0, 1000.0), log(0.5, 60.0), 0.0))
        .collect();
    let mut rise = common::random_gains(2025, 300);
    for (i, g) in rise.iter_mut().enumerate().filter(|(i, _)| i % 10 == 9) {
        g.ks = 300.0 + 97.0 * i as f64;
    }
    vec![
        (
            "position, limited",
            "[controller]\nkind = \"position\"\n",
            position,
        ),
        (
            "pd sampled",
            "[controller]\nkind = \"pd\"\nsample_period = 0.002\n",
            pd,
        ),
        (
            "rise, limited, anti-windup",
            "[controller]\nanti_windup = \"conditional\"\n\
             torque_limit = [30.0, 30.0, 30.0, 30.0, 5.0, 5.0, 5.0]\n",
            rise,
        ),
    ]
}

/// Menagerie's Panda (damping 1, armature 0.1 per joint) at dt = 1 ms under `integrator`, 0.3 rad
/// off its trajectory on four joints, with `controller`.
fn mjcf_setup(dir: &Path, integrator: &str, controller: &str) -> ChainConfig {
    let path = dir.join(format!("mjcf-{integrator}.toml"));
    let text = format!(
        "[robot]\nmjcf = {:?}\n[scenario]\nhorizon = 0.3\ndt = 0.001\nstart = \"trajectory\"\n\
         integrator = \"{integrator}\"\ndivergence_bound = 1000.0\n\
         [scenario.initial_offset]\nq = [0.3, -0.3, 0.3, -0.3, 0, 0, 0]\n{controller}",
        common::data("mjcf/panda_nohand.xml").display().to_string()
    );
    std::fs::write(&path, text).unwrap();
    load(&path)
}

#[test]
fn euler_and_implicitfast_in_f64_equal_the_cpu_reference() {
    if !gpu_available(Precision::F64) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut diverged = 0;
    for integrator in ["euler", "implicitfast"] {
        for (law, controller, gains) in integrator_cases() {
            let u = mjcf_setup(dir.path(), integrator, controller);
            assert_eq!(u.closed_loop.task.integrator.name(), integrator);
            let plants = u.ensemble().unwrap();
            let mut g = gpu(plants.clone(), Precision::F64, GpuOptions::default());
            let what = format!("{integrator}, {law}");
            let (compared, d, _) = check_f64(&mut cpu(plants.clone()), &mut g, &gains, &what);
            assert!(compared >= 100, "{what}: {compared} compared");
            diverged += d;
            // The metrics read the torque at each step's start (the held one when sampled);
            // compared where a one-ulp change of the gains moves none of them by 1e-12.
            let some = &gains[..24];
            let mut c = cpu(plants);
            let cm = c.evaluate_metrics(some).unwrap();
            let cn = c.evaluate_metrics(&nudged(some)).unwrap();
            let gm = g.evaluate_metrics(some).unwrap();
            // The limits act: some run's peak torque is the first joints' limit.
            assert!(
                !law.contains("limited")
                    || cm.iter().any(|m| [87.0, 30.0].contains(&m.values()[2])),
                "{what}: no run reached its torque limit"
            );
            let (mut worst, mut n) = (0.0f64, 0);
            for ((a, a2), b) in cm.iter().zip(&cn).zip(&gm) {
                let (a, a2, b) = (a.values(), a2.values(), b.values());
                if (0..5).any(|k| !close(a[k], a2[k], 1e-12)) {
                    continue;
                }
                n += 1;
                for k in 0..5 {
                    assert!(
                        close(a[k], b[k], 1e-12),
                        "{what}: metric {k}: cpu {}, gpu {}",
                        a[k],
                        b[k]
                    );
                    if a[k].is_finite() && a[k] != 0.0 {
                        worst = worst.max(((a[k] - b[k]) / a[k]).abs());
                    }
                }
            }
            eprintln!(
                "{what}: metrics of {n} of 24 gain sets, worst relative difference {worst:.2e}"
            );
            assert!(n >= 12, "{what}: metrics of {n} gain sets compared");
        }
    }
    assert!(
        diverged >= 20,
        "the sample must include diverging runs ({diverged})"
    );
}

#[test]
fn euler_and_implicitfast_in_f32_meet_the_accepted_criterion() {
    if !gpu_available(Precision::F32) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    for integrator in ["euler", "implicitfast"] {
        for (law, controller, gains) in integrator_cases() {
            let u = mjcf_setup(dir.path(), integrator, controller);
            f32_against(
                &format!("{integrator}, {law}, gpu"),
                u.ensemble().unwrap(),
                &gains,
                &|p| Box::new(gpu(p, Precision::F32, GpuOptions::default())),
            );
        }
    }
}

/// The chain's GPU kernel runs euler from the command line as the CPU does; the paper's arm's
/// kernels (GPU, and the CPU's f32) refuse it in one line.
#[test]
fn the_cli_runs_euler_on_a_chain_and_refuses_it_on_the_paper_arms_kernels() {
    let dir = tempfile::tempdir().unwrap();
    let paper = dir.path().join("paper.toml");
    std::fs::write(
        &paper,
        "[scenario]\nhorizon = 0.1\nintegrator = \"euler\"\n",
    )
    .unwrap();
    let eval = |cfg: &Path, extra: &[&str]| {
        let args: Vec<&str> = ["evaluate", "--quiet", "--config", cfg.to_str().unwrap()]
            .iter()
            .chain(extra)
            .copied()
            .collect();
        common::run(&args)
    };
    let mut refusals = vec![(
        &["--backend", "cpu", "--precision", "f32"][..],
        "not on the paper arm's f32 kernel",
    )];
    if gpu_available(Precision::F32) {
        refusals.push((
            &["--backend", "gpu"][..],
            "not on the paper arm's GPU kernels",
        ));
    }
    for (backend, says) in refusals {
        let out = eval(&paper, &[backend, &["--gains", "10,1,5"]].concat());
        let err = common::stderr(&out);
        assert!(
            !out.status.success() && err.contains(says) && err.contains("\"euler\""),
            "{backend:?}: {err}"
        );
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(!err.contains("panicked"));
    }
    if !gpu_available(Precision::F64) {
        return;
    }
    let u = dir.path().join("mjcf.toml");
    std::fs::write(
        &u,
        format!(
            "[robot]\nmjcf = {:?}\n[controller]\nkind = \"position\"\n\
             [scenario]\nhorizon = 0.1\nintegrator = \"euler\"\n",
            common::data("mjcf/panda_nohand.xml").display().to_string()
        ),
    )
    .unwrap();
    let g = ["--gains", "300,20", "--gains", "1000,60"];
    let c = eval(&u, &[&["--backend", "cpu"][..], &g].concat());
    let d = eval(
        &u,
        &[&["--backend", "gpu", "--precision", "f64"][..], &g].concat(),
    );
    assert!(
        c.status.success() && d.status.success(),
        "{}",
        common::stderr(&d)
    );
    // kp,kv,mrse rows.
    let mrse = |o: &std::process::Output| -> Vec<f64> {
        let text = common::stdout(o);
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("kp,kv,mrse"), "{text}");
        lines
            .map(|l| l.rsplit(',').next().unwrap().parse().unwrap())
            .collect()
    };
    let (c, d) = (mrse(&c), mrse(&d));
    assert_eq!(c.len(), 2);
    for (a, b) in c.iter().zip(&d) {
        assert!(close(*a, *b, 1e-12), "cpu {a}, gpu {b}");
    }
}
