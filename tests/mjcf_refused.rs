//! MJCF files the reader refuses, each in one line naming the element, through the command
//! line: a non-zero exit, one line on stderr, no panic, nothing on stdout, nothing written.

mod common;

use std::path::Path;

use rise_pso::model::mjcf::{parse, MjcfOptions};

const GOOD: &str = r#"<inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.02 0.025"/>"#;

/// A two-joint arm: `b1` and `b2` go inside the bodies (after their inertials), `j1` into
/// joint a's attributes, `after` after the worldbody.
fn arm(b1: &str, j1: &str, b2: &str, after: &str) -> String {
    format!(
        r#"<mujoco model="two">
      <worldbody>
        <body name="l1" pos="0 0 0.1">
          {GOOD}<joint name="a" axis="0 0 1" {j1}/>{b1}
          <body name="l2" pos="0.3 0 0">
            <joint name="b" axis="0 1 0"/>{b2}
          </body>
        </body>
      </worldbody>
      {after}
    </mujoco>"#
    )
}

/// The cases refused: what, the file's text, extra flags, what the one line must say.
fn refused() -> Vec<(&'static str, String, Vec<&'static str>, Vec<&'static str>)> {
    let g = GOOD;
    let none: Vec<&str> = Vec::new();
    vec![
        ("not XML", "<mujoco".into(), none.clone(), vec!["not XML"]),
        (
            "not <mujoco>",
            "<robot name=\"r\"/>".into(),
            none.clone(),
            vec!["the root element is <robot>, not <mujoco>"],
        ),
        (
            "an unknown tip",
            arm("", "", g, ""),
            vec!["--tip", "nowhere"],
            vec!["the tip body 'nowhere' is not in the MJCF"],
        ),
        (
            "a free joint on the chain",
            arm("", "", &format!("{g}<body name=\"l3\"><freejoint/>{g}<body name=\"l4\">{g}<joint name=\"c\"/></body></body>"), ""),
            none.clone(),
            vec!["<body name=\"l3\">", "a free joint"],
        ),
        (
            "a ball joint on the chain",
            arm("", "", &format!("{g}<body name=\"l3\">{g}<joint name=\"s\" type=\"ball\"/><body name=\"l4\">{g}<joint name=\"c\"/></body></body>"), ""),
            none.clone(),
            vec!["<body name=\"l3\">", "a ball joint ('s')"],
        ),
        (
            "two joints in a chain body",
            arm("", "", &format!("{g}<joint name=\"b2\"/>"), ""),
            none.clone(),
            vec!["<body name=\"l2\">", "2 joints"],
        ),
        (
            "a moving body without <inertial> but with geoms",
            arm("", "", r#"<geom type="sphere" size="0.1"/>"#, ""),
            none.clone(),
            vec!["<body name=\"l2\">", "inertiafromgeom", "give it an <inertial>"],
        ),
        (
            "a body lumped into the chain without <inertial> but with geoms",
            arm("", "", &format!(r#"{g}<body name="tool" pos="0.1 0 0"><geom type="sphere" size="0.1"/></body>"#), ""),
            vec!["--tip", "l2"],
            vec!["<body name=\"tool\">", "inertiafromgeom"],
        ),
        (
            "a negative mass",
            arm("", "", r#"<inertial pos="0 0 0" mass="-1" diaginertia="1 1 1"/>"#, ""),
            none.clone(),
            vec!["<body name=\"l2\">", "mass -1 < 0"],
        ),
        (
            "a negative principal moment",
            arm("", "", r#"<inertial pos="0 0 0" mass="1" fullinertia="0.01 0.01 0.01 0.05 0 0"/>"#, ""),
            none.clone(),
            vec!["<body name=\"l2\">", "negative principal moment"],
        ),
        (
            "an actuator on a joint the model does not have",
            arm("", "", g, r#"<actuator><motor name="m" joint="nope"/></actuator>"#),
            none.clone(),
            vec!["<motor name=\"m\">", "joint 'nope' is not in the model"],
        ),
        (
            "an actuator through a tendon",
            arm("", "", g, r#"<actuator><motor name="m" tendon="t"/></actuator>"#),
            none.clone(),
            vec!["<motor name=\"m\">", "through a tendon"],
        ),
        (
            "an actuator through a site",
            arm("", "", g, r#"<actuator><general name="m" site="s"/></actuator>"#),
            none.clone(),
            vec!["<general name=\"m\">", "through a site"],
        ),
        (
            "a tendon on a chain joint",
            arm("", "", g, r#"<tendon><fixed name="t"><joint joint="a" coef="1"/></fixed></tendon>"#),
            none.clone(),
            vec!["<tendon>", "<fixed name=\"t\">", "joint=\"a\""],
        ),
        (
            "an equality on a chain joint",
            arm("", "", g, r#"<equality><joint name="e" joint1="a" joint2="b"/></equality>"#),
            none.clone(),
            vec!["<equality>", "<joint name=\"e\">", "joint1=\"a\""],
        ),
        (
            "joint stiffness on the chain",
            arm("", r#"stiffness="5""#, g, ""),
            none.clone(),
            vec!["<joint name=\"a\">", "stiffness 5 on the chain is not modelled"],
        ),
        (
            "a joint ref on the chain",
            arm("", r#"ref="10""#, g, ""),
            none.clone(),
            vec!["<joint name=\"a\">", "ref", "not modelled"],
        ),
        (
            "gravcomp on the chain",
            arm("", "", g, "").replace(r#"<body name="l2""#, r#"<body name="l2" gravcomp="1""#),
            none.clone(),
            vec!["<body name=\"l2\">", "gravcomp 1 on the chain is not modelled"],
        ),
        (
            "an unreadable include",
            arm("", "", g, r#"<include file="missing.xml"/>"#),
            none.clone(),
            vec!["<include file=\"missing.xml\">", "cannot read"],
        ),
        (
            "gravity not along -z",
            arm("", "", g, r#"<option gravity="0 -9.81 0"/>"#),
            none.clone(),
            vec!["<option> gravity", "along -z"],
        ),
    ]
}

#[test]
fn refused_files_are_one_line_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    for (k, (what, text, flags, expect)) in refused().into_iter().enumerate() {
        let path = dir.path().join(format!("case{k}.xml"));
        std::fs::write(&path, &text).unwrap();
        let p = path.display().to_string();
        let out = dir.path().join(format!("out{k}"));
        let o_arg = out.display().to_string();
        let runs: [Vec<&str>; 3] = [
            vec!["robot", "--mjcf", &p],
            vec![
                "tune",
                "--mjcf",
                &p,
                "--backend",
                "cpu",
                "--particles",
                "4",
                "--iterations",
                "1",
            ],
            vec![
                "simulate", "--mjcf", &p, "--gains", "1,1,1", "--out", &o_arg,
            ],
        ];
        for mut args in runs {
            args.extend(flags.iter().copied());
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
        let options = MjcfOptions {
            tip: flags.get(1).map(|t| t.to_string()),
            ..MjcfOptions::default()
        };
        let e = parse(&text, "x.xml", dir.path(), &options)
            .unwrap_err()
            .to_string();
        assert!(expect.iter().all(|x| e.contains(x)), "{what}: {e}");
    }
}

#[test]
fn the_good_arm_and_its_variants_are_read() {
    let dir = Path::new(".");
    for (what, text) in [
        ("the good arm", arm("", "", GOOD, "")),
        (
            "a tendon and an equality off the chain, a free body in the scene",
            arm("", "", GOOD, r#"<tendon><fixed name="t"><joint joint="x" coef="1"/></fixed></tendon>"#)
                .replace(
                    "</worldbody>",
                    &format!(r#"<body name="box">{GOOD}<freejoint/><body name="lid">{GOOD}<joint name="x"/></body></body></worldbody>"#),
                ),
        ),
    ] {
        let m = parse(&text, "ok.xml", dir, &MjcfOptions { tip: Some("l2".into()), ..MjcfOptions::default() })
            .unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_eq!(m.model.joints(), 2, "{what}");
        assert_eq!(m.timestep, 0.002, "{what}");
        assert_eq!(m.integrator, "Euler", "{what}");
        assert_eq!(m.model.gravity, 9.81, "{what}");
    }
}
