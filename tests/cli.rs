//! The command line from outside: bad input, determinism, the paper's table, atomic outputs.

mod common;
use common::*;

/// The non-empty lines of stderr (the GPU probe no longer prints lines of its own).
fn our_lines(err: &str) -> Vec<&str> {
    err.lines().filter(|l| !l.trim().is_empty()).collect()
}

fn assert_refused(args: &[&str]) {
    let o = run(args);
    let err = stderr(&o);
    assert!(!o.status.success(), "{args:?} was accepted");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    let lines = our_lines(&err);
    assert_eq!(lines.len(), 1, "{args:?}: want one line, got {err}");
    assert!(lines[0].starts_with("rise-pso: "), "{args:?}: {err}");
    assert!(stdout(&o).is_empty(), "{args:?} printed {}", stdout(&o));
}

#[test]
fn bad_input_is_one_line_and_nonzero() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let bad_toml = d("bad.toml", "[robot]\nmasses = [1.0, 2.0\n");
    let unknown = d("unknown.toml", "[robot]\nmass = [1.0, 2.0, 3.0]\n");
    let negative_mass = d("neg.toml", "[robot]\nmasses = [1.0, -2.0, 3.0]\n");
    let bad_gains = d("bad.csv", "ks,beta1,alpha2\n1,2,3\n4,five,6\n");
    let no_header = d("nohdr.csv", "1,2,3\n");
    let a_file = d("plain", "x");
    let under_file = format!("{a_file}/sub");
    let e = |rest: &[&str]| {
        let mut v = vec!["evaluate", "--backend", "cpu"];
        v.extend_from_slice(rest);
        v.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let t = |rest: &[&str]| {
        let mut v = vec!["tune", "--backend", "cpu", "--iterations", "2"];
        v.extend_from_slice(rest);
        v.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let cases: Vec<Vec<String>> = vec![
        e(&["--gains", "1,2"]),
        e(&["--gains", "1,2,3,4,5"]),
        e(&["--gains", "1,x,3"]),
        e(&["--gains", "nan,1,1"]),
        e(&["--gains", "1,inf,1"]),
        e(&[]),
        e(&["--gains", "1,1,1", "--dt", "0"]),
        e(&["--gains", "1,1,1", "--dt", "-0.001"]),
        e(&["--gains", "1,1,1", "--dt", "11"]),
        e(&["--gains", "1,1,1", "--dt", "nan"]),
        e(&["--gains", "1,1,1", "--dt", "0.003"]),
        e(&["--gains", "1,1,1", "--horizon", "0"]),
        e(&["--gains", "1,1,1", "--horizon", "-5"]),
        e(&["--gains", "1,1,1", "--horizon", "inf"]),
        e(&["--gains", "1,1,1", "--alpha1", "0"]),
        e(&["--gains", "1,1,1", "--alpha1", "-1"]),
        e(&["--gains", "1,1,1", "--alpha1", "NaN"]),
        e(&["--gains", "1,1,1", "--start", "sideways"]),
        e(&["--gains", "1,1,1", "--config", "/no/such/config.toml"]),
        e(&["--gains", "1,1,1", "--config", &bad_toml]),
        e(&["--gains", "1,1,1", "--config", &unknown]),
        e(&["--gains", "1,1,1", "--config", &negative_mass]),
        e(&["--gains-file", "/no/such/gains.csv"]),
        e(&["--gains-file", &bad_gains]),
        e(&["--gains-file", &no_header]),
        vec![
            "evaluate".into(),
            "--backend".into(),
            "quantum".into(),
            "--gains".into(),
            "1,1,1".into(),
        ],
        e(&["--gains", "1,1,1", "--precision", "f16"]),
        e(&["--gains", "1,1,1", "--precision", "double"]),
        t(&["--precision", "f16"]),
        t(&["--particles", "0"]),
        t(&["--particles", "99999999999"]),
        t(&["--particles", "-3"]),
        t(&["--iterations", "0"]),
        t(&["--seed", "-1"]),
        t(&["--seed", "123456789012345678901234567890"]),
        t(&["--lower", "1,2,3", "--upper", "0,0,0"]),
        t(&["--lower", "1,2"]),
        t(&["--upper", "1,2,3,4"]),
        t(&["--lower", "nan,0,0"]),
        t(&["--vmax", "0"]),
        t(&["--vmax", "-1"]),
        t(&["--format", "xml"]),
        vec![
            "simulate".into(),
            "--gains".into(),
            "1,1,1".into(),
            "--out".into(),
            under_file.clone(),
        ],
        vec![
            "paper".into(),
            "--backend".into(),
            "cpu".into(),
            "--out".into(),
            under_file.clone(),
        ],
        vec!["paper".into(), "--alpha1".into(), "0".into()],
        vec!["frobnicate".into()],
        vec![
            "bench".into(),
            "--backend".into(),
            "cpu".into(),
            "--particles".into(),
            "0".into(),
        ],
        vec![
            "bench".into(),
            "--backend".into(),
            "cpu".into(),
            "--steps".into(),
            "0".into(),
        ],
        vec![
            "bench".into(),
            "--backend".into(),
            "cpu".into(),
            "--repeat".into(),
            "0".into(),
        ],
        vec![
            "bench".into(),
            "--backend".into(),
            "cpu".into(),
            "--particles".into(),
            "1000000000".into(),
        ],
    ];
    for c in &cases {
        let args: Vec<&str> = c.iter().map(String::as_str).collect();
        assert_refused(&args);
    }
}

#[test]
fn evaluate_keeps_order_and_prints_inf_for_divergence() {
    let o = run(&[
        "evaluate",
        "--backend",
        "cpu",
        "--gains",
        "0.1,0.1,29.9",
        "--gains",
        "25.32,16.7,29.3",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines[0], "ks,beta1,alpha2,mrse");
    assert_eq!(lines[1], "0.1,0.1,29.9,inf");
    assert!(lines[2].starts_with("25.32,16.7,29.3,0.0468128687"));
}

#[test]
fn auto_backend_says_which_on_stderr() {
    let o = run(&["evaluate", "--gains", "1,1,1", "--horizon", "0.1"]);
    assert!(o.status.success());
    assert!(stderr(&o).contains("backend auto -> "), "{}", stderr(&o));
}

#[test]
fn paper_is_deterministic_and_no_worse_than_the_papers_gains() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("paper");
    let a = run(&[
        "paper",
        "--seed",
        "7",
        "--format",
        "json",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    let b = run(&[
        "paper",
        "--seed",
        "7",
        "--format",
        "json",
        "--backend",
        "cpu",
    ]);
    assert!(a.status.success(), "{}", stderr(&a));
    assert_eq!(a.stdout, b.stdout, "same seed, different bytes");
    // Table 3 byte for byte as cf139ba (before the real-arm features) printed it: every
    // feature off must leave the paper's arithmetic, and so its bits, as they were.
    let golden = std::fs::read(common::data("paper-seed7-cpu.json")).unwrap();
    assert!(
        a.stdout == golden,
        "paper --seed 7 --format json --backend cpu changed (see tests/data/paper-seed7-cpu.json)"
    );
    let v: serde_json::Value = serde_json::from_slice(&a.stdout).unwrap();
    assert_eq!(v["seed"], 7);
    assert_eq!(v["backend"], "cpu");
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for (row, start) in rows.iter().zip(["zero", "trajectory"]) {
        assert_eq!(row["start"], start);
        assert_eq!(row["alpha1"], 5.0);
        let best = row["best_cost"].as_f64().unwrap();
        let paper = row["paper_gains_cost"].as_f64().unwrap();
        assert!(
            best <= paper,
            "{start}: best {best} worse than the paper's gains {paper}"
        );
        let h = common::f64_array(&row["history"]);
        assert_eq!(h.len(), 50);
        assert!(h.windows(2).all(|w| w[1] <= w[0]));
        assert_eq!(*h.last().unwrap(), best);
        for k in ["ks", "beta1", "alpha2"] {
            let g = row[k].as_f64().unwrap();
            assert!((0.0..=30.0).contains(&g));
        }
    }
    // The files written with --out: complete, and no temporary left behind.
    let json = std::fs::read(out.join("paper.json")).unwrap();
    assert_eq!(json, a.stdout);
    for f in [
        "table3.csv",
        "history.csv",
        "table.txt",
        "trajectory-zero.csv",
        "trajectory-trajectory.csv",
        "fig3-history.png",
        "fig3-history.svg",
        "fig4-tracking-zero.png",
        "fig4-tracking-trajectory.svg",
        "fig5-errors-zero.png",
        "fig5-errors-trajectory.png",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");
    let hist = std::fs::read_to_string(out.join("history.csv")).unwrap();
    assert_eq!(hist.lines().count(), 51);
}

#[test]
fn tune_seeds_are_reproducible() {
    let args = |seed: &str| {
        run(&[
            "tune",
            "--backend",
            "cpu",
            "--particles",
            "8",
            "--iterations",
            "5",
            "--horizon",
            "1",
            "--start",
            "trajectory",
            "--seed",
            seed,
            "--format",
            "json",
        ])
    };
    let (a, b, c) = (args("1"), args("1"), args("2"));
    assert!(a.status.success(), "{}", stderr(&a));
    assert_eq!(a.stdout, b.stdout);
    assert_ne!(a.stdout, c.stdout);
}

#[test]
fn simulate_writes_a_trajectory() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&[
        "simulate",
        "--gains",
        "25.32,16.7,29.3",
        "--horizon",
        "1",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(dir.path().join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,q_1,q_2,q_3,q_des_1,q_des_2,q_des_3,e1_1,e1_2,e1_3,tau_1,tau_2,tau_3,qdot_1,qdot_2,qdot_3,qdot_des_1,qdot_des_2,qdot_des_3"
    );
    assert_eq!(lines.count(), 1001);
}

#[test]
fn default_config_loads_back_unchanged() {
    let o = run(&["config", "--print-default"]);
    assert!(o.status.success());
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("c.toml");
    std::fs::write(&p, &o.stdout).unwrap();
    let with = run(&[
        "evaluate",
        "--backend",
        "cpu",
        "--config",
        p.to_str().unwrap(),
        "--gains",
        "25.32,16.7,29.3",
    ]);
    let without = run(&["evaluate", "--backend", "cpu", "--gains", "25.32,16.7,29.3"]);
    assert!(with.status.success(), "{}", stderr(&with));
    assert_eq!(with.stdout, without.stdout);
}

#[test]
fn bench_reports_throughput_and_checks() {
    let o = run(&[
        "bench",
        "--backend",
        "cpu",
        "--particles",
        "100",
        "--steps",
        "50",
        "--check",
        "--format",
        "json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in [
        "backend",
        "adapter",
        "precision",
        "particles",
        "steps",
        "seconds",
        "particle_steps_per_second",
    ] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    assert_eq!(v["particles"], 100);
    assert_eq!(v["steps"], 50);
    assert_eq!(v["precision"], "f64");
    let rate = v["particle_steps_per_second"].as_f64().unwrap();
    let secs = v["seconds"].as_f64().unwrap();
    assert!(((rate * secs) - 5000.0).abs() < 1e-6 * 5000.0);
    // The CPU checked against itself is exact.
    assert_eq!(v["check"]["max_rel_diff"], 0.0);
    assert_eq!(v["check"]["verdict_mismatches"], 0);
}

#[test]
fn tune_reports_why_it_stopped() {
    let base = [
        "tune",
        "--backend",
        "cpu",
        "--particles",
        "6",
        "--iterations",
        "200",
        "--horizon",
        "0.2",
        "--format",
        "json",
    ];
    let mut stall = base.to_vec();
    stall.extend_from_slice(&["--stall-iterations", "3", "--stall-tolerance", "0.5"]);
    let o = run(&stall);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["stop"], "stall");
    assert!(v["history"].as_array().unwrap().len() < 200);
    let mut ring = base.to_vec();
    ring.extend_from_slice(&[
        "--topology",
        "ring",
        "--boundary",
        "reflect",
        "--inertia-end",
        "0.4",
    ]);
    let o = run(&ring);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["stop"], "iterations");
    assert_eq!(v["settings"]["pso"]["topology"], "ring");
    for bad in [
        &["--topology", "ring", "--neighbors", "0"][..],
        &["--topology", "star"][..],
        &["--boundary", "wrap"][..],
        &["--stall-iterations", "0"][..],
        &["--inertia-end", "nan"][..],
    ] {
        let mut a = base.to_vec();
        a.extend_from_slice(bad);
        assert_refused(&a);
    }
}

#[test]
fn tune_alpha1_as_a_fourth_gain() {
    let o = run(&[
        "tune",
        "--backend",
        "cpu",
        "--tune-alpha1",
        "--alpha1-bounds",
        "1,4",
        "--particles",
        "8",
        "--iterations",
        "4",
        "--horizon",
        "0.5",
        "--start",
        "trajectory",
        "--format",
        "json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let a1 = v["alpha1"].as_f64().unwrap();
    assert!((1.0..=4.0).contains(&a1), "{a1}");
    assert_eq!(v["settings"]["pso"]["lower"].as_array().unwrap().len(), 4);
    // The reported cost is that of the reported four gains.
    let g = &v["gains"];
    // In the law's order, α1 fourth (serde_json's map sorts them: read the text).
    assert!(
        stdout(&o).contains(&format!(
            "\"gains\":{{\"ks\":{},\"beta1\":{},\"alpha2\":{},\"alpha1\":{}}}",
            g["ks"], g["beta1"], g["alpha2"], g["alpha1"]
        )),
        "{}",
        stdout(&o)
    );
    assert_eq!(g["alpha1"], v["alpha1"]);
    let g = format!("{},{},{},{}", g["ks"], g["beta1"], g["alpha2"], a1);
    let e = run(&[
        "evaluate",
        "--backend",
        "cpu",
        "--horizon",
        "0.5",
        "--start",
        "trajectory",
        "--gains",
        &g,
    ]);
    let m = mrse_column(&stdout(&e).replace("ks,beta1,alpha2,alpha1,mrse", "ks,beta1,alpha2,mrse"));
    assert_eq!(m[0], v["best_cost"].as_f64().unwrap());
    for bad in [
        &["--alpha1-bounds", "4,1"][..],
        &["--alpha1-bounds", "1"][..],
        &["--alpha1-bounds", "nan,2"][..],
    ] {
        let mut a = vec![
            "tune",
            "--backend",
            "cpu",
            "--tune-alpha1",
            "--iterations",
            "2",
        ];
        a.extend_from_slice(bad);
        assert_refused(&a);
    }
}

/// A thread count the machine cannot sensibly run is refused at once, before any work.
#[test]
fn absurd_thread_counts_are_refused_at_once() {
    for n in ["100000", "1025", "0"] {
        let start = std::time::Instant::now();
        assert_refused(&[
            "evaluate",
            "--backend",
            "cpu",
            "--threads",
            n,
            "--gains",
            "1,2,3",
        ]);
        assert!(
            start.elapsed() < std::time::Duration::from_secs(5),
            "--threads {n}"
        );
    }
    let hw = std::thread::available_parallelism().map_or(1, |n| n.get());
    let over = (4 * hw + 1).to_string();
    assert_refused(&[
        "evaluate",
        "--backend",
        "cpu",
        "--threads",
        &over,
        "--gains",
        "1,2,3",
    ]);
    let ok = (4 * hw).min(1024).to_string();
    let o = run(&[
        "evaluate",
        "--backend",
        "cpu",
        "--threads",
        &ok,
        "--gains",
        "1,2,3",
        "--horizon",
        "0.1",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// `[scenario.desired] file`: the paper's q_d sampled every 1 ms gives the sinusoid's MRSE
/// (to 1e-6 relative); the file is found next to the config from any directory; a bad file is
/// refused with one line.
#[test]
fn a_trajectory_file_tracks_like_the_sinusoid_it_samples() {
    let dir = tempfile::tempdir().unwrap();
    let mut csv = String::from("t,q1,q2,q3\n");
    for i in 0..=10_000 {
        let t = i as f64 * 1e-3;
        let (a, b, c) = (t.sin(), t.cos(), (t + std::f64::consts::FRAC_PI_3).sin());
        csv += &format!("{t},{a},{b},{c}\n");
    }
    std::fs::write(dir.path().join("traj.csv"), &csv).unwrap();
    let cfg = dir.path().join("cfg.toml");
    std::fs::write(&cfg, "[scenario.desired]\nfile = \"traj.csv\"\n").unwrap();
    let mrse = |args: &[&str]| {
        let mut o = bin();
        o.current_dir(env!("CARGO_MANIFEST_DIR"));
        let o = o
            .args(["evaluate", "--backend", "cpu", "--gains", "25.32,16.7,29.3"])
            .args(args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        let out = stdout(&o);
        let last = out.lines().nth(1).unwrap().rsplit(',').next().unwrap();
        last.parse::<f64>().unwrap()
    };
    for start in ["zero", "trajectory"] {
        let sine = mrse(&["--start", start]);
        let file = mrse(&["--start", start, "--config", cfg.to_str().unwrap()]);
        assert!(
            ((file - sine) / sine).abs() < 1e-6,
            "start {start}: file {file} vs sinusoid {sine}"
        );
    }

    // A time going back, and a file that ends before the horizon.
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        dir.path().join("back.csv"),
        "t,q1,q2,q3\n0,0,0,0\n1,0,0,0\n0.5,0,0,0\n2,0,0,0\n",
    )
    .unwrap();
    std::fs::write(&bad, "[scenario.desired]\nfile = \"back.csv\"\n").unwrap();
    let args = [
        "evaluate",
        "--backend",
        "cpu",
        "--gains",
        "1,1,1",
        "--config",
        bad.to_str().unwrap(),
    ];
    assert_refused(&args);
    let err = stderr(&run(&args));
    assert!(err.contains("back.csv: line 4"), "{err}");
    let mut args = args.to_vec();
    args[6] = cfg.to_str().unwrap();
    args.extend(["--horizon", "12"]);
    assert_refused(&args);
    let err = stderr(&run(&args));
    assert!(err.contains("traj.csv covers t = 0 .. 10 s"), "{err}");
}

/// `--backend cpu --precision f32`: the shader's arithmetic on the CPU, close to the f64
/// reference; f64 stays the CPU's default; tune in f32 reports the f64 cost of its gains.
#[test]
fn cpu_precision_f32_runs_and_f64_stays_the_default() {
    let gains = "10,12,14";
    let eval = |extra: &[&str]| -> f64 {
        let mut args = vec!["evaluate", "--backend", "cpu", "--gains", gains];
        args.extend_from_slice(extra);
        let o = run(&args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        let out = stdout(&o);
        let last = out.lines().last().unwrap();
        last.rsplit(',').next().unwrap().parse().unwrap()
    };
    let f64_default = eval(&[]);
    assert_eq!(f64_default, eval(&["--precision", "f64"]));
    let f32_cost = eval(&["--precision", "f32"]);
    assert_ne!(f32_cost, f64_default);
    assert!(((f32_cost - f64_default) / f64_default).abs() < 1e-3);
    let v = run_json(&[
        "tune",
        "--backend",
        "cpu",
        "--precision",
        "f32",
        "--particles",
        "8",
        "--iterations",
        "3",
        "--horizon",
        "1",
        "--format",
        "json",
    ]);
    assert_eq!(v["precision"], "f32");
    assert!(v["best_cost_f64"].as_f64().unwrap().is_finite());
    let v = run_json(&[
        "tune",
        "--backend",
        "cpu",
        "--particles",
        "8",
        "--iterations",
        "3",
        "--horizon",
        "1",
        "--format",
        "json",
    ]);
    assert_eq!(v["precision"], "f64");
}
