//! Shards as a Slurm array runs them, from outside: the shard from the array's variables, one
//! shared `--out`, `merge DIR` that refuses anything but the runs 0..R−1 of one study, the lock
//! against a shard started twice, and SIGTERM keeping the finished runs for `--resume`.
//! (tests/slurm/run.sh does the same on a real Slurm.)

mod common;
use common::*;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const STUDY: &[&str] = &[
    "study",
    "--runs",
    "6",
    "--backend",
    "cpu",
    "--particles",
    "6",
    "--iterations",
    "4",
    "--horizon",
    "0.5",
    "--format",
    "json",
];

fn study(out: &Path, extra: &[&str], env: &[(&str, &str)]) -> std::process::Output {
    let mut c = bin();
    c.args(STUDY)
        .args(["--out", out.to_str().unwrap()])
        .args(extra);
    for (k, v) in env {
        c.env(format!("SLURM_ARRAY_TASK_{k}"), v);
    }
    c.output().unwrap()
}

/// Every file under `dir` with its bytes, for "nothing was changed".
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.display().to_string(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

fn refused(args: &[&str], want: &str) {
    let o = run(args);
    let err = stderr(&o);
    assert!(!o.status.success(), "{args:?} was accepted");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
    assert!(err.contains(want), "{args:?}: want '{want}' in {err}");
}

#[test]
fn array_tasks_share_one_out_and_merge_to_the_unsharded_study() {
    let t = tempfile::tempdir().unwrap();
    let whole = t.path().join("whole");
    let o = study(&whole, &[], &[]);
    assert!(o.status.success(), "{}", stderr(&o));

    // --array=10-14:2 (tasks 10, 12, 14), all writing into one DIR.
    let shared = t.path().join("shared");
    for id in ["10", "12", "14"] {
        let env = [
            ("ID", id),
            ("MIN", "10"),
            ("MAX", "14"),
            ("STEP", "2"),
            ("COUNT", "3"),
        ];
        let o = study(&shared, &["--resume"], &env);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let shards: Vec<String> = std::fs::read_dir(shared.join("shards"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    assert_eq!(shards, ["0-of-3", "1-of-3", "2-of-3"]);
    let lines = std::fs::read_to_string(shared.join("shards/1-of-3/runs.jsonl")).unwrap();
    let runs: Vec<u64> = lines
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["run"]
                .as_u64()
                .unwrap()
        })
        .collect();
    assert_eq!(runs, [1, 4]);

    let merged_out = t.path().join("merged");
    let m = run(&[
        "merge",
        shared.to_str().unwrap(),
        "--out",
        merged_out.to_str().unwrap(),
        "--format",
        "json",
    ]);
    assert!(m.status.success(), "{}", stderr(&m));
    assert_eq!(stdout(&m), stdout(&o_whole(&whole)));
    for f in ["summary.json", "study-history.csv"] {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(merged_out.join(f)).unwrap(),
            "{f}"
        );
    }
}

/// The unsharded study's JSON again (resumed: every run is there, nothing is rerun).
fn o_whole(whole: &Path) -> std::process::Output {
    let o = study(whole, &["--resume"], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    o
}

#[test]
fn merge_refuses_what_is_not_one_whole_study() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("out");
    let ds = out.to_str().unwrap();
    // Shards 0 and 2 of 3 ran; shard 1 (runs 1 and 4) never did.
    for s in ["0/3", "2/3"] {
        assert!(study(&out, &["--shard", s], &[]).status.success());
    }
    let before = snapshot(&out);
    refused(&["merge", ds], "missing runs: 1, 4");
    let p = run(&["merge", ds, "--allow-partial", "--format", "json"]);
    assert!(p.status.success(), "{}", stderr(&p));
    let v: serde_json::Value = serde_json::from_slice(&p.stdout).unwrap();
    assert_eq!((v["runs"].as_u64(), v["of"].as_u64()), (Some(4), Some(6)));
    assert_eq!(v["missing"], serde_json::json!([1, 4]));
    let text = run(&["merge", ds, "--allow-partial"]);
    assert!(stdout(&text).contains("partial: 4 of the study's 6 runs; missing 1, 4"));

    // The same shard twice, another study's shard, an empty, a foreign and a missing folder.
    let shard0 = out.join("shards/0-of-3");
    let s0 = shard0.to_str().unwrap();
    refused(&["merge", ds, s0], "run 0 is in");
    let other = t.path().join("other");
    assert!(study(&other, &["--shard", "1/3", "--seed", "9"], &[])
        .status
        .success());
    let o1 = other.join("shards/1-of-3");
    refused(&["merge", s0, o1.to_str().unwrap()], "different studies");
    let empty = t.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    refused(&["merge", empty.to_str().unwrap()], "holds no study");
    refused(
        &["merge", empty.to_str().unwrap(), "--allow-partial"],
        "holds no study",
    );
    let foreign = t.path().join("foreign");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("runs.jsonl"), "not json\n").unwrap();
    refused(&["merge", foreign.to_str().unwrap()], "study.json");
    refused(&["merge", "/no/such/dir"], "not a directory");
    // A shard that started but finished no run: --allow-partial has nothing to merge.
    let none = t.path().join("none");
    std::fs::create_dir_all(none.join("shards/0-of-2")).unwrap();
    std::fs::copy(
        shard0.join("study.json"),
        none.join("shards/0-of-2/study.json"),
    )
    .unwrap();
    refused(
        &["merge", none.to_str().unwrap(), "--allow-partial"],
        "no finished run",
    );
    assert_eq!(snapshot(&out), before, "merge changed the study folder");

    // Bad shards and Slurm variables are refused before anything is written.
    let fresh = t.path().join("fresh");
    for (extra, env) in [
        (vec!["--shard", "3/3"], vec![]),
        (vec!["--shard", "1-3"], vec![]),
        (
            vec![],
            vec![("ID", "x"), ("MIN", "0"), ("MAX", "2"), ("COUNT", "3")],
        ),
        (
            vec![],
            vec![("ID", "5"), ("MIN", "1"), ("MAX", "3"), ("COUNT", "3")],
        ),
        (vec![], vec![("ID", "2"), ("COUNT", "3")]),
    ] {
        let o = study(&fresh, &extra, &env);
        assert!(!o.status.success(), "{extra:?} {env:?} accepted");
        assert_eq!(stderr(&o).lines().count(), 1, "{}", stderr(&o));
        assert!(!fresh.exists(), "{extra:?} {env:?} wrote into DIR");
    }
}

