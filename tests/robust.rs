//! Uncertainty sets and robust fitness on the CPU backend and through the command line (the
//! GPU's plant-by-plant agreement is in tests/gpu.rs).

mod common;
use common::*;

use rise_pso::config::Config;
use rise_pso::eval::cpu::CpuEvaluator;
use rise_pso::model::scenario::Start;
use rise_pso::model::uncertainty::Aggregate;
use rise_pso::sim::simulate_recorded;
use rise_pso::{Evaluator, Gains};

const PLANTS: &str = "include_nominal = true\n\
    [[plant]]\nmass = [0.2, -0.2, 0.3]\npayload = 0.6\ndisturbance_scale = 2.5\n\
    [sample]\ncount = 5\nseed = 8\nmass = 0.3\nlength = 0.1\ninertia = 0.3\n\
    payload = [0.0, 1.0]\ndisturbance_scale = [0.0, 3.0]\nq0_offset = 0.1\nqdot0_offset = 0.3\n";

fn config(aggregate: &str) -> Config {
    let mut cfg = Config::default();
    cfg.scenario.start = Start::Trajectory;
    cfg.scenario.horizon = 5.0;
    let mut u: rise_pso::model::uncertainty::Uncertainty = toml::from_str(PLANTS).unwrap();
    u.aggregate = aggregate.parse().unwrap();
    cfg.uncertainty = Some(u);
    cfg
}

/// The batched CPU backend over M plants against single f64 runs of each plant's closed loop
/// (the scalar path, not the lanes), and the aggregates against ones computed here.
#[test]
fn cpu_ensemble_equals_single_runs_and_aggregates_by_hand() {
    let gains: Vec<Gains> = [
        (20.0, 5.0, 10.0),
        (29.0, 1.0, 3.0),
        (0.5, 0.5, 28.0),
        (10.0, 20.0, 20.0),
        (3.0, 3.0, 3.0),
    ]
    .iter()
    .map(|&(a, b, c)| Gains::new(a, b, c))
    .collect();
    for rule in ["mean", "worst", "mean+2std"] {
        let cfg = config(rule);
        let e = cfg.ensemble().unwrap();
        let m = e.plants();
        assert_eq!(m, 7);
        let mut ev = CpuEvaluator::with_ensemble(e.clone(), None).unwrap();
        let each = ev.evaluate_each(&gains).unwrap();
        for (g, gain) in gains.iter().enumerate() {
            for (k, cl) in e.loops.iter().enumerate() {
                let single = simulate_recorded(cl, gain).1.mrse;
                let batch = each[g * m + k];
                assert_eq!(single.is_finite(), batch.is_finite(), "{gain:?} plant {k}");
                if single.is_finite() {
                    assert!(
                        ((batch - single) / single).abs() < 1e-9,
                        "{gain:?} plant {k}: {batch} vs {single}"
                    );
                }
            }
        }
        let fitness = ev.evaluate(&gains).unwrap();
        for (g, f) in fitness.iter().enumerate() {
            let c = &each[g * m..(g + 1) * m];
            let want = if c.iter().any(|x| !x.is_finite()) {
                f64::INFINITY
            } else {
                let mean = c.iter().sum::<f64>() / m as f64;
                match rule {
                    "mean" => mean,
                    "worst" => c.iter().copied().fold(0.0, f64::max),
                    _ => {
                        let var = c.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / m as f64;
                        mean + 2.0 * var.sqrt()
                    }
                }
            };
            assert!(
                (f - want).abs() <= 1e-15 * want.abs() || f == &want,
                "{rule} {g}: {f} vs {want}"
            );
        }
        assert!(fitness.iter().any(|f| f.is_finite()));
    }
    // The plants are not all the same: the per-plant costs of one gain set differ.
    let e = config("mean").ensemble().unwrap();
    let each = CpuEvaluator::with_ensemble(e, None)
        .unwrap()
        .evaluate_each(&gains[..1])
        .unwrap();
    assert!(each.windows(2).all(|w| w[0] != w[1]), "{each:?}");
    assert_eq!(Aggregate::default(), Aggregate::Mean);
}

