//! A robot from a file writes its `settings` (tune, study, compare, robust) so that they reload
//! as its configuration: the settings of `tune --format json`, written back as TOML, give the
//! same best gains the same metrics, bit for bit, on the CLI's `evaluate`. What
//! `rise_pso.mujoco.rollout` and an export read.

mod common;
use common::*;

/// `settings` as a TOML file.
fn as_toml(settings: &serde_json::Value, path: &std::path::Path) {
    let v: toml::Value = serde_json::from_value(settings.clone()).unwrap();
    std::fs::write(path, toml::to_string(&v).unwrap()).unwrap();
}

fn gains_arg(j: &serde_json::Value) -> String {
    j["gains"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| format!("{:?}", v.as_f64().unwrap()))
        .collect::<Vec<_>>()
        .join(",")
}

#[test]
fn a_chains_settings_reload_to_the_same_run() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    // A relative trajectory file, a disturbance, offsets, a list of limits, a payload and an
    // armature: each must survive the round trip.
    std::fs::write(
        dir.join("q.csv"),
        "t,q1,q2,q3\n0,0,0,0\n0.1,0.1,0.05,0\n0.2,0.2,0.1,0.05\n0.3,0.25,0.1,0.1\n0.4,0.3,0.12,0.1\n",
    )
    .unwrap();
    let arm = data("urdf/paper_arm.urdf");
    let mjcf = data("mjcf/panda_nohand.xml");
    let cases = [
        format!(
            "[robot]\nurdf = {arm:?}\narmature = 0.01\npayload = 0.2\n[scenario]\nhorizon = 0.4\n\
             [scenario.desired]\nfile = \"q.csv\"\n[scenario.disturbance]\namplitude = [0.5, 0.2, 0.1]\n\
             frequency = [2.0, 1.0, 3.0]\nphase = [0.0, 0.0, 1.0]\n[scenario.initial_offset]\n\
             q = [0.01, 0.0, -0.01]\nqdot = [0.0, 0.0, 0.0]\n[controller]\ntorque_limit = [40.0, 20.0, 10.0]\n\
             anti_windup = \"conditional\"\nsample_period = 0.002\n"
        ),
        format!(
            "[robot]\nmjcf = {mjcf:?}\n[scenario]\nhorizon = 0.3\nstart = \"trajectory\"\n\
             [controller]\nkind = \"position\"\nper_joint = true\n[controller.position]\n\
             lower = [0.0, 0.0]\nupper = [5000.0, 500.0]\n"
        ),
        format!(
            "[robot]\nmjcf = {mjcf:?}\n[scenario]\nhorizon = 0.3\nintegrator = \"rk4\"\ndt = 0.001\n\
             [controller]\nkind = \"pd\"\nper_joint = true\n"
        ),
    ];
    for (k, case) in cases.iter().enumerate() {
        let cfg = dir.join(format!("case{k}.toml"));
        std::fs::write(&cfg, case).unwrap();
        let cfg = cfg.to_str().unwrap();
        let tuned = run_json(&[
            "--quiet",
            "tune",
            "--config",
            cfg,
            "--backend",
            "cpu",
            "--particles",
            "6",
            "--iterations",
            "2",
            "--format",
            "json",
        ]);
        let back = dir.join(format!("back{k}.toml"));
        as_toml(&tuned["settings"], &back);
        let gains = gains_arg(&tuned);
        let eval = |c: &str| {
            let o = run(&[
                "--quiet",
                "evaluate",
                "--config",
                c,
                "--gains",
                &gains,
                "--metrics",
                "--backend",
                "cpu",
            ]);
            assert!(o.status.success(), "case {k}: {}", stderr(&o));
            String::from_utf8(o.stdout).unwrap()
        };
        let (want, got) = (eval(cfg), eval(back.to_str().unwrap()));
        assert_eq!(got, want, "case {k}: settings {}", tuned["settings"]);
        // The settings name the file by its absolute path and write the integrator out.
        let s = &tuned["settings"];
        let file = s["robot"]["urdf"]
            .as_str()
            .or(s["robot"]["mjcf"].as_str())
            .unwrap();
        assert!(std::path::Path::new(file).is_absolute(), "{s}");
        assert!(s["scenario"]["integrator"].is_string(), "{s}");
    }
}
