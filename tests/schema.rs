//! One output shape per command for every robot: each command runs on the paper's arm and on
//! a URDF robot (tests/data/urdf/paper_arm.urdf, three joints) with short horizons, and their
//! JSON has the same keys, recursively (gains are objects in both, their names the law's);
//! their CSV the same header; their text the same lines. docs/usage.md writes the shapes down.
//! `settings` is the configuration that reloads: the same sections for every robot, each
//! section's keys the robot's own (the paper's arm has masses, a chain its file).

mod common;

use std::collections::BTreeSet;
use std::path::Path;

use serde_json::Value;

/// The objects whose keys name gains: each robot's may differ (`ks` or `ks_1`, ...).
const GAIN_OBJECTS: [&str; 2] = ["gains", "best_gains"];

/// Every key path of `v` (`.a.b`, `[]` for an array's elements, the union over them); under a
/// gain object only the object itself, which must be one.
fn keys(v: &Value, path: &str, out: &mut BTreeSet<String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                let p = format!("{path}.{k}");
                out.insert(p.clone());
                if k == "settings" {
                    let m = x
                        .as_object()
                        .unwrap_or_else(|| panic!("{p} is not an object: {x}"));
                    out.extend(m.keys().map(|s| format!("{p}.{s}")));
                    continue;
                }
                if GAIN_OBJECTS.contains(&k.as_str()) {
                    // robust's runs still list their gains in the law's order (docs/usage.md).
                    if p == ".methods[].runs[].gains" {
                        assert!(x.is_array(), "{p}: {x}");
                        continue;
                    }
                    assert!(x.is_object(), "{p} is not an object: {x}");
                    assert!(!x.as_object().unwrap().is_empty(), "{p} is empty");
                    continue;
                }
                keys(x, &p, out);
            }
        }
        Value::Array(a) => {
            for x in a {
                keys(x, &format!("{path}[]"), out);
            }
        }
        _ => {}
    }
}

fn key_set(v: &Value) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    keys(v, "", &mut out);
    out
}

/// The two robots' JSON have the same key sets.
fn same_keys(what: &str, paper: &Value, urdf: &Value) {
    let (a, b) = (key_set(paper), key_set(urdf));
    let only_paper: Vec<_> = a.difference(&b).collect();
    let only_urdf: Vec<_> = b.difference(&a).collect();
    assert!(
        only_paper.is_empty() && only_urdf.is_empty(),
        "{what}: keys only the paper's arm has: {only_paper:?}; only the URDF robot: {only_urdf:?}"
    );
}

/// The first word of each line: the text's shape.
fn line_heads(text: &str) -> Vec<String> {
    text.lines()
        .map(|l| {
            let w = l.split_whitespace().next().unwrap_or("");
            // A numbered row (a history, a run) is a row whatever its number.
            if w.parse::<f64>().is_ok() {
                "#".to_string()
            } else {
                w.to_string()
            }
        })
        .collect()
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// Runs `args` (then the robot's flags) and returns stdout, stderr; it must succeed.
fn out(args: &[&str], robot: &[&str]) -> (String, String) {
    let mut a: Vec<&str> = args.to_vec();
    a.extend(robot);
    let o = common::run(&a);
    assert!(o.status.success(), "{a:?}: {}", common::stderr(&o));
    (common::stdout(&o), common::stderr(&o))
}

fn json(args: &[&str], robot: &[&str]) -> Value {
    let (s, _) = out(args, robot);
    serde_json::from_str(&s).unwrap_or_else(|e| panic!("{args:?}: {e}: {s}"))
}

const SHORT: [&str; 10] = [
    "--quiet",
    "--backend",
    "cpu",
    "--particles",
    "6",
    "--iterations",
    "2",
    "--horizon",
    "0.2",
    "--threads",
];

fn short() -> Vec<&'static str> {
    let mut v = SHORT.to_vec();
    v.push("1");
    v
}