/// A slow study (runs one at a time, about 0.3 s each on one thread) into `out`, started in
/// the background.
fn slow_study(out: &Path, shard: &str) -> std::process::Child {
    bin()
        .args([
            "study",
            "--runs",
            "8",
            "--runs-per-batch",
            "1",
            "--backend",
            "cpu",
            "--particles",
            "20",
            "--iterations",
            "20",
            "--horizon",
            "10",
            "--threads",
            "1",
            "--shard",
            shard,
            "--out",
            out.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn run_lines(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("runs.jsonl"))
        .map(|t| t.lines().count())
        .unwrap_or(0)
}

#[test]
fn a_shard_started_twice_is_refused_and_sigterm_keeps_the_finished_runs() {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("out");
    let shard = out.join("shards/0-of-2");
    let first = slow_study(&out, "0/2");
    let t0 = Instant::now();
    while run_lines(&shard) < 1 && t0.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(run_lines(&shard) >= 1, "no run finished in a minute");

    // The same shard again, while the first holds it: refused, naming the holder.
    let second = slow_study(&out, "0/2").wait_with_output().unwrap();
    assert!(!second.status.success());
    let err = stderr(&second);
    assert!(
        err.contains("in use") && err.contains(&format!("pid {}", first.id())),
        "{err}"
    );
    // Another shard of the same study runs beside it.
    let mut other = slow_study(&out, "1/2");

    // SIGTERM: the first stops before its next iteration, with 128 + 15.
    let kill = Command::new("kill")
        .args(["-TERM", &first.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let o = first.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(143), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("stopped by SIGTERM") && err.contains("--resume"),
        "{err}"
    );
    let kept = run_lines(&shard);
    assert!((1..4).contains(&kept), "{kept} runs kept");
    assert!(!shard.join("summary.json").exists());
    assert!(other.wait().unwrap().success());

    // Resumed, the shard finishes; the merge equals the unsharded study.
    let resumed = bin()
        .args([
            "study",
            "--runs",
            "8",
            "--runs-per-batch",
            "1",
            "--backend",
            "cpu",
        ])
        .args(["--particles", "20", "--iterations", "20", "--horizon", "10"])
        .args(["--shard", "0/2", "--resume", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(resumed.status.success(), "{}", stderr(&resumed));
    assert_eq!(run_lines(&shard), 4);
    let merged = run(&["merge", out.to_str().unwrap(), "--format", "json"]);
    assert!(merged.status.success(), "{}", stderr(&merged));
    let whole = run(&[
        "study",
        "--runs",
        "8",
        "--backend",
        "cpu",
        "--particles",
        "20",
        "--iterations",
        "20",
        "--horizon",
        "10",
        "--format",
        "json",
    ]);
    assert_eq!(stdout(&merged), stdout(&whole));
}
