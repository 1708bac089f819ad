//! A URDF robot's uncertainty sets, sensor noise and initial offsets, held against the paper's
//! closed-form arm: its URDF (tests/data/urdf/paper_arm.urdf, tip `tool` at the end of link
//! 3, where the paper's payload sits) under the same uncertainty file must give the built-in
//! arm's costs plant by plant. The same perturbations on the Panda are checked against
//! Pinocchio in python/tests/test_urdf_pinocchio.py.

mod common;

use std::path::Path;

fn paper_urdf() -> String {
    common::data("urdf/paper_arm.urdf").display().to_string()
}

/// The paper's task for its arm as a URDF: its q_d and τ_d, no torque limit, the tip at the
/// end of link 3; `extra` appended (TOML sections both configurations share).
fn configs(dir: &Path, extra: &str) -> (String, String) {
    let urdf = dir.join("urdf.toml");
    let shared = if extra.contains("[controller]\n") {
        extra.replace("[controller]\n", "[controller]\ntorque_limit = []\n")
    } else {
        format!("[controller]\ntorque_limit = []\n{extra}")
    };
    std::fs::write(
        &urdf,
        format!(
            "[robot]\nurdf = {:?}\ntip = \"tool\"\n{shared}\n\
             [scenario.desired]\namplitude = [1.0, 1.0, 1.0]\nphase = [0.0, 1.5707963267948966, 1.0471975511965979]\n\
             [scenario.disturbance]\namplitude = [0.2, 0.1, 0.1]\nfrequency = [2.0, 2.0, 1.0]\nphase = [0.0, 1.5707963267948966, 0.0]\n",
            paper_urdf()
        ),
    )
    .unwrap();
    let paper = dir.join("paper.toml");
    std::fs::write(&paper, extra).unwrap();
    (urdf.display().to_string(), paper.display().to_string())
}

const UNCERTAINTY: &str = "aggregate = \"mean+1std\"\ninclude_nominal = true\n\
    [[plant]]\nmass = [0.1, 0.0, -0.3]\ninertia = [0.0, 0.2, 0.1]\npayload = 0.4\n\
    disturbance_scale = 2.0\nq0_offset = [0.05, 0, -0.02]\nqdot0_offset = [0, 0.1, 0]\n\
    [sample]\ncount = 4\nseed = 3\nmass = 0.2\ninertia = 0.2\npayload = [0.0, 1.0]\n\
    disturbance_scale = [0.5, 2.0]\nq0_offset = 0.05\nqdot0_offset = 0.1\n";

fn rows(out: &std::process::Output) -> Vec<Vec<f64>> {
    assert!(out.status.success(), "{}", common::stderr(out));
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect()
}

fn close(a: &[Vec<f64>], b: &[Vec<f64>], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}");
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x.len(), y.len(), "{what}");
        for (p, q) in x.iter().zip(y) {
            assert!(
                p == q || (p - q).abs() <= 1e-9 * q.abs().max(1e-300),
                "{what}: {p} vs {q}"
            );
        }
    }
}

