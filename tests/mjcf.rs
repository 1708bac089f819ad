//! MJCF robots through the commands: `evaluate --shipped` (the gains the actuators ship,
//! evaluated as the position servo per joint, and what it refuses, one line each), and
//! `config --print-default --mjcf`.

mod common;

const PANDA: &str = "mjcf/panda_nohand.xml";

fn panda() -> String {
    common::data(PANDA).display().to_string()
}

/// `--shipped` equals `--controller position --per-joint --gains` of Menagerie's kp and kv =
/// kp/10, bit for bit, every metric; the header names each gain per joint.
#[test]
fn shipped_gains_are_the_position_servo_of_menageries_panda() {
    let p = panda();
    let base = [
        "evaluate",
        "--mjcf",
        &p,
        "--backend",
        "cpu",
        "--horizon",
        "0.5",
        "--metrics",
    ];
    let mut shipped = base.to_vec();
    shipped.push("--shipped");
    let o = common::run(&shipped);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let kp = [4500.0, 4500.0, 3500.0, 3500.0, 2000.0, 2000.0, 2000.0];
    let gains: Vec<String> = kp
        .iter()
        .chain(kp.map(|k| k / 10.0).iter())
        .map(|v| v.to_string())
        .collect();
    let gains = gains.join(",");
    let mut by_hand = base.to_vec();
    by_hand.extend(["--controller", "position", "--per-joint", "--gains", &gains]);
    let h = common::run(&by_hand);
    assert!(h.status.success(), "{}", common::stderr(&h));
    let text = common::stdout(&o);
    assert_eq!(text, common::stdout(&h));
    let header = text.lines().next().unwrap();
    assert!(
        header.starts_with("kp_1,kp_2,kp_3,kp_4,kp_5,kp_6,kp_7,kv_1,") && header.contains(",mrse,"),
        "{header}"
    );
    assert!(text
        .lines()
        .nth(1)
        .unwrap()
        .starts_with("4500,4500,3500,3500,2000,2000,2000,450,"));
}

#[test]
fn shipped_refuses_what_ships_no_servo_gains() {
    let dir = tempfile::tempdir().unwrap();
    let motor = dir.path().join("motor.xml");
    std::fs::write(
        &motor,
        r#"<mujoco model="m"><worldbody><body name="l1">
             <inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.02 0.025"/>
             <joint name="a" axis="0 0 1"/></body></worldbody>
           <actuator><motor name="drive" joint="a" gear="2"/></actuator></mujoco>"#,
    )
    .unwrap();
    let bare = dir.path().join("bare.xml");
    std::fs::write(
        &bare,
        r#"<mujoco model="b"><worldbody><body name="l1">
             <inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.02 0.025"/>
             <joint name="a" axis="0 0 1"/></body></worldbody></mujoco>"#,
    )
    .unwrap();
    let (m, b, p) = (
        motor.display().to_string(),
        bare.display().to_string(),
        panda(),
    );
    let urdf = common::data("urdf/paper_arm.urdf").display().to_string();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec![], "needs a URDF or MJCF robot"),
        (vec!["--urdf", &urdf], "a URDF has no actuators"),
        (
            vec!["--mjcf", &m],
            "actuator 'drive' (<motor>) is not a position servo",
        ),
        (vec!["--mjcf", &b], "joint 'a' has no actuator"),
        (
            vec!["--mjcf", &p, "--controller", "pd"],
            "not controller.kind = \"pd\"",
        ),
        (vec!["--mjcf", &p, "--gains", "1,2"], "cannot be used with"),
    ];
    for (extra, want) in cases {
        let mut args = vec![
            "evaluate",
            "--shipped",
            "--backend",
            "cpu",
            "--horizon",
            "0.1",
        ];
        args.extend(extra.iter().copied());
        let o = common::run(&args);
        let e = common::stderr(&o);
        assert!(!o.status.success(), "{args:?}");
        assert!(o.stdout.is_empty(), "{args:?}");
        assert_eq!(e.trim_end().lines().count(), 1, "{args:?}: {e}");
        assert!(e.contains(want), "{args:?}: {e}");
    }
}

/// `config --print-default --mjcf` writes a template that loads back as the defaults: the same
/// costs as the flag alone, the file's timestep and armature shown.
#[test]
fn the_mjcf_template_loads_back_as_the_defaults() {
    let dir = tempfile::tempdir().unwrap();
    let p = panda();
    let o = common::run(&["config", "--print-default", "--mjcf", &p]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let text = common::stdout(&o);
    assert!(
        text.contains("dt = 0.002\n") && text.contains("torque_limit = \"file\""),
        "{text}"
    );
    assert!(
        text.contains("# armature = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]"),
        "{text}"
    );
    let cfg = dir.path().join("panda.toml");
    std::fs::write(&cfg, &text).unwrap();
    let c = cfg.display().to_string();
    let eval = |src: &[&str]| {
        let mut args = vec![
            "evaluate",
            "--backend",
            "cpu",
            "--horizon",
            "1",
            "--gains",
            "20,5,10",
        ];
        args.extend(src);
        let o = common::run(&args);
        assert!(o.status.success(), "{}", common::stderr(&o));
        common::stdout(&o)
    };
    assert_eq!(eval(&["--config", &c]), eval(&["--mjcf", &p]));
}
