//! Helpers shared by the integration tests.
#![allow(dead_code)]

pub mod paper_arm;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rise_pso::Gains;

pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rise-pso"))
}

pub fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

pub fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("run rise-pso")
}

/// Runs rise-pso with `args`, which must succeed, and parses its stdout as JSON.
pub fn run_json(args: &[&str]) -> serde_json::Value {
    let o = run(args);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// A JSON array of numbers (a cost history), each of which must be a number.
pub fn f64_array(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("a JSON array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// One reference file: gain sets and, per "start/alpha1=a" key, their MRSE (None = diverged).
pub struct Reference {
    pub gains: Vec<[f64; 3]>,
    pub cases: Vec<(String, f64, Vec<Option<f64>>)>,
}

pub fn load_reference(name: &str) -> Reference {
    let text = std::fs::read_to_string(data(name)).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let gains = v["gains"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| {
            let a = g.as_array().unwrap();
            [
                a[0].as_f64().unwrap(),
                a[1].as_f64().unwrap(),
                a[2].as_f64().unwrap(),
            ]
        })
        .collect();
    let mut cases = Vec::new();
    for (key, vals) in v["values"].as_object().unwrap() {
        let (start, alpha) = key.split_once('/').unwrap();
        let start = if start.contains("trajectory") {
            "trajectory"
        } else {
            "zero"
        };
        let alpha1: f64 = alpha.trim_start_matches("alpha1=").parse().unwrap();
        let vals = vals
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64())
            .collect();
        cases.push((start.to_string(), alpha1, vals));
    }
    Reference { gains, cases }
}

/// Writes a gains CSV file and returns its path.
pub fn gains_file(dir: &Path, gains: &[[f64; 3]]) -> PathBuf {
    let mut s = String::from("ks,beta1,alpha2\n");
    for g in gains {
        s.push_str(&format!("{},{},{}\n", g[0], g[1], g[2]));
    }
    let p = dir.join("gains.csv");
    std::fs::write(&p, s).unwrap();
    p
}

/// Parses `evaluate` output: the mrse column.
pub fn mrse_column(csv: &str) -> Vec<f64> {
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("ks,beta1,alpha2,mrse"));
    lines
        .map(|l| l.rsplit(',').next().unwrap().parse::<f64>().unwrap())
        .collect()
}

/// One start × alpha1 case of a reference file, evaluated by the release binary.
pub struct Evaluated {
    pub start: String,
    pub alpha1: f64,
    pub got: Vec<f64>,
    pub want: Vec<Option<f64>>,
}

/// Runs `evaluate <backend args> --start S --alpha1 A --gains-file F` for every case of a
/// reference file.
pub fn evaluate_reference(name: &str, backend: &[&str]) -> (Reference, Vec<Evaluated>) {
    let r = load_reference(name);
    let dir = tempfile::tempdir().unwrap();
    let file = gains_file(dir.path(), &r.gains);
    let mut out = Vec::new();
    for (start, alpha1, want) in &r.cases {
        let a = alpha1.to_string();
        let mut args = vec!["evaluate"];
        args.extend_from_slice(backend);
        args.extend_from_slice(&[
            "--start",
            start,
            "--alpha1",
            &a,
            "--gains-file",
            file.to_str().unwrap(),
        ]);
        let o = run(&args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        let got = mrse_column(&stdout(&o));
        assert_eq!(got.len(), want.len());
        out.push(Evaluated {
            start: start.clone(),
            alpha1: *alpha1,
            got,
            want: want.clone(),
        });
    }
    (r, out)
}

/// n gain sets: 3/4 uniform in the paper's box, 1/4 in its diverging corner.
pub fn random_gains(seed: u64, n: usize) -> Vec<Gains> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|i| {
            if i % 4 == 3 {
                Gains::new(
                    rng.random_range(0.0..1.0),
                    rng.random_range(0.0..1.0),
                    rng.random_range(25.0..30.0),
                )
            } else {
                Gains::new(
                    rng.random_range(0.0..30.0),
                    rng.random_range(0.0..30.0),
                    rng.random_range(0.0..30.0),
                )
            }
        })
        .collect()
}