#[test]
fn an_uncertainty_set_on_the_paper_arm_as_urdf_equals_the_built_in_arm() {
    let dir = tempfile::tempdir().unwrap();
    let u = dir.path().join("u.toml");
    std::fs::write(&u, UNCERTAINTY).unwrap();
    let u = u.display().to_string();
    // Continuous control; then sampled with sensor noise (each plant its own stream) and an
    // initial offset, a torque limit and anti-windup.
    for extra in [
        String::new(),
        "[controller]\nsample_period = 0.002\n[scenario.noise]\nq = [1e-3, 2e-3, 5e-4]\nqdot = [1e-2, 0.0, 2e-2]\nseed = 5\n[scenario.initial_offset]\nq = [0.1, -0.05, 0.02]\nqdot = [0.0, 0.2, 0.0]\n".to_string(),
    ] {
        let (urdf_cfg, paper_cfg) = configs(dir.path(), &extra);
        // Gain sets the sampled loop keeps regular (others, e.g. (20, 5, 20) at Ts = 2 ms,
        // chatter chaotically: their costs agree only as ranges).
        let gains = ["--gains", "10,1,5", "--gains", "5,2,3", "--gains", "2,10,2"];
        for what in [vec!["--per-plant"], vec!["--metrics"], vec![]] {
            let run = |cfg: &str| {
                let mut a = vec!["evaluate", "--backend", "cpu", "--config", cfg, "--uncertainty", &u];
                a.extend(&gains);
                a.extend(&what);
                rows(&common::run(&a))
            };
            let (x, y) = (run(&urdf_cfg), run(&paper_cfg));
            assert_eq!(x.len(), if what.is_empty() { 3 } else { 18 }, "{what:?}");
            close(&x, &y, &format!("{extra:?} {what:?}"));
        }
        // simulate --plant K: the same trajectory of a perturbed plant.
        let sim = |cfg: &str| {
            rows(&common::run(&[
                "simulate", "--config", cfg, "--uncertainty", &u, "--plant", "1", "--gains",
                "10,1,5", "--horizon", "1",
            ]))
        };
        close(&sim(&urdf_cfg), &sim(&paper_cfg), "simulate --plant 1");
    }
    // tune on the set, and robust: the same PSO, the same costs.
    let (urdf_cfg, paper_cfg) = configs(dir.path(), "");
    let small = [
        "--particles",
        "8",
        "--iterations",
        "3",
        "--horizon",
        "1",
        "--backend",
        "cpu",
        "--format",
        "json",
    ];
    let tune = |cfg: &str| {
        let mut a = vec!["tune", "--config", cfg, "--uncertainty", &u];
        a.extend(small);
        common::run_json(&a)["best_cost"].as_f64().unwrap()
    };
    let (c1, c2) = (tune(&urdf_cfg), tune(&paper_cfg));
    assert!((c1 - c2).abs() <= 1e-9 * c2, "tune: {c1} vs {c2}");
    let test = dir.path().join("test.toml");
    std::fs::write(
        &test,
        "[sample]\ncount = 5\nseed = 11\nmass = 0.3\npayload = [0, 1]\n",
    )
    .unwrap();
    let test = test.display().to_string();
    let robust = |cfg: &str| {
        let mut a = vec![
            "robust",
            "--config",
            cfg,
            "--uncertainty",
            &u,
            "--test",
            &test,
            "--runs",
            "2",
        ];
        a.extend(small);
        common::run_json(&a)
    };
    let (r1, r2) = (robust(&urdf_cfg), robust(&paper_cfg));
    assert_eq!(r1["robot"]["name"], "paper_arm");
    let methods = |r: &serde_json::Value| -> Vec<Vec<f64>> {
        r["methods"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|m| m["runs"].as_array().unwrap().clone())
            .map(|run| common::f64_array(&run["test"]))
            .collect()
    };
    // The built-in arm also holds the paper's gains as a reference; the URDF robot does not.
    let (m1, m2) = (methods(&r1), methods(&r2));
    assert_eq!(m1.len(), 4);
    close(&m1, &m2[..4], "robust");
    assert_eq!(r1["test_plants"], 5);
    assert_eq!(r1["train_plants"], 6);
}

#[test]
fn a_per_joint_robust_tune_names_every_gain_and_writes_its_files() {
    let dir = tempfile::tempdir().unwrap();
    let (urdf_cfg, _) = configs(dir.path(), "");
    let u = dir.path().join("u.toml");
    std::fs::write(&u, UNCERTAINTY).unwrap();
    let out = dir.path().join("rob");
    let o = common::run(&[
        "robust",
        "--config",
        &urdf_cfg,
        "--per-joint",
        "--uncertainty",
        u.to_str().unwrap(),
        "--test",
        u.to_str().unwrap(),
        "--runs",
        "2",
        "--particles",
        "6",
        "--iterations",
        "2",
        "--horizon",
        "0.5",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    assert!(common::stdout(&o).starts_with("robot 'paper_arm' (3 joints"));
    let csv = std::fs::read_to_string(out.join("heldout.csv")).unwrap();
    assert!(csv.starts_with(
        "method,seed,ks_1,ks_2,ks_3,beta1_1,beta1_2,beta1_3,alpha2_1,alpha2_2,alpha2_3,plant,mrse\n"
    ), "{csv}");
    // Two methods x two seeds x six plants.
    assert_eq!(csv.lines().count(), 1 + 2 * 2 * 6);
    // A tuned per-joint set evaluates to its held-out costs plant by plant.
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("robust.json")).unwrap()).unwrap();
    let run = &j["methods"][1]["runs"][0];
    let g: Vec<String> = common::f64_array(&run["gains"])
        .iter()
        .map(|x| x.to_string())
        .collect();
    let e = rows(&common::run(&[
        "evaluate",
        "--config",
        &urdf_cfg,
        "--uncertainty",
        u.to_str().unwrap(),
        "--per-joint",
        "--gains",
        &g.join(","),
        "--per-plant",
        "--horizon",
        "0.5",
        "--backend",
        "cpu",
    ]));
    let mrse: Vec<f64> = e.iter().map(|r| r[r.len() - 1]).collect();
    assert_eq!(mrse, common::f64_array(&run["test"]));
}

