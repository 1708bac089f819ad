//! Robots that no physical body makes, refused in one line naming the link or joint as
//! MuJoCo's compiler refuses them (a moving body without mass or with an inertia that is not
//! positive definite, a negative mass or principal moment, a joint's lower limit above its
//! upper, a number that is not finite), through the command line: a non-zero exit, one line,
//! no panic, nothing written. A link whose principal moments break the triangle inequality is
//! accepted with one warning naming it.

mod common;

use rise_pso::model::urdf::{parse, UrdfOptions};

/// A two-joint arm: `l1` and `l2` are the links' `<inertial>` (or ""), `limit_b` joint b's
/// `<limit>` attributes, `tool` the `<inertial>` of a link fixed to l2.
fn arm(l1: &str, l2: &str, limit_b: &str, tool: &str) -> String {
    format!(
        r#"<robot name="two">
      <link name="base"/>
      <joint name="a" type="revolute"><parent link="base"/><child link="l1"/>
        <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="20" velocity="2"/></joint>
      <link name="l1">{l1}</link>
      <joint name="b" type="revolute"><parent link="l1"/><child link="l2"/>
        <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/><limit {limit_b} effort="10" velocity="2"/></joint>
      <link name="l2">{l2}</link>
      <joint name="t" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0.2 0 0"/></joint>
      <link name="tool">{tool}</link>
    </robot>"#
    )
}

fn inertial(mass: &str, ixx: &str, iyy: &str, izz: &str, ixy: &str) -> String {
    format!(
        r#"<inertial><origin xyz="0.1 0 0"/><mass value="{mass}"/>
        <inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="{ixy}" ixz="0" iyz="0"/></inertial>"#
    )
}

fn good() -> String {
    inertial("1", "0.01", "0.02", "0.025", "0")
}

const LIMIT: &str = r#"lower="-2" upper="2""#;

