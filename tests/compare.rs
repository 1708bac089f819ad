//! `compare` from outside: reproducible to the byte, each controller's runs equal to separate
//! tunes, bad input refused before any work.

mod common;
use common::*;

use std::path::Path;

/// Short runs: 2 s, 10 particles, 8 iterations, on the CPU reference.
const SMALL: &[&str] = &[
    "--backend",
    "cpu",
    "--horizon",
    "2",
    "--particles",
    "10",
    "--iterations",
    "8",
];

fn compare_args<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec!["--quiet", "compare", "--format", "json"];
    a.extend_from_slice(SMALL);
    a.extend_from_slice(extra);
    a
}

fn read(dir: &Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{}/{name}: {e}", dir.display()))
}

/// Every controller, with held-out plants, twice with the same seed: the same bytes on stdout
/// and in every file, and the files say what the brief says they hold.
#[test]
fn compare_is_reproducible_and_complete() {
    let tmp = tempfile::tempdir().unwrap();
    let held = tmp.path().join("held.toml");
    std::fs::write(&held, "[sample]\ncount = 3\nseed = 77\nmass = 0.2\n").unwrap();
    let held = held.to_str().unwrap();
    let dirs = [tmp.path().join("a"), tmp.path().join("b")];
    let outs: Vec<Vec<u8>> = dirs
        .iter()
        .map(|d| {
            let args = compare_args(&[
                "--runs",
                "2",
                "--seed",
                "3",
                "--start",
                "trajectory",
                "--test",
                held,
                "--out",
                d.to_str().unwrap(),
            ]);
            let o = run(&args);
            assert!(o.status.success(), "{args:?}: {}", stderr(&o));
            o.stdout
        })
        .collect();
    assert_eq!(outs[0], outs[1], "stdout differs between two equal runs");
    let kinds = ["rise", "smc-sat", "smc", "pd"];
    let mut files = vec![
        "compare.json".to_string(),
        "compare.csv".to_string(),
        "compare.txt".to_string(),
    ];
    for stem in ["fig-torque", "fig-mrse-tv"] {
        files.push(format!("{stem}.svg"));
        files.push(format!("{stem}.png"));
    }
    files.extend(kinds.iter().map(|k| format!("tau-{k}.csv")));
    for f in &files {
        assert_eq!(read(&dirs[0], f), read(&dirs[1], f), "{f} differs");
    }
    // No temporary file is left behind.
    let names: Vec<String> = std::fs::read_dir(&dirs[0])
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(names.len(), files.len(), "{names:?}");

    // stdout is compare.json.
    assert_eq!(outs[0], read(&dirs[0], "compare.json"));
    let j: serde_json::Value = serde_json::from_slice(&outs[0]).unwrap();
    assert_eq!(j["controllers"], serde_json::json!(kinds));
    assert_eq!(j["runs"], 2);
    for (k, name) in j["kinds"].as_array().unwrap().iter().zip(kinds) {
        assert_eq!(k["controller"], name);
        let runs = k["runs"].as_array().unwrap();
        assert_eq!(runs.len(), 2);
        assert_eq!(runs[1]["seed"], 4);
        let names: Vec<&str> = k["gain_names"]
            .as_array()
            .unwrap()
            .iter()
            .map(|n| n.as_str().unwrap())
            .collect();
        let gains: Vec<&String> = runs[0]["gains"].as_object().unwrap().keys().collect();
        assert_eq!(gains.len(), names.len());
        for r in runs {
            assert_eq!(r["test"].as_array().unwrap().len(), 3);
            assert!(r["metrics"]["tv_tau"].as_f64().unwrap() > 0.0);
        }
        let s = &k["summary"];
        assert_eq!(s["test"]["pairs"], 6);
        let best = s["best_run"].as_u64().unwrap() as usize;
        assert_eq!(k["best_gains"], runs[best]["gains"]);
        assert_eq!(s["cost_best"], runs[best]["cost"]);
        assert_eq!(k["settings"]["pso"]["lower"], k["lower"]);
    }
    // One CSV row per controller and run; the best runs' torque at every sample 0..N.
    let csv = String::from_utf8(read(&dirs[0], "compare.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 4 * 2);
    assert!(csv.starts_with(
        "controller,run,seed,ks,beta1,alpha2,lambda,k,eta,phi,kp,kd,cost,mrse,rms_tau,peak_tau,tv_tau,max_e,test_mrse_mean,test_mrse_worst,test_diverged\n"
    ));
    let tau = String::from_utf8(read(&dirs[0], "tau-smc.csv")).unwrap();
    assert_eq!(tau.lines().next(), Some("t,tau_1,tau_2,tau_3"));
    assert_eq!(tau.lines().count(), 1 + 2001);
}

/// `compare --controllers rise,smc,pd --runs 3` is three lone tunes per controller, bit for
/// bit: best cost, gains, history, and the best gains' metrics on the nominal arm.
#[test]
fn compare_equals_separate_tunes() {
    let args = compare_args(&["--runs", "3", "--seed", "5", "--controllers", "rise,smc,pd"]);
    let c = run_json(&args);
    let kinds = c["kinds"].as_array().unwrap();
    assert_eq!(kinds.len(), 3);
    for k in kinds {
        let kind = k["controller"].as_str().unwrap();
        for (i, r) in k["runs"].as_array().unwrap().iter().enumerate() {
            let seed = (5 + i).to_string();
            let mut t = vec![
                "--quiet",
                "tune",
                "--controller",
                kind,
                "--seed",
                &seed,
                "--format",
                "json",
            ];
            t.extend_from_slice(SMALL);
            let tune = run_json(&t);
            let bits = |v: &serde_json::Value| v.as_f64().unwrap().to_bits();
            assert_eq!(bits(&r["cost"]), bits(&tune["best_cost"]), "{kind} run {i}");
            assert_eq!(r["history"], tune["history"], "{kind} run {i}");
            let gains = r["gains"].as_object().unwrap();
            for (name, v) in gains {
                let want = &tune["gains"][name.as_str()];
                assert_eq!(bits(v), bits(want), "{kind} run {i} {name}");
            }
            assert_eq!(r["metrics"], tune["metrics"], "{kind} run {i}");
        }
    }
}

/// Bad input: one line on stderr, a non-zero exit, nothing on stdout, and no output folder.
#[test]
fn bad_input_is_refused_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (
            &["--controllers", "rise,sliding"],
            "unknown controller 'sliding'",
        ),
        (&["--controllers", ""], "empty entry"),
        (&["--controllers", "rise,,pd"], "empty entry"),
        (&["--controllers", "smc,pd,smc"], "'smc' is given twice"),
        (&["--runs", "0"], "--runs must be"),
        (&["--controller", "pd"], "--controller is for one kind"),
        (&["--lower", "0,0,0"], "its own box"),
        (
            &["--test", "/no/such/held-out.toml"],
            "no/such/held-out.toml",
        ),
        (&["--particles", "0"], "particles"),
    ];
    for (k, (extra, says)) in cases.iter().enumerate() {
        let out = tmp.path().join(format!("out{k}"));
        let mut args = compare_args(extra);
        args.extend(["--out", out.to_str().unwrap()]);
        let o = run(&args);
        let err = stderr(&o);
        assert!(!o.status.success(), "{extra:?} was accepted");
        assert!(!err.contains("panicked"), "{extra:?} panicked: {err}");
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{extra:?}: want one line, got {err}");
        assert!(lines[0].starts_with("rise-pso: "), "{extra:?}: {err}");
        assert!(lines[0].contains(says), "{extra:?}: want '{says}' in {err}");
        assert!(stdout(&o).is_empty(), "{extra:?} printed {}", stdout(&o));
        assert!(!out.exists(), "{extra:?} created {}", out.display());
    }
}

