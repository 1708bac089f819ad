//! `export`'s bad input: each refused in one line with a non-zero exit, and nothing written.

mod common;
use common::*;

use std::path::Path;

fn tune_into(dir: &Path, name: &str, config: &str) -> String {
    let cfg = dir.join(format!("{name}.toml"));
    std::fs::write(&cfg, config).unwrap();
    let o = run(&[
        "tune",
        "--config",
        cfg.to_str().unwrap(),
        "--format",
        "json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let p = dir.join(format!("{name}.json"));
    std::fs::write(&p, &o.stdout).unwrap();
    p.to_str().unwrap().to_string()
}

/// Runs `export` and checks a one-line refusal containing `want`, and that `out` is absent.
fn refused(args: &[&str], want: &str, out: &Path) {
    let mut a = vec!["export"];
    a.extend_from_slice(args);
    let o = run(&a);
    let e = stderr(&o);
    assert!(!o.status.success(), "{args:?} succeeded");
    assert!(e.contains(want), "{args:?}: {e}");
    assert_eq!(e.trim().lines().count(), 1, "{args:?}: {e}");
    assert!(!e.contains("panicked"), "{e}");
    assert!(!out.exists(), "{args:?} wrote {}", out.display());
}

#[test]
fn export_refuses_bad_input_in_one_line_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let out = d.join("out.txt");
    let o = out.to_str().unwrap();
    let pso = "[pso]\nparticles = 4\niterations = 1\n";
    let rise = tune_into(
        d,
        "rise",
        &format!("[scenario]\nhorizon = 0.1\n[controller]\nsample_period = 0.002\n{pso}"),
    );
    let continuous = tune_into(d, "cont", &format!("[scenario]\nhorizon = 0.1\n{pso}"));
    let mjcf = data("mjcf/panda_nohand.xml");
    let setpoint = tune_into(
        d,
        "held",
        &format!(
            "[robot]\nmjcf = {mjcf:?}\n[scenario]\nhorizon = 0.1\ndt = 0.002\n[controller]\nkind = \"pd\"\nper_joint = true\n\
             sample_period = 0.002\nhold = \"setpoint\"\n{pso}"
        ),
    );
    std::fs::write(d.join("not.json"), "{\"seed\": 3, \"gains\": {}}").unwrap();
    std::fs::write(d.join("text.json"), "ks = 1").unwrap();
    let bad_mjcf = d.join("bad.xml");
    std::fs::write(
        &bad_mjcf,
        std::fs::read_to_string(&mjcf)
            .unwrap()
            .replace("joint=\"joint7\"", "joint=\"joint8\""),
    )
    .unwrap();
    let not = d.join("not.json");
    let text = d.join("text.json");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec![not.to_str().unwrap(), "--format", "c"],
            "is not a tune result",
        ),
        (vec![text.to_str().unwrap(), "--format", "c"], "not JSON"),
        (vec!["missing.json", "--format", "c"], "cannot read"),
        (vec![&rise, "--format", "urdf"], "unknown export format"),
        (vec![&rise, "--format", "ros2-control"], "export it as c"),
        (vec![&rise, "--format", "mjcf"], "export it as c"),
        (vec![&continuous, "--format", "c"], "continuously"),
        (vec![&setpoint, "--format", "c"], "held the setpoint"),
        (
            vec![&setpoint, "--format", "ros2-control"],
            "held the setpoint",
        ),
        (
            vec![
                &setpoint,
                "--format",
                "mjcf",
                "--mjcf",
                bad_mjcf.to_str().unwrap(),
            ],
            "names joint 'joint8'",
        ),
    ];
    for (args, want) in &cases {
        let mut a = args.clone();
        a.extend(["--out", o]);
        refused(&a, want, &out);
    }
    // The paper's arm has no MJCF.
    let pd = tune_into(
        d,
        "pd",
        &format!(
            "[scenario]\nhorizon = 0.1\n[controller]\nkind = \"pd\"\nsample_period = 0.002\n{pso}"
        ),
    );
    refused(
        &[&pd, "--format", "mjcf", "--out", o],
        "the paper's arm is the paper's closed form",
        &out,
    );
    // An existing output without --force: refused, and left as it was.
    std::fs::write(&out, "mine").unwrap();
    let e = run(&["export", &pd, "--format", "c", "--out", o]);
    assert!(!e.status.success() && stderr(&e).contains("exists: give --force"));
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "mine");
    let e = run(&["export", &pd, "--format", "c", "--out", o, "--force"]);
    assert!(e.status.success(), "{}", stderr(&e));
    assert!(std::fs::read_to_string(&out)
        .unwrap()
        .contains("rise_pso_step"));
    // tune --export refuses before the PSO runs: no JSON on stdout, no file.
    let cfg = d.join("rise.toml");
    let x = d.join("x.yaml");
    let t = run(&[
        "tune",
        "--config",
        cfg.to_str().unwrap(),
        "--format",
        "json",
        "--export",
        "ros2-control",
        "--export-out",
        x.to_str().unwrap(),
    ]);
    assert!(!t.status.success() && t.stdout.is_empty(), "{}", stderr(&t));
    assert!(!x.exists());
}