fn write(dir: &std::path::Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

/// "KS,B1,A2" of a JSON gains array (its first three entries).
fn gains_arg(gains: &serde_json::Value) -> String {
    let g: Vec<String> = gains.as_array().unwrap()[..3]
        .iter()
        .map(|x| x.as_f64().unwrap().to_string())
        .collect();
    g.join(",")
}

/// The last CSV column of every row after the header.
fn last_column(csv: &str) -> Vec<f64> {
    csv.lines()
        .skip(1)
        .map(|l| l.rsplit(',').next().unwrap().parse().unwrap())
        .collect()
}

fn assert_refused(args: &[&str], says: &str) {
    let o = run(args);
    let err = stderr(&o);
    assert!(!o.status.success(), "{args:?} was accepted");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{args:?}: want one line, got {err}");
    assert!(lines[0].starts_with("rise-pso: "), "{args:?}: {err}");
    assert!(lines[0].contains(says), "{args:?}: want '{says}' in {err}");
    assert!(stdout(&o).is_empty(), "{args:?} printed {}", stdout(&o));
}

/// Bad uncertainty input is refused with one line before any work starts: a study given one
/// leaves its output directory empty.
#[test]
fn bad_uncertainty_is_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases = [
        (
            "neg-mass.toml",
            "[[plant]]\nmass = [-1.5, 0, 0]\n",
            "must stay > 0",
        ),
        (
            "zero-length.toml",
            "[[plant]]\nlength = [0, -1, 0]\n",
            "must stay > 0",
        ),
        (
            "neg-inertia.toml",
            "[[plant]]\ninertia = [0, 0, -2]\n",
            "must stay > 0",
        ),
        ("wide.toml", "[sample]\ncount = 4\nmass = 1.2\n", "< 1"),
        ("nan.toml", "[[plant]]\nmass = [nan, 0, 0]\n", "finite"),
        (
            "nan-sample.toml",
            "[sample]\ncount = 4\nlength = nan\n",
            "half-width",
        ),
        (
            "unknown.toml",
            "[[plant]]\nmas = [0.1, 0, 0]\n",
            "unknown field",
        ),
        ("unknown-top.toml", "plants = 3\n", "unknown field"),
        ("empty.toml", "aggregate = \"worst\"\n", "M = 0"),
        ("zero.toml", "[sample]\ncount = 0\nmass = 0.1\n", "M = 0"),
        ("payload.toml", "[[plant]]\npayload = -1\n", "payload"),
        (
            "aggregate.toml",
            "aggregate = \"median\"\ninclude_nominal = true\n",
            "aggregate",
        ),
    ];
    for (name, text, says) in cases {
        let f = write(d, name, text);
        for cmd in ["tune", "evaluate"] {
            let mut args = vec![cmd, "--backend", "cpu", "--uncertainty", &f];
            if cmd == "evaluate" {
                args.extend(["--gains", "1,2,3"]);
            }
            assert_refused(&args, says);
        }
        let out = d.join(format!("study-{name}"));
        let out = out.to_str().unwrap();
        assert_refused(
            &[
                "study",
                "--backend",
                "cpu",
                "--runs",
                "2",
                "--uncertainty",
                &f,
                "--out",
                out,
            ],
            says,
        );
        assert!(
            !std::path::Path::new(out).exists(),
            "{name}: study wrote {out}"
        );
    }
    let ok = write(d, "ok.toml", "[sample]\ncount = 3\nmass = 0.1\n");
    assert_refused(
        &["tune", "--backend", "cpu", "--aggregate", "worst"],
        "needs an uncertainty set",
    );
    assert_refused(
        &[
            "tune",
            "--backend",
            "cpu",
            "--uncertainty",
            &ok,
            "--aggregate",
            "mean+xstd",
        ],
        "aggregate",
    );
    assert_refused(
        &["evaluate", "--gains", "1,2,3", "--per-plant"],
        "needs an uncertainty set",
    );
    assert_refused(
        &[
            "simulate",
            "--gains",
            "1,2,3",
            "--uncertainty",
            &ok,
            "--plant",
            "3",
        ],
        "plants 0..2",
    );
    assert_refused(
        &[
            "tune",
            "--uncertainty",
            &d.join("missing.toml").to_string_lossy(),
        ],
        "cannot read",
    );
}