#[test]
fn every_command_has_one_shape_for_every_robot() {
    let dir = tempfile::tempdir().unwrap();
    let urdf_path = common::data("urdf/paper_arm.urdf").display().to_string();
    let robots: [Vec<&str>; 2] = [vec![], vec!["--urdf", &urdf_path]];
    // Uncertainty sets both robots take: masses, inertias, payloads (a URDF robot's link
    // lengths are not perturbed).
    let train = dir.path().join("train.toml");
    std::fs::write(
        &train,
        "aggregate = \"worst\"\ninclude_nominal = true\n[sample]\ncount = 2\nseed = 1\nmass = 0.2\ninertia = 0.2\npayload = [0.0, 1.0]\n",
    )
    .unwrap();
    let test = dir.path().join("test.toml");
    std::fs::write(
        &test,
        "[sample]\ncount = 2\nseed = 5\nmass = 0.3\npayload = [0.0, 1.0]\n",
    )
    .unwrap();
    let (train, test) = (train.display().to_string(), test.display().to_string());
    let s = short();
    let with = |head: &[&'static str], tail: &[&str]| -> Vec<String> {
        head.iter()
            .chain(s.iter())
            .chain(tail.iter())
            .map(|x| x.to_string())
            .collect()
    };
    let each = |args: &[String], f: &mut dyn FnMut(&[&str], &[&str])| {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        for r in &robots {
            f(&a, r);
        }
    };

    // JSON on stdout: tune (nominal and robust), compare, robust, bench.
    let json_cases: Vec<(&str, Vec<String>)> = vec![
        ("tune", with(&["tune"], &["--format", "json"])),
        (
            "tune --uncertainty",
            with(&["tune"], &["--format", "json", "--uncertainty", &train]),
        ),
        (
            "tune --controller pd",
            with(&["tune"], &["--format", "json", "--controller", "pd"]),
        ),
        (
            "compare",
            with(
                &["compare"],
                &["--runs", "1", "--format", "json", "--test", &test],
            ),
        ),
        (
            "robust",
            with(
                &["robust"],
                &[
                    "--runs",
                    "1",
                    "--format",
                    "json",
                    "--uncertainty",
                    &train,
                    "--test",
                    &test,
                ],
            ),
        ),
        (
            "bench",
            vec![
                "bench",
                "--backend",
                "cpu",
                "--particles",
                "4",
                "--steps",
                "50",
                "--format",
                "json",
            ]
            .into_iter()
            .map(String::from)
            .collect(),
        ),
    ];
    for (what, args) in &json_cases {
        let mut got = Vec::new();
        each(args, &mut |a, r| got.push(json(a, r)));
        same_keys(what, &got[0], &got[1]);
    }
    // tune's gains and metrics, the same on both: an object in the law's order.
    let mut tunes = Vec::new();
    each(&json_cases[0].1, &mut |a, r| {
        let (text, _) = out(a, r);
        let t: Value = serde_json::from_str(&text).unwrap();
        // In the law's order (serde_json's map sorts them: read the text).
        let g = &t["gains"];
        let want = format!(
            "\"gains\":{{\"ks\":{},\"beta1\":{},\"alpha2\":{}}}",
            g["ks"], g["beta1"], g["alpha2"]
        );
        assert!(text.contains(&want), "{text}");
        tunes.push(t);
    });
    for t in &tunes {
        assert!(t["metrics"]["mrse"].is_number(), "{t}");
        assert!(t["robot"]["joints"].as_array().unwrap().len() == 3, "{t}");
    }
    assert_eq!(tunes[0]["robot"]["model"], "closed-form");
    assert_eq!(tunes[1]["robot"]["model"], "urdf");
    // With an uncertainty set: the nominal plant's metrics and each plant's apart.
    let mut robust_tunes = Vec::new();
    each(&json_cases[1].1, &mut |a, r| robust_tunes.push(json(a, r)));
    for t in &robust_tunes {
        assert!(t["metrics"].is_object(), "{t}");
        assert_eq!(t["metrics_per_plant"].as_array().unwrap().len(), 3, "{t}");
    }

    // Text: the same lines.
    for args in [
        with(&["tune"], &[]),
        with(&["tune"], &["--uncertainty", &train]),
        with(&["study"], &["--runs", "2"]),
        with(&["compare"], &["--runs", "1"]),
        with(
            &["robust"],
            &["--runs", "1", "--uncertainty", &train, "--test", &test],
        ),
    ] {
        let mut got = Vec::new();
        each(&args, &mut |a, r| got.push(out(a, r).0));
        // The paper's gains are a reference method of the paper's arm alone (`robust`).
        let heads = |t: &str| -> Vec<String> {
            line_heads(t)
                .into_iter()
                .filter(|h| h != "paper's")
                .collect()
        };
        assert_eq!(
            heads(&got[0]),
            heads(&got[1]),
            "{args:?}:\n{}\n{}",
            got[0],
            got[1]
        );
    }

    // study: stdout, study.json and summary.json of --out; merge of the same directory.
    let mut studies = Vec::new();
    for (k, r) in robots.iter().enumerate() {
        let d = dir.path().join(format!("study-{k}"));
        let d = d.display().to_string();
        let args = with(
            &["study"],
            &["--runs", "2", "--format", "json", "--out", &d],
        );
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let stdout = json(&a, r);
        let record = read_json(&Path::new(&d).join("study.json"));
        let summary = read_json(&Path::new(&d).join("summary.json"));
        let merged = json(&["merge", "--format", "json", &d], &[]);
        studies.push([stdout, record, summary, merged]);
    }
    for (i, what) in ["study", "study.json", "summary.json", "merge"]
        .iter()
        .enumerate()
    {
        same_keys(what, &studies[0][i], &studies[1][i]);
    }

    // CSV: evaluate's header, simulate's header and its lines on stderr.
    for args in [
        vec!["evaluate", "--gains", "10,1,5", "--horizon", "0.2"],
        vec![
            "evaluate",
            "--gains",
            "10,1,5",
            "--horizon",
            "0.2",
            "--metrics",
        ],
    ] {
        let mut heads = Vec::new();
        each(
            &args.iter().map(|x| x.to_string()).collect::<Vec<_>>(),
            &mut |a, r| heads.push(out(a, r).0.lines().next().unwrap().to_string()),
        );
        assert_eq!(heads[0], heads[1], "{args:?}");
    }
    let mut sims = Vec::new();
    each(
        &["simulate", "--gains", "10,1,5", "--horizon", "0.01"]
            .iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>(),
        &mut |a, r| sims.push(out(a, r)),
    );
    assert_eq!(
        sims[0].0.lines().next().unwrap(),
        "t,q_1,q_2,q_3,q_des_1,q_des_2,q_des_3,e1_1,e1_2,e1_3,tau_1,tau_2,tau_3,qdot_1,qdot_2,qdot_3,qdot_des_1,qdot_des_2,qdot_des_3"
    );
    assert_eq!(
        sims[0].0.lines().next().unwrap(),
        sims[1].0.lines().next().unwrap()
    );
    assert_eq!(line_heads(&sims[0].1), line_heads(&sims[1].1));
    assert_eq!(sims[0].1.lines().count(), 2, "{}", sims[0].1);
}
