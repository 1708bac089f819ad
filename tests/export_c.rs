//! The `c` export against the simulation that tuned it: each law is tuned briefly (`tune
//! --format json`), exported (`export --format c`), compiled with the system's C compiler
//! (`cc`, strict C99, warnings as errors) into tests/export/replay.c, and fed `simulate`'s
//! samples of the same gains: what the controller measured at each sample (with sensor noise,
//! `q_meas`/`qdot_meas`) and the reference. Its torque must equal the torque column (the
//! torque held over the next step) to 1e-12 relative at every sample: the paper's arm and the
//! 7-joint Panda URDF, every law, torque limits and conditional anti-windup on.

mod common;
use common::*;

use std::path::Path;
use std::process::Command;

/// The gain names of a tune result in the order `--gains` takes them: per joint, gain by gain.
fn gains_arg(tuned: &serde_json::Value, kind: &str, joints: usize, per_joint: bool) -> String {
    let g = tuned["gains"].as_object().unwrap();
    let mut names: Vec<&str> = match kind {
        "rise" => vec!["ks", "beta1", "alpha2", "alpha1"],
        "pd" => vec!["kp", "kd"],
        "position" => vec!["kp", "kv"],
        "smc" => vec!["lambda", "k", "eta"],
        _ => vec!["lambda", "k", "eta", "phi"],
    };
    let mut values = Vec::new();
    names.retain(|n| g.contains_key(*n) || g.contains_key(&format!("{n}_1")));
    for n in names {
        if per_joint {
            for j in 1..=joints {
                values.push(g[&format!("{n}_{j}")].as_f64().unwrap());
            }
        } else {
            values.push(g[n].as_f64().unwrap());
        }
    }
    assert_eq!(values.len(), g.len(), "{g:?}");
    values
        .iter()
        .map(|v| format!("{v:?}"))
        .collect::<Vec<_>>()
        .join(",")
}

/// Rows of a simulate CSV with a joint's torque at its limit ±L.
fn clamped_rows(csv: &str, limits: &[f64]) -> usize {
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |j: usize| {
        head.iter()
            .position(|h| *h == format!("tau_{}", j + 1))
            .unwrap()
    };
    lines
        .filter(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            limits
                .iter()
                .enumerate()
                .any(|(j, l)| v[col(j)].abs() == *l)
        })
        .count()
}