#[test]
fn a_urdf_robot_s_bad_uncertainty_set_is_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let (urdf_cfg, _) = configs(dir.path(), "");
    let file = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    for (text, says) in [
        (
            "[[plant]]\nmass = [0.1, 0.2]\n",
            "mass has 2 values for a robot of 3 joints",
        ),
        (
            "[[plant]]\nlength = [0.1, 0, 0]\n",
            "link lengths are not perturbed",
        ),
        (
            "[sample]\ncount = 2\nlength = 0.1\n",
            "link lengths are not perturbed",
        ),
        ("[[plant]]\nmass = [-1.5, 0, 0]\n", "negative"),
        ("[[plant]]\npayload = -1\n", "payload"),
        ("[[plant]]\nq0_offset = [0, 0]\n", "q0_offset has 2 values"),
        ("[[plant]]\nmasss = [0, 0, 0]\n", "unknown field"),
        ("", "no plants"),
    ] {
        let u = file("bad.toml", text);
        for cmd in [
            vec![
                "evaluate",
                "--config",
                &urdf_cfg,
                "--uncertainty",
                &u,
                "--gains",
                "1,1,1",
            ],
            vec![
                "robust",
                "--config",
                &urdf_cfg,
                "--uncertainty",
                &u,
                "--test",
                &u,
            ],
        ] {
            let o = common::run(&cmd);
            let e = common::stderr(&o);
            assert!(!o.status.success(), "{text}: {cmd:?}");
            assert!(e.contains(says), "{text}: {e}");
            assert_eq!(e.trim().lines().count(), 1, "{e}");
        }
    }
    for (cmd, says) in [
        (
            vec![
                "evaluate",
                "--config",
                &urdf_cfg,
                "--aggregate",
                "worst",
                "--gains",
                "1,1,1",
            ],
            "--aggregate needs an uncertainty set",
        ),
        (
            vec!["robust", "--config", &urdf_cfg, "--test", &urdf_cfg],
            "robust needs a training set",
        ),
        (
            vec![
                "evaluate",
                "--config",
                &urdf_cfg,
                "--per-plant",
                "--gains",
                "1,1,1",
            ],
            "--per-plant needs an uncertainty set",
        ),
    ] {
        let o = common::run(&cmd);
        let e = common::stderr(&o);
        assert!(!o.status.success() && e.contains(says), "{cmd:?}: {e}");
    }
    // Noise without a sampled controller, and lists of the wrong length.
    for (extra, says) in [
        (
            "[scenario.noise]\nq = [1e-3, 0, 0]\n",
            "needs controller.sample_period",
        ),
        (
            "[controller]\nsample_period = 0.001\n[scenario.noise]\nq = [1e-3, 0]\n",
            "scenario.noise.q has 2 values",
        ),
        (
            "[scenario.initial_offset]\nq = [0.1]\n",
            "scenario.initial_offset.q has 1 values",
        ),
    ] {
        let (cfg, _) = configs(dir.path(), extra);
        let o = common::run(&["evaluate", "--config", &cfg, "--gains", "1,1,1"]);
        let e = common::stderr(&o);
        assert!(!o.status.success() && e.contains(says), "{extra}: {e}");
        assert_eq!(e.trim().lines().count(), 1, "{e}");
    }
}

