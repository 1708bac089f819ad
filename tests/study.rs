//! `study` and `merge` from outside: equal to separate tunes, resumable after SIGKILL, shardable.

mod common;
use common::*;

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

const SMALL: &[&str] = &[
    "--backend",
    "cpu",
    "--particles",
    "8",
    "--iterations",
    "6",
    "--horizon",
    "0.5",
    "--start",
    "trajectory",
];

fn json(o: &std::process::Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", stderr(o));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn study_equals_separate_tunes() {
    let mut args = vec![
        "study",
        "--runs",
        "30",
        "--seed",
        "100",
        "--runs-per-batch",
        "7",
        "--format",
        "json",
    ];
    args.extend_from_slice(SMALL);
    let s = json(&run(&args));
    let results = s["results"].as_array().unwrap();
    assert_eq!(results.len(), 30);
    for (i, r) in results.iter().enumerate() {
        let seed = (100 + i).to_string();
        let mut t = vec!["tune", "--seed", &seed, "--format", "json"];
        t.extend_from_slice(SMALL);
        let tune = json(&run(&t));
        assert_eq!(r["run"], i);
        assert_eq!(r["best_cost"], tune["best_cost"], "run {i}");
        assert_eq!(r["history"], tune["history"], "run {i}");
        assert_eq!(r["best"][0], tune["gains"]["ks"]);
        assert_eq!(r["best"][1], tune["gains"]["beta1"]);
        assert_eq!(r["best"][2], tune["gains"]["alpha2"]);
    }
    // The summary is over those runs.
    let mut finals: Vec<f64> = results
        .iter()
        .map(|r| r["best_cost"].as_f64().unwrap())
        .collect();
    finals.sort_by(f64::total_cmp);
    assert_eq!(s["best"].as_f64().unwrap(), finals[0]);
    assert_eq!(s["worst"].as_f64().unwrap(), finals[29]);
    assert_eq!(s["median_history"].as_array().unwrap().len(), 6);
}

/// The resumable study of the kill test: 12 runs in waves of 2, writing into `dir`.
fn study_args(dir: &Path) -> Vec<String> {
    let d = dir.to_str().unwrap();
    [
        "study",
        "--runs",
        "12",
        "--runs-per-batch",
        "2",
        "--out",
        d,
        "--format",
        "json",
        "--backend",
        "cpu",
        "--particles",
        "20",
        "--iterations",
        "20",
        "--horizon",
        "2",
        "--start",
        "trajectory",
    ]
    .iter()
    .map(|a| a.to_string())
    .collect()
}

fn study_in(dir: &Path, extra: &[&str]) -> std::process::Output {
    bin().args(study_args(dir)).args(extra).output().unwrap()
}