#[test]
fn tune_export_writes_beside_the_json() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("pd.toml");
    std::fs::write(
        &cfg,
        "[scenario]\nhorizon = 0.1\n[controller]\nkind = \"pd\"\nsample_period = 0.002\n[pso]\nparticles = 4\niterations = 1\n",
    )
    .unwrap();
    let h = tmp.path().join("pd.h");
    let t = run(&[
        "tune",
        "--config",
        cfg.to_str().unwrap(),
        "--format",
        "json",
        "--export",
        "c",
        "--export-out",
        h.to_str().unwrap(),
    ]);
    assert!(t.status.success(), "{}", stderr(&t));
    let json = tmp.path().join("pd.json");
    std::fs::write(&json, &t.stdout).unwrap();
    let e = run(&["export", json.to_str().unwrap(), "--format", "c"]);
    assert!(e.status.success(), "{}", stderr(&e));
    // The same law as `export` of the same JSON writes (but the comment naming the source).
    let body = |s: &str| s.split_once("*/").unwrap().1.to_string();
    assert_eq!(
        body(&std::fs::read_to_string(&h).unwrap()),
        body(&stdout(&e))
    );
}

#[test]
fn a_compare_results_best_exports_by_controller() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("c.toml");
    std::fs::write(
        &cfg,
        "[scenario]\nhorizon = 0.1\n[controller]\nsample_period = 0.002\n[pso]\nparticles = 4\niterations = 1\n",
    )
    .unwrap();
    let c = run(&[
        "compare",
        "--config",
        cfg.to_str().unwrap(),
        "--controllers",
        "pd,smc",
        "--runs",
        "1",
        "--format",
        "json",
    ]);
    assert!(c.status.success(), "{}", stderr(&c));
    let path = tmp.path().join("compare.json");
    std::fs::write(&path, &c.stdout).unwrap();
    let json: serde_json::Value = serde_json::from_slice(&c.stdout).unwrap();
    let p = path.to_str().unwrap();
    let e = run(&["export", p, "--format", "c", "--controller", "pd"]);
    assert!(e.status.success(), "{}", stderr(&e));
    // The header holds the compare's best PD gains.
    let pd = json["kinds"]
        .as_array()
        .unwrap()
        .iter()
        .find(|k| k["controller"] == "pd")
        .unwrap();
    let kp = pd["best_gains"]["kp"].as_f64().unwrap();
    assert!(
        stdout(&e).contains(&format!("rise_pso_kp_[RISE_PSO_N] = {{{kp:?}")),
        "{}",
        stdout(&e)
    );
    for (args, want) in [
        (vec![p, "--format", "c"], "give --controller (pd, smc)"),
        (
            vec![p, "--format", "c", "--controller", "rise"],
            "compares pd, smc, not rise",
        ),
    ] {
        let mut a = vec!["export"];
        a.extend(args);
        let o = run(&a);
        assert!(
            !o.status.success() && stderr(&o).contains(want),
            "{}",
            stderr(&o)
        );
    }
}