/// Tunes, exports, simulates and replays one case; returns (samples, max relative error,
/// rows with a joint at its limit).
fn replay(
    dir: &Path,
    name: &str,
    config: &str,
    kind: &str,
    joints: usize,
    per_joint: bool,
    steps: usize,
) -> (usize, f64, usize) {
    let cfg = dir.join(format!("{name}.toml"));
    std::fs::write(&cfg, config).unwrap();
    let cfg = cfg.to_str().unwrap();
    let tuned = run(&["tune", "--config", cfg, "--format", "json"]);
    assert!(tuned.status.success(), "{name}: {}", stderr(&tuned));
    let json_path = dir.join(format!("{name}.json"));
    std::fs::write(&json_path, &tuned.stdout).unwrap();
    let json: serde_json::Value = serde_json::from_slice(&tuned.stdout).unwrap();
    let case = dir.join(name);
    std::fs::create_dir_all(&case).unwrap();
    let header = case.join("law.h");
    let e = run(&[
        "export",
        json_path.to_str().unwrap(),
        "--format",
        "c",
        "--out",
        header.to_str().unwrap(),
    ]);
    assert!(e.status.success(), "{name}: {}", stderr(&e));
    let gains = gains_arg(&json, kind, joints, per_joint);
    let sim = run(&["simulate", "--config", cfg, "--gains", &gains]);
    assert!(sim.status.success(), "{name}: {}", stderr(&sim));
    let csv = case.join("trajectory.csv");
    std::fs::write(&csv, &sim.stdout).unwrap();
    let (samples, rel) = compile_and_run(&case, steps);
    let limits: Vec<f64> = json["robot"]["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["torque_limit"].as_f64().unwrap_or(f64::INFINITY))
        .collect();
    let clamped = clamped_rows(&String::from_utf8(sim.stdout).unwrap(), &limits);
    (samples, rel, clamped)
}

/// Compiles tests/export/replay.c with `case`/law.h (strict C99, warnings as errors) and runs
/// it on `case`/trajectory.csv: (samples, max relative difference).
fn compile_and_run(case: &Path, steps: usize) -> (usize, f64) {
    let exe = case.join("replay");
    let cc = Command::new("cc")
        .args([
            "-std=c99",
            "-O2",
            "-Wall",
            "-Wextra",
            "-pedantic",
            "-Werror",
            "-I",
        ])
        .arg(case)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/export/replay.c"))
        .arg("-o")
        .arg(&exe)
        .arg("-lm")
        .output()
        .expect("the system's C compiler `cc` (CI installs gcc where it is missing)");
    assert!(
        cc.status.success(),
        "{}: cc: {}",
        case.display(),
        String::from_utf8_lossy(&cc.stderr)
    );
    let r = Command::new(&exe)
        .arg(case.join("trajectory.csv"))
        .arg(steps.to_string())
        .output()
        .unwrap();
    let out = String::from_utf8(r.stdout).unwrap();
    assert!(
        r.status.success(),
        "{}: {}",
        case.display(),
        String::from_utf8_lossy(&r.stderr)
    );
    let parts: Vec<&str> = out.split_whitespace().collect();
    (parts[1].parse().unwrap(), parts[3].parse().unwrap())
}

const LAWS: [&str; 5] = ["rise", "pd", "position", "smc", "smc-sat"];

#[test]
fn the_c_header_replays_the_paper_arms_torques() {
    let tmp = tempfile::tempdir().unwrap();
    for kind in LAWS {
        // Noise, limits that clamp, conditional anti-windup, a sample of 2 steps.
        let config = format!(
            "[scenario]\nhorizon = 1.0\n[scenario.noise]\nq = [1e-4, 1e-4, 1e-4]\nqdot = [1e-3, 1e-3, 1e-3]\n\
             [controller]\nkind = \"{kind}\"\ntorque_limit = [30.0, 10.0, 5.0]\nanti_windup = \"conditional\"\n\
             sample_period = 0.002\n[pso]\nparticles = 6\niterations = 2\n"
        );
        let (samples, rel, clamped) = replay(
            tmp.path(),
            &format!("paper-{kind}"),
            &config,
            kind,
            3,
            false,
            2,
        );
        eprintln!("paper arm, {kind}: {samples} samples, max relative difference {rel:e}, {clamped} steps at a limit");
        assert!(clamped > 0, "paper arm, {kind}: no limit was active");
        assert_eq!(samples, 500, "{kind}");
        assert!(rel <= 1e-12, "paper arm, {kind}: {rel:e}");
    }
}

#[test]
fn the_c_header_replays_a_7_joint_arms_torques() {
    let tmp = tempfile::tempdir().unwrap();
    let urdf = data("urdf/panda.urdf");
    let noise = ["1e-4"; 7].join(", ");
    let noise_dot = ["1e-3"; 7].join(", ");
    for kind in LAWS {
        // Per-joint gains (RISE with alpha1 tuned per joint too), limits that clamp, noise, 2
        // steps per sample; conditional anti-windup on RISE (a stateless law has no integral).
        let windup = if kind == "rise" {
            "anti_windup = \"conditional\"\n"
        } else {
            ""
        };
        let tune_alpha1 = if kind == "rise" {
            "lower = [0.0, 0.0, 0.0, 0.1]\nupper = [30.0, 30.0, 30.0, 30.0]\n"
        } else {
            ""
        };
        let config = format!(
            "[robot]\nurdf = {urdf:?}\ntip = \"panda_hand\"\n[scenario]\nhorizon = 0.5\ndt = 0.001\nstart = \"trajectory\"\n\
             [scenario.noise]\nq = [{noise}]\nqdot = [{noise_dot}]\n\
             [controller]\nkind = \"{kind}\"\nper_joint = true\ntorque_limit = [20.0, 20.0, 20.0, 20.0, 3.0, 3.0, 3.0]\n{windup}sample_period = 0.002\n\
             [pso]\nparticles = 6\niterations = 2\n{tune_alpha1}"
        );
        let (samples, rel, clamped) = replay(
            tmp.path(),
            &format!("panda-{kind}"),
            &config,
            kind,
            7,
            true,
            2,
        );
        eprintln!("7-joint Panda, {kind}: {samples} samples, max relative difference {rel:e}, {clamped} steps at a limit");
        assert!(clamped > 0, "7-joint Panda, {kind}: no limit was active");
        assert_eq!(samples, 250, "{kind}");
        assert!(rel <= 1e-12, "7-joint Panda, {kind}: {rel:e}");
    }
}

#[test]
fn the_replay_catches_a_wrong_gain() {
    // The check can fail: the same header with one gain one part in 1e9 off differs.
    let tmp = tempfile::tempdir().unwrap();
    let config = "[scenario]\nhorizon = 0.2\n[controller]\nkind = \"pd\"\nsample_period = 0.002\n\
                  [pso]\nparticles = 4\niterations = 1\n";
    let cfg = tmp.path().join("pd.toml");
    std::fs::write(&cfg, config).unwrap();
    let (samples, rel, _) = replay(tmp.path(), "pd", config, "pd", 3, false, 2);
    assert!(samples > 0 && rel <= 1e-12);
    let h = tmp.path().join("pd/law.h");
    let text = std::fs::read_to_string(&h).unwrap();
    let line = text
        .lines()
        .find(|l| l.starts_with("static const double rise_pso_kp_"))
        .unwrap()
        .to_string();
    // The first joint's kp, one part in 1e9 larger.
    let (head, rest) = line.split_once('{').unwrap();
    let (first, tail) = rest.split_once(", ").unwrap();
    let kp: f64 = first.parse().unwrap();
    let changed = format!("{head}{{{:?}, {tail}", kp * (1.0 + 1e-9));
    std::fs::write(&h, text.replace(&line, &changed)).unwrap();
    let (_, rel) = compile_and_run(&tmp.path().join("pd"), 2);
    assert!(rel > 1e-12, "a kp one part in 1e9 off is not seen: {rel:e}");
}