#[test]
fn killed_study_resumes_to_the_same_summary() {
    let tmp = tempfile::tempdir().unwrap();
    let whole = tmp.path().join("whole");
    let cut = tmp.path().join("cut");
    assert!(study_in(&whole, &[]).status.success());

    // Start the same study, SIGKILL it once some runs are on disk.
    let mut child = bin()
        .args(study_args(&cut))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let lines = |p: &Path| {
        std::fs::read_to_string(p.join("runs.jsonl"))
            .map(|t| t.lines().count())
            .unwrap_or(0)
    };
    while lines(&cut) < 2 && t0.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let kept = lines(&cut);
    assert!(
        (2..12).contains(&kept),
        "killed after {kept} runs: not partway"
    );
    assert!(!cut.join("summary.json").exists());

    // Without --resume the directory is refused and left alone.
    let before = std::fs::read(cut.join("runs.jsonl")).unwrap();
    let o = study_in(&cut, &[]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--resume"), "{}", stderr(&o));
    assert_eq!(std::fs::read(cut.join("runs.jsonl")).unwrap(), before);

    assert!(study_in(&cut, &["--resume"]).status.success());
    assert_eq!(
        std::fs::read_to_string(whole.join("summary.json")).unwrap(),
        std::fs::read_to_string(cut.join("summary.json")).unwrap()
    );
    assert_eq!(lines(&cut), 12);
}

#[test]
fn shards_merge_to_the_unsharded_study() {
    let tmp = tempfile::tempdir().unwrap();
    let mut base = vec!["study", "--runs", "9", "--format", "json"];
    base.extend_from_slice(SMALL);
    let whole = run(&base);
    assert!(whole.status.success());
    let mut dirs = Vec::new();
    for i in 0..3 {
        let d = tmp.path().join(format!("s{i}"));
        let shard = format!("{i}/3");
        let mut a = base.clone();
        let ds = d.to_str().unwrap().to_string();
        a.extend_from_slice(&["--shard", &shard, "--out", &ds]);
        let o = run(&a);
        assert!(o.status.success(), "{}", stderr(&o));
        dirs.push(ds);
    }
    let mut m = vec!["merge", "--format", "json"];
    m.extend(dirs.iter().map(String::as_str));
    let merged = run(&m);
    assert!(merged.status.success(), "{}", stderr(&merged));
    assert_eq!(stdout(&merged), stdout(&whole));

    // The shard can come from Slurm's variables: task 11 of --array=10-12 is shard 1 of 3.
    let slurm = bin()
        .args(&base)
        .env("SLURM_ARRAY_TASK_ID", "11")
        .env("SLURM_ARRAY_TASK_MIN", "10")
        .env("SLURM_ARRAY_TASK_MAX", "12")
        .env("SLURM_ARRAY_TASK_COUNT", "3")
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&slurm.stdout).unwrap();
    let runs: Vec<u64> = v["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["run"].as_u64().unwrap())
        .collect();
    assert_eq!(runs, vec![1, 4, 7]);
}

#[test]
fn bad_study_input_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("a");
    let ds = d.to_str().unwrap();
    let mut first = vec!["study", "--runs", "2", "--out", ds];
    first.extend_from_slice(SMALL);
    assert!(run(&first).status.success());
    let before = std::fs::read(d.join("runs.jsonl")).unwrap();
    let cases: Vec<Vec<&str>> = vec![
        vec!["study", "--runs", "0", "--backend", "cpu"],
        vec!["study", "--runs", "3", "--shard", "3/3", "--backend", "cpu"],
        vec!["study", "--runs", "3", "--shard", "x", "--backend", "cpu"],
        vec![
            "study",
            "--runs",
            "3",
            "--runs-per-batch",
            "0",
            "--backend",
            "cpu",
        ],
        // A resume directory from a different configuration (other seed).
        [
            &[
                "study", "--runs", "2", "--seed", "99", "--resume", "--out", ds,
            ][..],
            SMALL,
        ]
        .concat(),
        vec!["merge", "/no/such/dir"],
        vec![
            "study",
            "--runs",
            "2",
            "--backend",
            "cpu",
            "--sweep",
            "alpha=1,2",
        ],
        vec![
            "study",
            "--runs",
            "2",
            "--backend",
            "cpu",
            "--sweep",
            "alpha1=1,,2",
        ],
        vec![
            "study",
            "--runs",
            "2",
            "--backend",
            "cpu",
            "--sweep",
            "start=up",
        ],
        vec![
            "study",
            "--runs",
            "2",
            "--backend",
            "cpu",
            "--sweep",
            "alpha1=-1",
        ],
        vec![
            "study",
            "--runs",
            "2",
            "--backend",
            "cpu",
            "--sweep",
            "dt=1,1",
            "--sweep",
            "dt=2",
        ],
    ];
    for c in &cases {
        let o = run(c);
        assert!(!o.status.success(), "{c:?} accepted");
        let err = stderr(&o);
        assert!(!err.contains("panicked"), "{err}");
        assert_eq!(
            err.lines().filter(|l| l.starts_with("rise-pso: ")).count(),
            1,
            "{c:?}: {err}"
        );
    }
    assert_eq!(
        std::fs::read(d.join("runs.jsonl")).unwrap(),
        before,
        "DIR was changed"
    );
}

#[test]
fn sweep_points_are_plain_studies() {
    let mut args = vec![
        "study",
        "--runs",
        "3",
        "--format",
        "json",
        "--sweep",
        "alpha1=1,5",
        "--sweep",
        "start=zero,trajectory",
    ];
    args.extend_from_slice(&[
        "--backend",
        "cpu",
        "--particles",
        "8",
        "--iterations",
        "4",
        "--horizon",
        "0.5",
    ]);
    let v = json(&run(&args));
    let points = v.as_array().unwrap();
    assert_eq!(points.len(), 4);
    let p = &points[3];
    assert_eq!(p["point"]["alpha1"], "5");
    assert_eq!(p["point"]["start"], "trajectory");
    let plain = json(&run(&[
        "study",
        "--runs",
        "3",
        "--format",
        "json",
        "--alpha1",
        "5",
        "--start",
        "trajectory",
        "--backend",
        "cpu",
        "--particles",
        "8",
        "--iterations",
        "4",
        "--horizon",
        "0.5",
    ]));
    assert_eq!(p["summary"]["results"], plain["results"]);
}

#[test]
fn a_sweep_of_another_controller_names_its_gains_in_the_tradeoff() {
    // PD has two gains: the trade-off table used to index a third and panic.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep");
    let o = common::run(&[
        "study",
        "--backend",
        "cpu",
        "--controller",
        "pd",
        "--runs",
        "1",
        "--particles",
        "4",
        "--iterations",
        "1",
        "--horizon",
        "0.2",
        "--sweep",
        "alpha1=3,4",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let csv = std::fs::read_to_string(out.join("tradeoff.csv")).unwrap();
    assert!(csv.starts_with("point,run,kp,kd,cost,mrse"), "{csv}");
    assert_eq!(csv.lines().count(), 3);
}