/// A robust tune is seeded (the same bytes twice), records its uncertainty set in the
/// settings, and `evaluate --per-plant` prints one row per gain set and plant.
#[test]
fn robust_tune_is_reproducible_and_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "plants.toml", PLANTS);
    let args = [
        "tune",
        "--backend",
        "cpu",
        "--uncertainty",
        &f,
        "--aggregate",
        "worst",
        "--particles",
        "8",
        "--iterations",
        "4",
        "--horizon",
        "2",
        "--seed",
        "3",
        "--format",
        "json",
    ];
    let a = run(&args);
    let b = run(&args);
    assert!(a.status.success(), "{}", stderr(&a));
    assert_eq!(stdout(&a), stdout(&b));
    let v: serde_json::Value = serde_json::from_str(&stdout(&a)).unwrap();
    assert_eq!(v["settings"]["uncertainty"]["aggregate"], "worst");
    assert_eq!(v["settings"]["uncertainty"]["sample"]["count"], 5);
    let best = v["best_cost"].as_f64().unwrap();
    // The best cost is the worst plant's MRSE of the best gains.
    let g = format!(
        "{},{},{}",
        v["gains"]["ks"].as_f64().unwrap(),
        v["gains"]["beta1"].as_f64().unwrap(),
        v["gains"]["alpha2"].as_f64().unwrap()
    );
    let o = run(&[
        "evaluate",
        "--backend",
        "cpu",
        "--uncertainty",
        &f,
        "--horizon",
        "2",
        "--gains",
        &g,
        "--per-plant",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert_eq!(text.lines().next(), Some("ks,beta1,alpha2,plant,mrse"));
    let costs = last_column(&text);
    assert_eq!(costs.len(), 7);
    let worst = costs.iter().copied().fold(0.0, f64::max);
    assert!((worst - best).abs() <= 1e-12 * best, "{worst} vs {best}");
}

/// `robust` tunes both ways with the same seeds and evaluates on the held-out plants; its
/// numbers are those `evaluate` gives for the gains it reports.
#[test]
fn robust_comparison_writes_consistent_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let train = write(d, "train.toml", PLANTS);
    let test = write(
        d,
        "test.toml",
        "[sample]\ncount = 4\nseed = 77\nmass = 0.2\npayload = [0.0, 0.5]\n",
    );
    let out = d.join("out");
    let common = [
        "--backend",
        "cpu",
        "--horizon",
        "1",
        "--start",
        "trajectory",
    ];
    let mut args = vec![
        "robust",
        "--uncertainty",
        &train,
        "--aggregate",
        "mean+1std",
        "--test",
        &test,
        "--runs",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--format",
        "json",
    ];
    args.extend(common);
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "robust.json",
        "robust.txt",
        "heldout.csv",
        "heldout-cdf.svg",
        "heldout-cdf.png",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["train_plants"], 7);
    assert_eq!(v["test_plants"], 4);
    let methods = v["methods"].as_array().unwrap();
    assert_eq!(methods.len(), 3);
    let csv = std::fs::read_to_string(out.join("heldout.csv")).unwrap();
    // Two methods × 2 seeds × 4 plants, and the paper's gains on 4 plants.
    assert_eq!(csv.lines().count(), 1 + 2 * 2 * 4 + 4);
    for m in methods {
        for r in m["runs"].as_array().unwrap() {
            let g = gains_arg(&r["gains"]);
            let mut e = vec![
                "evaluate",
                "--gains",
                &g,
                "--uncertainty",
                &test,
                "--per-plant",
            ];
            e.extend(common);
            let o = run(&e);
            assert!(o.status.success(), "{}", stderr(&o));
            let want = last_column(&stdout(&o));
            let got: Vec<f64> = r["test"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap_or(f64::INFINITY))
                .collect();
            assert_eq!(got, want, "{} {g}", m["name"]);
        }
    }
    // The robust runs minimized mean + 1 std over the training plants: their tuned cost is
    // that of their gains there.
    let r = &methods[1]["runs"][0];
    let g = gains_arg(&r["gains"]);
    let mut e = vec![
        "evaluate",
        "--gains",
        &g,
        "--uncertainty",
        &train,
        "--aggregate",
        "mean+1std",
    ];
    e.extend(common);
    let o = run(&e);
    let fit = last_column(&stdout(&o))[0];
    let tuned = r["tuned_cost"].as_f64().unwrap();
    assert!((fit - tuned).abs() <= 1e-12 * tuned, "{fit} vs {tuned}");
}

/// A study over an uncertainty set is the same as separate robust tunes, seed by seed.
#[test]
fn robust_study_equals_robust_tunes() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "plants.toml", PLANTS);
    let common = [
        "--backend",
        "cpu",
        "--uncertainty",
        &f,
        "--aggregate",
        "mean+2std",
        "--particles",
        "6",
        "--iterations",
        "5",
        "--horizon",
        "1",
        "--format",
        "json",
    ];
    let mut study = vec![
        "study",
        "--runs",
        "3",
        "--seed",
        "20",
        "--runs-per-batch",
        "3",
    ];
    study.extend(common);
    let o = run(&study);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let costs: Vec<f64> = v["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x["best_cost"].as_f64().unwrap())
        .collect();
    assert_eq!(costs.len(), 3);
    for (i, c) in costs.iter().enumerate() {
        let seed = (20 + i).to_string();
        let mut tune = vec!["tune", "--seed", &seed];
        tune.extend(common);
        let t = run(&tune);
        let tv: serde_json::Value = serde_json::from_str(&stdout(&t)).unwrap();
        assert_eq!(
            tv["best_cost"].as_f64().unwrap().to_bits(),
            c.to_bits(),
            "seed {seed}"
        );
    }
}