/// The cases refused, each with what its one line must say.
fn refused() -> Vec<(&'static str, String, Vec<&'static str>)> {
    let g = good();
    vec![
        (
            "a massless tip link",
            arm(&g, &inertial("0", "0.01", "0.02", "0.025", "0"), LIMIT, ""),
            vec!["joint 'b' moves link 'l2'", "has mass 0 kg"],
        ),
        (
            "a moving link with no <inertial> between two with one",
            arm("", &g, LIMIT, ""),
            vec!["joint 'a' moves link 'l1'", "has mass 0 kg"],
        ),
        (
            "a point mass as the only thing a joint moves",
            arm(&g, &inertial("1", "0", "0", "0", "0"), LIMIT, ""),
            vec!["link 'l2'", "not positive definite"],
        ),
        (
            "a negative mass on a fixed link",
            arm(
                &g,
                &g,
                LIMIT,
                &inertial("-0.5", "0.001", "0.001", "0.001", "0"),
            ),
            vec!["link 'tool'", "mass -0.5 < 0"],
        ),
        (
            "a negative principal moment",
            arm(&inertial("1", "-0.01", "0.02", "0.025", "0"), &g, LIMIT, ""),
            vec!["link 'l1'", "negative principal moment"],
        ),
        (
            "a negative principal moment off the diagonal (eigenvalues -0.01, 0.03)",
            arm(
                &g,
                &g,
                LIMIT,
                &inertial("0.2", "0.01", "0.01", "0.02", "0.02"),
            ),
            vec!["link 'tool'", "negative principal moment"],
        ),
        (
            "a lower limit above the upper",
            arm(&g, &g, r#"lower="1" upper="-1""#, ""),
            vec!["joint 'b'", "lower limit 1 is above the upper limit -1"],
        ),
        (
            "a lower limit and no upper (which is 0)",
            arm(&g, &g, r#"lower="0.5""#, ""),
            vec!["joint 'b'", "lower limit 0.5 is above the upper limit 0"],
        ),
        (
            "a mass that is not a number",
            arm(
                &g,
                &inertial("nan", "0.01", "0.02", "0.025", "0"),
                LIMIT,
                "",
            ),
            vec!["link 'l2' mass", "not a finite number"],
        ),
        (
            "an inertia that overflows",
            arm(&inertial("1", "1e400", "0.02", "0.025", "0"), &g, LIMIT, ""),
            vec!["link 'l1' inertia ixx", "not a finite number"],
        ),
        (
            "an infinite limit",
            arm(&g, &g, r#"lower="-inf" upper="2""#, ""),
            vec!["joint 'b' limit lower", "not a finite number"],
        ),
    ]
}

#[test]
fn impossible_robots_are_one_line_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    for (k, (what, text, expect)) in refused().into_iter().enumerate() {
        let path = dir.path().join(format!("case{k}.urdf"));
        std::fs::write(&path, &text).unwrap();
        let p = path.display().to_string();
        let out = dir.path().join(format!("out{k}"));
        let o_arg = out.display().to_string();
        let runs: [Vec<&str>; 4] = [
            vec!["robot", "--urdf", &p],
            vec![
                "tune",
                "--urdf",
                &p,
                "--backend",
                "cpu",
                "--particles",
                "4",
                "--iterations",
                "1",
            ],
            vec![
                "simulate", "--urdf", &p, "--gains", "1,1,1", "--out", &o_arg,
            ],
            vec!["study", "--urdf", &p, "--runs", "1", "--out", &o_arg],
        ];
        for args in runs {
            let o = common::run(&args);
            let e = common::stderr(&o);
            assert!(!o.status.success(), "{what}: {args:?} was accepted");
            assert!(!e.contains("panicked"), "{what}: {e}");
            assert_eq!(e.trim().lines().count(), 1, "{what}: {args:?}: {e}");
            assert!(e.contains(&p), "{what}: the line names the file: {e}");
            for x in &expect {
                assert!(e.contains(x), "{what}: {args:?}: want {x:?} in {e}");
            }
            assert!(
                common::stdout(&o).is_empty(),
                "{what}: {}",
                common::stdout(&o)
            );
            assert!(!out.exists(), "{what}: {args:?} wrote {}", out.display());
        }
        // The library says the same.
        let e = parse(&text, "x.urdf", &UrdfOptions::default())
            .unwrap_err()
            .to_string();
        assert!(expect.iter().all(|x| e.contains(x)), "{what}: {e}");
    }
}

#[test]
fn what_the_checks_let_through() {
    let g = good();
    for (what, text) in [
        ("the good arm", arm(&g, &g, LIMIT, "")),
        (
            "a massless fixed link with zero inertia (a tool frame)",
            arm(&g, &g, LIMIT, &inertial("0", "0", "0", "0", "0")),
        ),
        (
            "a point mass fixed to a body that has inertia",
            arm(&g, &g, LIMIT, &inertial("0.3", "0", "0", "0", "0")),
        ),
        (
            "equal limits",
            arm(&g, &g, r#"lower="0.5" upper="0.5""#, ""),
        ),
        (
            "a thin disc (A + B = C) turned off its axes",
            arm(
                &g,
                &g,
                LIMIT,
                r#"<inertial><origin rpy="0.4 -1.2 2.1"/><mass value="0.2"/>
                <inertia ixx="0.0025" iyy="0.0025" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial>"#,
            ),
        ),
    ] {
        let m = parse(&text, "ok.urdf", &UrdfOptions::default())
            .unwrap_or_else(|e| panic!("{what}: {e}"));
        assert!(m.warnings.is_empty(), "{what}: {:?}", m.warnings);
    }
}

#[test]
fn a_link_that_breaks_the_triangle_inequality_is_one_warning_naming_it() {
    // l2's principal moments 0.01 + 0.02 < 0.04 (turned off its axes by the inertial's rpy).
    let bad = r#"<inertial><origin xyz="0.1 0 0" rpy="0.3 0.2 -0.7"/><mass value="1"/>
        <inertia ixx="0.01" iyy="0.02" izz="0.04" ixy="0" ixz="0" iyz="0"/></inertial>"#;
    let text = arm(&good(), bad, LIMIT, "");
    let m = parse(&text, "tri.urdf", &UrdfOptions::default()).unwrap();
    assert_eq!(m.warnings.len(), 1, "{:?}", m.warnings);
    let w = &m.warnings[0];
    assert!(
        w.contains("tri.urdf: link 'l2'") && w.contains("A + B >= C") && w.contains("1.000000e-2"),
        "{w}"
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tri.urdf");
    std::fs::write(&path, &text).unwrap();
    let p = path.display().to_string();
    let once = |args: &[&str]| {
        let o = common::run(args);
        let e = common::stderr(&o);
        assert!(o.status.success(), "{args:?}: {e}");
        let lines: Vec<&str> = e.lines().filter(|l| l.contains("link 'l2'")).collect();
        assert_eq!(lines.len(), 1, "{args:?}: {e}");
        assert!(
            lines[0].starts_with("rise-pso: warning: ") && lines[0].contains(&p),
            "{e}"
        );
    };
    once(&["robot", "--urdf", &p]);
    once(&["robot", "--urdf", &p, "--format", "json"]);
    let quick = [
        "--backend",
        "cpu",
        "--particles",
        "4",
        "--iterations",
        "2",
        "--horizon",
        "0.2",
    ];
    let mut tune = vec!["tune", "--urdf", &p, "--controller", "pd"];
    tune.extend(quick);
    once(&tune);
    let mut compare = vec![
        "compare",
        "--urdf",
        &p,
        "--runs",
        "1",
        "--controllers",
        "pd,smc-sat",
    ];
    compare.extend(quick);
    once(&compare);
    once(&[
        "evaluate",
        "--urdf",
        &p,
        "--controller",
        "pd",
        "--gains",
        "5,1",
        "--horizon",
        "0.2",
    ]);
    once(&["config", "--print-default", "--urdf", &p]);
}

#[test]
fn the_shipped_robots_load_without_warnings() {
    for (file, tip) in [
        ("paper_arm.urdf", None),
        ("ur5.urdf", None),
        ("panda.urdf", Some("panda_hand")),
    ] {
        let text = std::fs::read_to_string(common::data(&format!("urdf/{file}"))).unwrap();
        let o = UrdfOptions {
            tip: tip.map(str::to_string),
            ..UrdfOptions::default()
        };
        let m = parse(&text, file, &o).unwrap_or_else(|e| panic!("{file}: {e}"));
        assert!(m.warnings.is_empty(), "{file}: {:?}", m.warnings);
    }
}

#[test]
fn a_perturbed_plant_without_inertia_is_refused_by_the_model_s_own_check() {
    // The check lives on ChainModel: a plant of an uncertainty set (or a chain from another
    // reader) meets it too.
    let text = std::fs::read_to_string(common::data("urdf/paper_arm.urdf")).unwrap();
    let m = parse(&text, "paper_arm.urdf", &UrdfOptions::default()).unwrap();
    let e = m
        .perturbed(&[], &[0.0, -1.0, 0.0], 0.0, "plant 2")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("plant 2")
            && e.contains("joint 'joint2': its body has an inertia")
            && e.contains("not positive definite"),
        "{e}"
    );
    let e = m
        .perturbed(&[0.0, 0.0, -1.0], &[], 0.0, "plant 3")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("plant 3") && e.contains("joint 'joint3': its body has mass 0 kg"),
        "{e}"
    );
    assert!(m
        .perturbed(&[0.0, -0.5, 0.0], &[0.3], 0.2, "plant 4")
        .is_ok());
}