/// A study's folder (or its study.json) exports its best finished run: the same law as the
/// lone tune of that run's seed, which the study's runs are. Refused in one line: a folder
/// that holds no study, runs made with other settings.
#[test]
fn a_studys_best_run_exports_as_its_lone_tune() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let cfg = d.join("s.toml");
    std::fs::write(
        &cfg,
        format!(
            "[robot]\nurdf = {:?}\n[scenario]\nhorizon = 0.2\n[controller]\nkind = \"pd\"\nsample_period = 0.002\nper_joint = true\n[pso]\nparticles = 6\niterations = 3\n",
            data("urdf/paper_arm.urdf")
        ),
    )
    .unwrap();
    let (cfg, out) = (cfg.to_str().unwrap(), d.join("study"));
    let o = run(&[
        "--quiet",
        "study",
        "--config",
        cfg,
        "--runs",
        "4",
        "--seed",
        "11",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The best run, read here from runs.jsonl: least cost, the first on a tie.
    let runs: Vec<serde_json::Value> = std::fs::read_to_string(out.join("runs.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(runs.len(), 4);
    let cost = |r: &serde_json::Value| r["best_cost"].as_f64().unwrap_or(f64::INFINITY);
    let best = runs
        .iter()
        .fold(&runs[0], |b, r| if cost(r) < cost(b) { r } else { b });
    let seed = best["seed"].as_u64().unwrap().to_string();
    let t = run(&["tune", "--config", cfg, "--seed", &seed, "--format", "json"]);
    assert!(t.status.success(), "{}", stderr(&t));
    let tuned = d.join("t.json");
    std::fs::write(&tuned, &t.stdout).unwrap();
    // The provenance line names the input; the rest is the law.
    let law = |input: &Path, format: &str| {
        let o = run(&["export", input.to_str().unwrap(), "--format", format]);
        assert!(o.status.success(), "{}: {}", input.display(), stderr(&o));
        let text = stdout(&o);
        let first = text.lines().next().unwrap().to_string();
        let rest: Vec<String> = text.lines().skip(1).map(str::to_string).collect();
        (first, rest)
    };
    for format in ["c", "ros2-control", "mjcf"] {
        let (lone_first, lone) = law(&tuned, format);
        let (first, from_dir) = law(&out, format);
        let (_, from_file) = law(&out.join("study.json"), format);
        assert_eq!(from_dir, lone, "{format}");
        assert_eq!(from_file, lone, "{format}");
        assert!(lone_first.contains("t.json"), "{lone_first}");
        let run_no = best["run"].as_u64().unwrap();
        assert!(
            first.contains(&format!(
                "run {run_no} (seed {seed}), the best of 4 finished"
            )),
            "{format}: {first}"
        );
    }

    let none = d.join("empty");
    std::fs::create_dir(&none).unwrap();
    let written = d.join("never.h");
    let w = written.to_str().unwrap();
    refused(
        &[none.to_str().unwrap(), "--format", "c", "--out", w],
        "study.json: cannot read it",
        &written,
    );
    refused(
        &[
            out.join("summary.json").to_str().unwrap(),
            "--format",
            "c",
            "--out",
            w,
        ],
        "is a study's summary, without the settings: export the study's folder",
        &written,
    );
    // A run of other settings in the folder.
    let other = d.join("other");
    std::fs::create_dir(&other).unwrap();
    std::fs::copy(out.join("study.json"), other.join("study.json")).unwrap();
    let lines = std::fs::read_to_string(out.join("runs.jsonl")).unwrap();
    let fp = runs[0]["fingerprint"].as_str().unwrap();
    std::fs::write(
        other.join("runs.jsonl"),
        lines.replacen(fp, "0000000000000000", 1),
    )
    .unwrap();
    refused(
        &[other.to_str().unwrap(), "--format", "c", "--out", w],
        "run 0 has fingerprint 0000000000000000",
        &written,
    );
}