#[test]
fn the_template_s_uncertainty_example_runs_when_uncommented() {
    let o = common::run(&["config", "--print-default", "--urdf", &paper_urdf()]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let mut text = String::new();
    let mut on = false;
    for l in common::stdout(&o).lines() {
        on |= l.starts_with("# [uncertainty]");
        text.push_str(if on {
            l.strip_prefix("# ").unwrap_or(l)
        } else {
            l
        });
        text.push('\n');
    }
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("t.toml");
    std::fs::write(&cfg, text).unwrap();
    let r = rows(&common::run(&[
        "evaluate",
        "--config",
        cfg.to_str().unwrap(),
        "--gains",
        "10,1,5",
        "--per-plant",
        "--horizon",
        "0.5",
    ]));
    // The nominal plant, one listed, sixteen drawn.
    assert_eq!(r.len(), 18);
    assert!(r.iter().all(|x| x[4].is_finite()));
}

#[test]
fn compare_with_held_out_plants_and_per_joint_gains_on_the_paper_arm_as_urdf() {
    let dir = tempfile::tempdir().unwrap();
    let (urdf_cfg, paper_cfg) = configs(dir.path(), "");
    let test = dir.path().join("test.toml");
    std::fs::write(
        &test,
        "[sample]\ncount = 4\nseed = 8\nmass = 0.3\ninertia = 0.2\npayload = [0, 1]\n",
    )
    .unwrap();
    let train = dir.path().join("train.toml");
    std::fs::write(&train, UNCERTAINTY).unwrap();
    let (test, train) = (test.display().to_string(), train.display().to_string());
    let small = [
        "--runs",
        "2",
        "--particles",
        "6",
        "--iterations",
        "2",
        "--horizon",
        "0.5",
        "--backend",
        "cpu",
        "--format",
        "json",
        "--controllers",
        "rise,pd",
    ];
    // Tuned on a training set, scored on held-out plants: kind by kind, run by run, plant by
    // plant the built-in arm's figures.
    let compare = |cfg: &str| {
        let mut a = vec![
            "compare",
            "--config",
            cfg,
            "--test",
            &test,
            "--uncertainty",
            &train,
        ];
        a.extend(small);
        common::run_json(&a)
    };
    let (c1, c2) = (compare(&urdf_cfg), compare(&paper_cfg));
    assert_eq!(c1["train_plants"], 6);
    let held_out = |c: &serde_json::Value| -> Vec<Vec<f64>> {
        c["kinds"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|k| k["runs"].as_array().unwrap().clone())
            .flat_map(|r| {
                let mut v = vec![vec![r["cost"].as_f64().unwrap()]];
                v.extend(
                    r["test"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|m| vec![m["mrse"].as_f64().unwrap()]),
                );
                v
            })
            .collect()
    };
    let (h1, h2) = (held_out(&c1), held_out(&c2));
    assert_eq!(h1.len(), 2 * 2 * 5);
    close(&h1, &h2, "compare --test");
    // Per-joint gains: every kind tuned per joint, named per joint; --out writes the files,
    // the torques of the three joints.
    let out = dir.path().join("cmp");
    let mut a = vec![
        "compare",
        "--config",
        &urdf_cfg,
        "--per-joint",
        "--out",
        out.to_str().unwrap(),
    ];
    a.extend(small);
    let c = common::run_json(&a);
    let kinds = c["kinds"].as_array().unwrap();
    let names = |k: &serde_json::Value| -> Vec<String> {
        let n: Vec<String> = k["gain_names"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_str().unwrap().to_string())
            .collect();
        assert_eq!(k["best_gains"].as_object().unwrap().len(), n.len());
        n
    };
    assert_eq!(
        names(&kinds[0]),
        [
            "ks_1", "ks_2", "ks_3", "beta1_1", "beta1_2", "beta1_3", "alpha2_1", "alpha2_2",
            "alpha2_3"
        ]
    );
    assert_eq!(
        names(&kinds[1]),
        ["kp_1", "kp_2", "kp_3", "kd_1", "kd_2", "kd_3"]
    );
    for f in [
        "compare.json",
        "compare.csv",
        "compare.txt",
        "fig-torque.svg",
        "fig-mrse-tv.svg",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let tau = std::fs::read_to_string(out.join("tau-rise.csv")).unwrap();
    assert!(tau.starts_with("t,tau_1,tau_2,tau_3\n"), "{tau}");
    assert_eq!(tau.lines().count(), 502);
    let csv = std::fs::read_to_string(out.join("compare.csv")).unwrap();
    assert!(
        csv.starts_with("controller,run,seed,ks_1,ks_2,ks_3,beta1_1"),
        "{csv}"
    );
}

#[test]
fn a_sweep_of_the_paper_arm_as_urdf_equals_the_built_in_arm_s_point_by_point() {
    let dir = tempfile::tempdir().unwrap();
    let (urdf_cfg, paper_cfg) = configs(dir.path(), "");
    let study = |cfg: &str, out: &Path| {
        common::run_json(&[
            "study",
            "--config",
            cfg,
            "--runs",
            "2",
            "--particles",
            "6",
            "--iterations",
            "2",
            "--horizon",
            "0.5",
            "--backend",
            "cpu",
            "--sweep",
            "alpha1=3,5",
            "--sweep",
            "torque_limit=30",
            "--out",
            out.to_str().unwrap(),
            "--format",
            "json",
        ])
    };
    let (s1, s2) = (
        study(&urdf_cfg, &dir.path().join("a")),
        study(&paper_cfg, &dir.path().join("b")),
    );
    let costs = |s: &serde_json::Value| -> Vec<Vec<f64>> {
        s.as_array()
            .unwrap()
            .iter()
            .map(|p| {
                p["summary"]["results"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|r| r["best_cost"].as_f64().unwrap())
                    .collect()
            })
            .collect()
    };
    let (c1, c2) = (costs(&s1), costs(&s2));
    assert_eq!(c1.len(), 2);
    close(&c1, &c2, "sweep");
    assert!(dir.path().join("a").join("tradeoff.csv").is_file());
}