/// `anti_windup = "conditional"` holds RISE's integral ν; the other laws have none, so under
/// `compare` (one controller section for every law) it is RISE's alone, on the paper's arm and
/// on a URDF robot alike: the other laws run, and equal their runs without it.
#[test]
fn anti_windup_is_rises_alone_on_every_robot() {
    let tmp = tempfile::tempdir().unwrap();
    let urdf = data("urdf/paper_arm.urdf");
    let robots = [String::new(), format!("[robot]\nurdf = {:?}\n", urdf)];
    for (i, robot) in robots.iter().enumerate() {
        let cfg = |aw: &str, name: &str| {
            let p = tmp.path().join(format!("{name}-{i}.toml"));
            std::fs::write(
                &p,
                format!("{robot}[controller]\ntorque_limit = [20.0, 20.0, 20.0]\nanti_windup = \"{aw}\"\n"),
            )
            .unwrap();
            p.to_str().unwrap().to_string()
        };
        let (on, off) = (cfg("conditional", "on"), cfg("none", "off"));
        let args = compare_args(&["--runs", "1", "--controllers", "rise,pd", "--config", &on]);
        let o = run(&args);
        assert!(o.status.success(), "robot {i}: {}", stderr(&o));
        for (kind, gains) in [("pd", "40,8"), ("smc", "8,20,0.5")] {
            let eval = |c: &str| {
                let o = run(&[
                    "evaluate",
                    "--backend",
                    "cpu",
                    "--horizon",
                    "2",
                    "--config",
                    c,
                    "--controller",
                    kind,
                    "--gains",
                    gains,
                    "--metrics",
                ]);
                assert!(o.status.success(), "robot {i}, {kind}: {}", stderr(&o));
                stdout(&o)
            };
            assert_eq!(eval(&on), eval(&off), "robot {i}, {kind}");
        }
    }
}
