//! Robots from URDF files on the CPU reference, checked against what is not the chain's own
//! code: the paper's closed form (its arm written as a URDF), the recursive Newton–Euler
//! algorithm against the articulated-body one on random chains, energy along a free motion,
//! lumping and rotated inertias against the same robot written out by hand. Pinocchio checks
//! the same in python/tests/test_urdf_pinocchio.py.

#![allow(clippy::needless_range_loop)]

mod common;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rise_pso::model::chain::{Chain, ChainModel};
use rise_pso::model::dynamics::Dynamics;
use rise_pso::model::robot::{forward_dynamics, inertia_matrix, Plant, RobotParams};
use rise_pso::model::urdf::{parse, UrdfOptions};

fn paper_urdf() -> String {
    std::fs::read_to_string(common::data("urdf/paper_arm.urdf")).unwrap()
}

fn load(text: &str, o: &UrdfOptions) -> ChainModel {
    parse(text, "test.urdf", o).unwrap()
}

fn rel(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt();
    let n: f64 = b.iter().map(|y| y * y).sum::<f64>().sqrt();
    d / n.max(1.0)
}

/// Solves A x = b by Gaussian elimination with partial pivoting (the test's own).
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for k in 0..n {
        let p = (k..n)
            .max_by(|&i, &j| a[i][k].abs().total_cmp(&a[j][k].abs()))
            .unwrap();
        a.swap(k, p);
        b.swap(k, p);
        for i in k + 1..n {
            let f = a[i][k] / a[k][k];
            for j in k..n {
                a[i][j] -= f * a[k][j];
            }
            b[i] -= f * b[k];
        }
    }
    let mut x = vec![0.0; n];
    for k in (0..n).rev() {
        let s: f64 = (k + 1..n).map(|j| a[k][j] * x[j]).sum();
        x[k] = (b[k] - s) / a[k][k];
    }
    x
}

#[test]
fn the_paper_arm_as_urdf_is_the_closed_form() {
    for payload in [0.0, 0.7] {
        let o = UrdfOptions {
            tip: Some("tool".into()),
            payload,
            ..UrdfOptions::default()
        };
        let m = load(&paper_urdf(), &o);
        assert_eq!(m.joint_names(), ["joint1", "joint2", "joint3"]);
        let chain = Chain::<3>::new(&m).unwrap();
        let plant = Plant::new(&RobotParams {
            payload,
            ..RobotParams::default()
        });
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut worst = [0.0f64; 3];
        for _ in 0..200 {
            let q: [f64; 3] = std::array::from_fn(|_| rng.random_range(-3.0..3.0));
            let qd: [f64; 3] = std::array::from_fn(|_| rng.random_range(-3.0..3.0));
            let tau: [f64; 3] = std::array::from_fn(|_| rng.random_range(-20.0..20.0));
            let td: [f64; 3] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
            let mm = chain.mass_matrix(&q);
            let closed = inertia_matrix(&plant, &q);
            let a: Vec<f64> = mm.iter().flatten().copied().collect();
            let b: Vec<f64> = (0..9).map(|k| closed[(k / 3, k % 3)]).collect();
            worst[0] = worst[0].max(rel(&a, &b));
            // h = τ − M q̈ at any q̈: the closed form's q̈ under τ gives h.
            let acc = forward_dynamics(&plant, &q, &qd, &tau, &[0.0; 3]);
            let h_closed: Vec<f64> = (0..3)
                .map(|i| tau[i] - (0..3).map(|j| closed[(i, j)] * acc[j]).sum::<f64>())
                .collect();
            worst[1] = worst[1].max(rel(&chain.bias(&q, &qd), &h_closed));
            let aba = chain.forward_dynamics(&q, &qd, &tau, &td);
            let cf = forward_dynamics(&plant, &q, &qd, &tau, &td);
            worst[2] = worst[2].max(rel(&aba, &cf));
        }
        assert!(
            worst.iter().all(|w| *w < 1e-12),
            "payload {payload}: M, h, q̈ relative {worst:?}"
        );
    }
}

/// A random serial chain of `n` moving joints as URDF text: random axes (some prismatic),
/// origins, rotated inertial frames, fixed links between and after the moving joints, a locked
/// branch (two fingers) at the end, damping and friction.
fn random_urdf(rng: &mut ChaCha8Rng, n: usize) -> String {
    let mut s = String::from("<robot name=\"random\">\n<link name=\"l0\"/>\n");
    let mut parent = "l0".to_string();
    let f = |rng: &mut ChaCha8Rng, lo: f64, hi: f64| rng.random_range(lo..hi);
    let inertial = |rng: &mut ChaCha8Rng| {
        let (a, b, c) = (f(rng, 0.01, 0.2), f(rng, 0.01, 0.2), f(rng, 0.01, 0.2));
        format!(
            "<inertial><origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/><mass value=\"{}\"/>\
             <inertia ixx=\"{}\" ixy=\"{}\" ixz=\"{}\" iyy=\"{}\" iyz=\"{}\" izz=\"{}\"/></inertial>",
            f(rng, -0.2, 0.2),
            f(rng, -0.2, 0.2),
            f(rng, -0.2, 0.2),
            f(rng, -3.0, 3.0),
            f(rng, -1.5, 1.5),
            f(rng, -3.0, 3.0),
            f(rng, 0.2, 3.0),
            a + b,
            f(rng, -0.005, 0.005),
            f(rng, -0.005, 0.005),
            b + c,
            f(rng, -0.005, 0.005),
            a + c
        )
    };
    let origin = |rng: &mut ChaCha8Rng| {
        format!(
            "<origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/>",
            f(rng, -0.3, 0.3),
            f(rng, -0.3, 0.3),
            f(rng, -0.3, 0.3),
            f(rng, -3.0, 3.0),
            f(rng, -1.5, 1.5),
            f(rng, -3.0, 3.0)
        )
    };
    for i in 1..=n {
        let kind = if rng.random_range(0..4) == 0 {
            "prismatic"
        } else {
            "revolute"
        };
        let child = format!("l{i}");
        s += &format!(
            "<joint name=\"j{i}\" type=\"{kind}\"><parent link=\"{parent}\"/><child link=\"{child}\"/>{}\
             <axis xyz=\"{} {} {}\"/><limit lower=\"-2\" upper=\"2\" effort=\"50\" velocity=\"3\"/>\
             <dynamics damping=\"{}\" friction=\"{}\"/></joint>\n",
            origin(rng),
            f(rng, -1.0, 1.0),
            f(rng, -1.0, 1.0),
            f(rng, -1.0, 1.0),
            f(rng, 0.0, 0.5),
            f(rng, 0.0, 0.3)
        );
        s += &format!("<link name=\"{child}\">{}</link>\n", inertial(rng));
        parent = child;
        if rng.random_range(0..2) == 0 {
            // A fixed link in between.
            let fixed = format!("f{i}");
            s += &format!(
                "<joint name=\"fj{i}\" type=\"fixed\"><parent link=\"{parent}\"/><child link=\"{fixed}\"/>{}</joint>\n",
                origin(rng)
            );
            s += &format!("<link name=\"{fixed}\">{}</link>\n", inertial(rng));
            parent = fixed;
        }
    }
    for k in 1..=2 {
        s += &format!(
            "<joint name=\"finger{k}\" type=\"prismatic\"><parent link=\"{parent}\"/><child link=\"finger{k}\"/>{}\
             <axis xyz=\"0 1 0\"/><limit lower=\"0\" upper=\"0.04\" effort=\"20\" velocity=\"0.2\"/></joint>\n",
            origin(rng)
        );
        s += &format!("<link name=\"finger{k}\">{}</link>\n", inertial(rng));
    }
    s += "</robot>\n";
    s
}

fn check_random_chain<const N: usize>(seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let text = random_urdf(&mut rng, N);
    let tip = if text.contains(&format!("\"f{N}\"")) {
        format!("f{N}")
    } else {
        format!("l{N}")
    };
    let o = UrdfOptions {
        tip: Some(tip),
        armature: vec![0.05],
        payload: 0.3,
        ..UrdfOptions::default()
    };
    let m = load(&text, &o);
    assert_eq!(m.joints(), N);
    let chain = Chain::<N>::new(&m).unwrap();
    let mut worst = 0.0f64;
    for _ in 0..50 {
        let q: [f64; N] = std::array::from_fn(|_| rng.random_range(-2.0..2.0));
        let qd: [f64; N] = std::array::from_fn(|_| rng.random_range(-2.0..2.0));
        let tau: [f64; N] = std::array::from_fn(|_| rng.random_range(-10.0..10.0));
        let td: [f64; N] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let mm = chain.mass_matrix(&q);
        for i in 0..N {
            for j in 0..N {
                assert!((mm[i][j] - mm[j][i]).abs() <= 1e-12 * mm[i][i].abs().max(1.0));
            }
        }
        let h = chain.bias(&q, &qd);
        let rhs: Vec<f64> = (0..N)
            .map(|j| {
                let b = &m.bodies[j];
                tau[j] - td[j] - h[j] - b.damping * qd[j] - b.friction * qd[j].signum()
            })
            .collect();
        let expect = solve(mm.iter().map(|r| r.to_vec()).collect(), rhs);
        let aba = chain.forward_dynamics(&q, &qd, &tau, &td);
        worst = worst.max(rel(&aba, &expect));
    }
    assert!(
        worst < 1e-10,
        "{N} joints, seed {seed}: ABA vs RNEA {worst:e}"
    );
}

#[test]
fn articulated_body_equals_newton_euler_on_random_chains() {
    for seed in 0..4 {
        check_random_chain::<1>(seed);
        check_random_chain::<2>(seed);
        check_random_chain::<6>(seed);
        check_random_chain::<7>(seed);
        check_random_chain::<12>(seed);
    }
}

#[test]
fn energy_is_conserved_without_gravity_damping_or_torque() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let text = random_urdf(&mut rng, 6);
    let o = UrdfOptions {
        gravity: 0.0,
        friction: false,
        tip: Some("finger1".into()),
        ..UrdfOptions::default()
    };
    // The tip behind a prismatic finger: the chain has 7 joints, the other finger locked.
    let m = load(&text, &o);
    assert_eq!(m.joints(), 7);
    let chain = Chain::<7>::new(&m).unwrap();
    let energy = |q: &[f64; 7], v: &[f64; 7]| {
        let mm = chain.mass_matrix(q);
        0.5 * (0..7)
            .map(|i| (0..7).map(|j| v[i] * mm[i][j] * v[j]).sum::<f64>())
            .sum::<f64>()
    };
    let mut q = [0.3; 7];
    let mut v: [f64; 7] = std::array::from_fn(|j| 0.5 - 0.15 * j as f64);
    let e0 = energy(&q, &v);
    let z = [0.0; 7];
    let h = 1e-4;
    for _ in 0..5000 {
        // RK4 of q̇ = v, v̇ = FD(q, v, 0).
        let f = |q: &[f64; 7], v: &[f64; 7]| chain.forward_dynamics(q, v, &z, &z);
        let add = |a: &[f64; 7], b: &[f64; 7], k: f64| -> [f64; 7] {
            std::array::from_fn(|j| a[j] + k * b[j])
        };
        let a1 = f(&q, &v);
        let (q2, v2) = (add(&q, &v, h / 2.0), add(&v, &a1, h / 2.0));
        let a2 = f(&q2, &v2);
        let (q3, v3) = (add(&q, &v2, h / 2.0), add(&v, &a2, h / 2.0));
        let a3 = f(&q3, &v3);
        let (q4, v4) = (add(&q, &v3, h), add(&v, &a3, h));
        let a4 = f(&q4, &v4);
        for j in 0..7 {
            q[j] += h / 6.0 * (v[j] + 2.0 * v2[j] + 2.0 * v3[j] + v4[j]);
            v[j] += h / 6.0 * (a1[j] + 2.0 * a2[j] + 2.0 * a3[j] + a4[j]);
        }
    }
    let e1 = energy(&q, &v);
    assert!(e0 > 0.1);
    assert!(((e1 - e0) / e0).abs() < 1e-8, "energy {e0} -> {e1}");
}

#[test]
fn lumping_and_rotated_inertia_equal_the_robot_written_out() {
    // Link 2 carries a fixed child "tool" of 0.5 kg, and its inertial frame is rotated:
    // the same as one link whose inertia is written in the link's axes, merged by hand.
    let rotated = r#"<robot name="r">
      <link name="base"/>
      <joint name="a" type="revolute"><parent link="base"/><child link="l1"/>
        <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
      <link name="l1"><inertial><origin xyz="0.1 0 0"/><mass value="1"/>
        <inertia ixx="0.01" iyy="0.02" izz="0.03" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <joint name="b" type="revolute"><parent link="l1"/><child link="l2"/>
        <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
      <link name="l2"><inertial><origin xyz="0 0 0.2" rpy="0 0 1.5707963267948966"/><mass value="2"/>
        <inertia ixx="0.01" iyy="0.04" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <joint name="t" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0 0 0.4"/></joint>
      <link name="tool"><inertial><mass value="0.5"/>
        <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
    </robot>"#;
    // Rotating by 90° about z swaps the x and y axes: ixx 0.04, iyy 0.01. Merged with the
    // tool (0.5 kg at z = 0.4): mass 2.5, centre z = (2·0.2 + 0.5·0.4)/2.5 = 0.24, and
    // about it: ixx = 0.04 + 0.001 + 2·0.04² + 0.5·0.16² = 0.057, iyy = 0.01 + 0.001 + 0.0032
    // + 0.0128 = 0.027, izz = 0.02 + 0.001 = 0.021.
    let merged = r#"<robot name="m">
      <link name="base"/>
      <joint name="a" type="revolute"><parent link="base"/><child link="l1"/>
        <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
      <link name="l1"><inertial><origin xyz="0.1 0 0"/><mass value="1"/>
        <inertia ixx="0.01" iyy="0.02" izz="0.03" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <joint name="b" type="revolute"><parent link="l1"/><child link="l2"/>
        <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
      <link name="l2"><inertial><origin xyz="0 0 0.24"/><mass value="2.5"/>
        <inertia ixx="0.057" iyy="0.027" izz="0.021" ixy="0" ixz="0" iyz="0"/></inertial></link>
    </robot>"#;
    let o = UrdfOptions::default();
    let a = Chain::<2>::new(&load(rotated, &o)).unwrap();
    let b = Chain::<2>::new(&load(merged, &o)).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..50 {
        let q: [f64; 2] = std::array::from_fn(|_| rng.random_range(-3.0..3.0));
        let qd: [f64; 2] = std::array::from_fn(|_| rng.random_range(-3.0..3.0));
        let tau: [f64; 2] = std::array::from_fn(|_| rng.random_range(-5.0..5.0));
        let fa = a.forward_dynamics(&q, &qd, &tau, &[0.0; 2]);
        let fb = b.forward_dynamics(&q, &qd, &tau, &[0.0; 2]);
        assert!(rel(&fa, &fb) < 1e-12, "{fa:?} vs {fb:?}");
    }
}

#[test]
fn bad_urdfs_are_one_line_errors() {
    let o = UrdfOptions::default();
    let ok_joint = r#"<joint name="a" type="revolute"><parent link="base"/><child link="l1"/>
        <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>"#;
    let l1 = r#"<link name="l1"><inertial><mass value="1"/>
        <inertia ixx="0.01" iyy="0.02" izz="0.03"/></inertial></link>"#;
    let cases = [
        ("not xml <", "not XML"),
        ("<robot/>", "no <link>"),
        ("<model><link name=\"a\"/></model>", "not <robot>"),
        (
            &*format!(
                "<robot><link name=\"base\"/>{l1}{}</robot>",
                ok_joint.replace("revolute", "floating")
            ),
            "not supported",
        ),
        (
            &*format!("<robot><link name=\"base\"/>{ok_joint}</robot>"),
            "not defined",
        ),
        (
            &*format!("<robot><link name=\"base\"/><link name=\"x\"/>{l1}{ok_joint}</robot>"),
            "root links",
        ),
        (
            &*format!(
                "<robot><link name=\"base\"/>{l1}{}</robot>",
                ok_joint.replace("0 0 1", "0 0 0")
            ),
            "axis is zero",
        ),
        (
            &*format!(
                "<robot><link name=\"base\"/>{l1}{}</robot>",
                ok_joint.replace("\"10\"", "\"ten\"")
            ),
            "not a finite number",
        ),
        (
            &*format!(
                "<robot><link name=\"base\"/>{}{ok_joint}</robot>",
                l1.replace("value=\"1\"", "value=\"-1\"")
            ),
            "mass",
        ),
        (
            &*format!("<robot><link name=\"base\"/><link name=\"l1\"/>{ok_joint}</robot>"),
            "moves link 'l1' (with the links fixed to it), which has mass 0 kg",
        ),
    ];
    for (text, expect) in cases {
        let e = parse(text, "bad.urdf", &o).unwrap_err().to_string();
        assert!(e.contains(expect), "{text}: {e}");
        assert!(!e.contains('\n'), "{e}");
    }
    // 13 moving joints: too many.
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let text = random_urdf(&mut rng, 13);
    let e = parse(
        &text,
        "big.urdf",
        &UrdfOptions {
            tip: Some("l13".into()),
            ..o.clone()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("1 to 12"), "{e}");
    // Two chains and no tip.
    let e = parse(&random_urdf(&mut rng, 2), "two.urdf", &o)
        .unwrap_err()
        .to_string();
    assert!(e.contains("name the tip link"), "{e}");
    let e = parse(
        &paper_urdf(),
        "p.urdf",
        &UrdfOptions {
            tip: Some("hand".into()),
            ..o.clone()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("'hand' is not in the URDF"), "{e}");
    let e = parse(
        &paper_urdf(),
        "p.urdf",
        &UrdfOptions {
            armature: vec![0.1, 0.2],
            ..o
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("2 values for 3 joints"), "{e}");
}

fn paper_urdf_path() -> String {
    common::data("urdf/paper_arm.urdf").display().to_string()
}

/// The paper's task for the URDF arm (a URDF robot has no disturbance and its own q_d by
/// default), with no torque limit (the URDF's efforts are 1000 N m).
fn paper_task(dir: &std::path::Path) -> String {
    let p = dir.join("paper-task.toml");
    std::fs::write(
        &p,
        format!(
            "[robot]\nurdf = {:?}\n[controller]\ntorque_limit = []\n\
             [scenario.desired]\namplitude = [1.0, 1.0, 1.0]\nphase = [0.0, 1.5707963267948966, 1.0471975511965979]\n\
             [scenario.disturbance]\namplitude = [0.2, 0.1, 0.1]\nfrequency = [2.0, 2.0, 1.0]\nphase = [0.0, 1.5707963267948966, 0.0]\n",
            paper_urdf_path()
        ),
    )
    .unwrap();
    p.display().to_string()
}

fn csv_rows(out: &[u8]) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = String::from_utf8_lossy(out);
    let mut lines = text.lines();
    let head = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    (head, rows)
}

#[test]
fn every_urdf_command_on_the_paper_arm_equals_the_built_in_arm() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = paper_task(dir.path());
    // evaluate, every controller, continuous and sampled, with a torque limit.
    for extra in [
        vec!["--gains", "10,1,5", "--gains", "0.5,0.5,29"],
        vec!["--controller", "pd", "--gains", "40,5"],
    ] {
        let mut a = vec![
            "evaluate",
            "--metrics",
            "--backend",
            "cpu",
            "--config",
            &cfg,
        ];
        a.extend(&extra);
        let urdf = common::run(&a);
        assert!(urdf.status.success(), "{}", common::stderr(&urdf));
        let mut b = vec!["evaluate", "--metrics", "--backend", "cpu"];
        b.extend(&extra);
        let built_in = common::run(&b);
        let (h1, r1) = csv_rows(&urdf.stdout);
        let (h2, r2) = csv_rows(&built_in.stdout);
        assert_eq!(h1, h2);
        for (x, y) in r1.iter().zip(&r2) {
            for (a, b) in x.iter().zip(y) {
                assert!(
                    a == b || (a - b).abs() <= 1e-9 * b.abs(),
                    "{extra:?}: {a} vs {b}"
                );
            }
        }
    }
    // simulate: the same trajectory, columns q1..q3 and so on.
    let s1 = common::run(&[
        "simulate",
        "--config",
        &cfg,
        "--gains",
        "10,1,5",
        "--horizon",
        "1",
    ]);
    let s2 = common::run(&["simulate", "--gains", "10,1,5", "--horizon", "1"]);
    assert!(s1.status.success(), "{}", common::stderr(&s1));
    let (h1, r1) = csv_rows(&s1.stdout);
    let (h2, r2) = csv_rows(&s2.stdout);
    assert_eq!(h1, h2);
    assert_eq!(r1.len(), 1001);
    for (x, y) in r1.iter().zip(&r2) {
        for (a, b) in x.iter().zip(y) {
            assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0), "{a} vs {b}");
        }
    }
    // tune: the same PSO finds the same gains (to the bits the costs allow).
    let t1 = common::run_json(&[
        "tune",
        "--config",
        &cfg,
        "--particles",
        "16",
        "--iterations",
        "4",
        "--horizon",
        "2",
        "--backend",
        "cpu",
        "--format",
        "json",
    ]);
    let t2 = common::run_json(&[
        "tune",
        "--particles",
        "16",
        "--iterations",
        "4",
        "--horizon",
        "2",
        "--backend",
        "cpu",
        "--format",
        "json",
    ]);
    let (c1, c2) = (
        t1["best_cost"].as_f64().unwrap(),
        t2["best_cost"].as_f64().unwrap(),
    );
    assert!((c1 - c2).abs() <= 1e-9 * c2, "{c1} vs {c2}");
    assert_eq!(t1["robot"]["joints"].as_array().unwrap().len(), 3);
    assert!(
        (t1["gains"]["ks"].as_f64().unwrap() - t2["gains"]["ks"].as_f64().unwrap()).abs() < 1e-6
    );
}

#[test]
fn urdf_robots_refuse_what_they_do_not_have_yet_in_one_line() {
    let urdf = paper_urdf_path();
    for (args, expect) in [
        (
            vec![
                "study", "--urdf", &urdf, "--runs", "2", "--sweep", "dt=0.003",
            ],
            "--sweep dt=0.003: scenario.horizon (10) must be a whole number of steps",
        ),
        (
            vec!["evaluate", "--tip", "link3", "--gains", "1,1,1"],
            "--tip needs a URDF or MJCF robot",
        ),
        (
            vec![
                "evaluate",
                "--urdf",
                "/nonexistent.urdf",
                "--gains",
                "1,1,1",
            ],
            "cannot read the URDF",
        ),
        (
            vec!["robot", "--urdf", &urdf, "--tip", "nowhere"],
            "not in the URDF",
        ),
        (vec!["robot"], "needs a URDF or MJCF robot"),
        (
            vec!["bench", "--urdf", &urdf, "--real-arm"],
            "--real-arm is for the paper's arm",
        ),
        (
            vec!["bench", "--urdf", &urdf, "--particles", "0"],
            "--particles",
        ),
    ] {
        let o = common::run(&args);
        let e = common::stderr(&o);
        assert!(!o.status.success(), "{args:?}");
        assert!(e.contains(expect), "{args:?}: {e}");
        assert_eq!(e.trim().lines().count(), 1, "{args:?}: {e}");
        assert!(!e.contains("panicked"), "{e}");
    }
}

#[test]
fn a_stiff_wrist_is_named_with_what_to_change() {
    // A 2-link arm whose second link has 1e-5 kg m² about its axis and almost no mass.
    let text = r#"<robot name="wrist">
      <link name="base"/>
      <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
        <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="50" velocity="2"/></joint>
      <link name="upper"><inertial><origin xyz="0.2 0 0"/><mass value="2"/>
        <inertia ixx="0.01" iyy="0.01" izz="0.01"/></inertial></link>
      <joint name="wrist" type="revolute"><parent link="upper"/><child link="hand"/>
        <origin xyz="0.4 0 0"/><axis xyz="1 0 0"/><limit lower="-3" upper="3" effort="5" velocity="2"/></joint>
      <link name="hand"><inertial><mass value="0.01"/>
        <inertia ixx="0.00001" iyy="0.00001" izz="0.00001"/></inertial></link>
    </robot>"#;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("wrist.urdf");
    std::fs::write(&path, text).unwrap();
    let p = path.display().to_string();
    let r = common::run_json(&["robot", "--urdf", &p, "--format", "json"]);
    let w = r["warning"].as_str().expect("a warning");
    assert!(w.contains("joint 'wrist'") && w.contains("armature"), "{w}");
    // With an armature of 0.1 the same box is within RK4's reach: no warning.
    let cfg = dir.path().join("a.toml");
    std::fs::write(&cfg, "[robot]\nurdf = \"wrist.urdf\"\narmature = 0.1\n").unwrap();
    let r = common::run_json(&[
        "robot",
        "--config",
        cfg.to_str().unwrap(),
        "--format",
        "json",
    ]);
    assert!(r.get("warning").is_none(), "{r}");
    // tune says it on stderr, in one line per warning, and every first-iteration run diverged.
    let o = common::run(&[
        "tune",
        "--urdf",
        &p,
        "--particles",
        "8",
        "--iterations",
        "2",
        "--horizon",
        "0.5",
        "--backend",
        "cpu",
        "--format",
        "json",
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let e = common::stderr(&o);
    assert!(e.contains("warning: joint 'wrist' is stiff"), "{e}");
}

#[test]
fn the_default_trajectory_stays_inside_the_joint_limits() {
    use rise_pso::model::chain_task::JointSinusoids;
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let text = random_urdf(&mut rng, 7);
    let m = load(
        &text,
        &UrdfOptions {
            tip: Some("finger1".into()),
            ..UrdfOptions::default()
        },
    );
    let s = JointSinusoids::default_for(&m);
    for (j, b) in m.bodies.iter().enumerate() {
        let (lo, hi) = b.limits.unwrap();
        let (a, c) = (s.amplitude[j], s.offset[j]);
        assert!(
            a > 0.0 && lo < c - a && c + a < hi,
            "joint {j}: {c} ± {a} in [{lo}, {hi}]"
        );
    }
}

#[test]
fn bench_times_a_urdf_robot_on_the_cpu_reference() {
    let urdf = paper_urdf_path();
    let r = common::run_json(&[
        "bench",
        "--urdf",
        &urdf,
        "--particles",
        "24",
        "--steps",
        "200",
        "--backend",
        "cpu",
        "--format",
        "json",
    ]);
    assert_eq!(r["precision"], "f64");
    assert_eq!(r["backend"], "cpu");
    assert_eq!(r["particles"], 24);
    assert!(r["particle_steps_per_second"].as_f64().unwrap() > 0.0);
    assert!(r["diverged"].as_u64().unwrap() < 24);
}

#[test]
fn the_urdf_template_loads_back_as_the_defaults() {
    let urdf = paper_urdf_path();
    let o = common::run(&[
        "config",
        "--print-default",
        "--urdf",
        &urdf,
        "--tip",
        "tool",
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let text = common::stdout(&o);
    assert!(text.contains("joint1, joint2, joint3"), "{text}");
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("arm.toml");
    std::fs::write(&cfg, &text).unwrap();
    let c = cfg.to_str().unwrap();
    let from_template = common::run(&["evaluate", "--config", c, "--gains", "10,1,5", "--metrics"]);
    let defaults = common::run(&[
        "evaluate",
        "--urdf",
        &urdf,
        "--tip",
        "tool",
        "--gains",
        "10,1,5",
        "--metrics",
    ]);
    assert!(
        from_template.status.success(),
        "{}",
        common::stderr(&from_template)
    );
    assert_eq!(common::stdout(&from_template), common::stdout(&defaults));
    let e = common::stderr(&common::run(&[
        "config",
        "--print-default",
        "--tip",
        "tool",
    ]));
    assert!(e.contains("--tip needs --urdf"), "{e}");
}

#[test]
fn a_study_of_a_urdf_robot_resumes_shards_merges_and_equals_the_built_in_arm() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = paper_task(dir.path());
    let small = [
        "--runs",
        "3",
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
    let with = |head: &[&str]| -> Vec<String> {
        head.iter()
            .chain(small.iter())
            .map(|s| s.to_string())
            .collect()
    };
    let run = |args: &[String]| {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        common::run_json(&a)
    };
    // The same study on the URDF arm and on the built-in arm: the same costs (to the bits the
    // two dynamics allow), run by run.
    let urdf = run(&with(&["study", "--config", &cfg]));
    let built_in = run(&with(&["study"]));
    let costs = |s: &serde_json::Value| -> Vec<f64> {
        s["results"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["best_cost"].as_f64().unwrap())
            .collect()
    };
    let (c1, c2) = (costs(&urdf), costs(&built_in));
    assert_eq!(c1.len(), 3);
    for (a, b) in c1.iter().zip(&c2) {
        assert!((a - b).abs() <= 1e-9 * b, "{a} vs {b}");
    }
    // Two shards into one folder, merged: the whole study's summary, bit for bit.
    let out = dir.path().join("study");
    let out_s = out.display().to_string();
    for shard in ["0/2", "1/2"] {
        let s = run(&with(&[
            "study", "--config", &cfg, "--out", &out_s, "--shard", shard,
        ]));
        assert!(s["runs"].as_u64().unwrap() >= 1);
    }
    let record: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("shards/0-of-2/study.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(record["robot"]["joints"].as_array().unwrap().len(), 3);
    let a = [
        "merge",
        &format!("{out_s}/shards/0-of-2"),
        &format!("{out_s}/shards/1-of-2"),
        "--format",
        "json",
    ];
    let merged = common::run_json(&a);
    assert_eq!(costs(&merged), c1);
    // Resuming a finished study runs nothing and gives the same summary; the same folder with
    // another robot setting (an armature) is refused, and nothing is changed.
    let whole = dir.path().join("whole").display().to_string();
    let first = run(&with(&["study", "--config", &cfg, "--out", &whole]));
    let again = run(&with(&[
        "study", "--config", &cfg, "--out", &whole, "--resume",
    ]));
    assert_eq!(first, again);
    let heavier = dir.path().join("heavier.toml");
    let text = std::fs::read_to_string(&cfg)
        .unwrap()
        .replace("[robot]\n", "[robot]\narmature = 0.01\n");
    std::fs::write(&heavier, text).unwrap();
    let args: Vec<String> = with(&[
        "study",
        "--config",
        &heavier.display().to_string(),
        "--out",
        &whole,
        "--resume",
    ]);
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = common::run(&a);
    let e = common::stderr(&o);
    assert!(!o.status.success());
    assert!(e.contains("other settings"), "{e}");
    assert_eq!(e.trim().lines().count(), 1, "{e}");
}

#[test]
fn per_joint_gains_equal_to_shared_ones_give_the_same_bits_and_others_differ() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = paper_task(dir.path());
    let metrics = |extra: &[&str]| {
        let mut a = vec![
            "evaluate",
            "--metrics",
            "--backend",
            "cpu",
            "--config",
            &cfg,
            "--horizon",
            "2",
        ];
        a.extend(extra);
        let o = common::run(&a);
        assert!(o.status.success(), "{extra:?}: {}", common::stderr(&o));
        csv_rows(&o.stdout)
    };
    // RISE: (ks, beta1, alpha2) on every joint as per-joint gains, gain by gain.
    let (h1, shared) = metrics(&["--gains", "10,1,5", "--gains", "0.5,0.5,29"]);
    let (h2, joints) = metrics(&[
        "--per-joint",
        "--gains",
        "10,10,10,1,1,1,5,5,5",
        "--gains",
        "0.5,0.5,0.5,0.5,0.5,0.5,29,29,29",
    ]);
    assert_eq!(h1[..3], ["ks", "beta1", "alpha2"]);
    assert_eq!(
        h2[..9],
        [
            "ks_1", "ks_2", "ks_3", "beta1_1", "beta1_2", "beta1_3", "alpha2_1", "alpha2_2",
            "alpha2_3"
        ]
    );
    for (a, b) in shared.iter().zip(&joints) {
        assert_eq!(a[3..], b[9..], "the metrics, bit for bit");
    }
    // With α1 per joint (4N values), and PD (2N), likewise.
    let (_, a1) = metrics(&["--gains", "10,1,5,3"]);
    let (h3, a1j) = metrics(&["--per-joint", "--gains", "10,10,10,1,1,1,5,5,5,3,3,3"]);
    assert_eq!(h3[9..12], ["alpha1_1", "alpha1_2", "alpha1_3"]);
    assert_eq!(a1[0][4..], a1j[0][12..]);
    let (_, pd) = metrics(&["--controller", "pd", "--gains", "40,5"]);
    let (_, pdj) = metrics(&[
        "--controller",
        "pd",
        "--per-joint",
        "--gains",
        "40,40,40,5,5,5",
    ]);
    assert_eq!(pd[0][2..], pdj[0][6..]);
    // Another ks on one joint changes the run.
    let (_, other) = metrics(&["--per-joint", "--gains", "10,10,20,1,1,1,5,5,5"]);
    assert_ne!(other[0][9..], joints[0][9..]);
    // A gains file with the per-joint header gives the same rows.
    let file = dir.path().join("gains.csv");
    std::fs::write(
        &file,
        format!("{}\n10,10,10,1,1,1,5,5,5\n", h2[..9].join(",")),
    )
    .unwrap();
    let (_, from_file) = metrics(&["--per-joint", "--gains-file", &file.display().to_string()]);
    assert_eq!(from_file[0], joints[0]);
    // simulate takes them too: the same trajectory as the shared gains.
    let sim = |extra: &[&str]| {
        let mut a = vec!["simulate", "--config", &cfg, "--horizon", "0.5"];
        a.extend(extra);
        let o = common::run(&a);
        assert!(o.status.success(), "{}", common::stderr(&o));
        o.stdout
    };
    assert_eq!(
        sim(&["--gains", "10,1,5"]),
        sim(&["--per-joint", "--gains", "10,10,10,1,1,1,5,5,5"])
    );
}

#[test]
fn a_per_joint_tune_and_study_name_every_gain_and_bad_counts_are_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = paper_task(dir.path());
    let t = common::run_json(&[
        "tune",
        "--config",
        &cfg,
        "--per-joint",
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
    ]);
    let gains = t["gains"].as_object().unwrap();
    assert_eq!(gains.len(), 9, "{gains:?}");
    for name in ["ks_1", "ks_3", "beta1_2", "alpha2_3"] {
        let v = gains[name].as_f64().unwrap();
        assert!(
            (0.0..=30.0).contains(&v),
            "{name} = {v}: inside its gain's box"
        );
    }
    assert!(t["best_cost"].as_f64().unwrap().is_finite());
    // The tuned gains evaluate to the tuned cost.
    let order = [
        "ks_1", "ks_2", "ks_3", "beta1_1", "beta1_2", "beta1_3", "alpha2_1", "alpha2_2", "alpha2_3",
    ];
    let row: Vec<String> = order
        .iter()
        .map(|n| format!("{:?}", gains[*n].as_f64().unwrap()))
        .collect();
    let o = common::run(&[
        "evaluate",
        "--config",
        &cfg,
        "--per-joint",
        "--horizon",
        "1",
        "--backend",
        "cpu",
        "--gains",
        &row.join(","),
    ]);
    let (_, r) = csv_rows(&o.stdout);
    assert_eq!(r[0][9], t["best_cost"].as_f64().unwrap());
    // A box per gain and joint (3N values) is taken as given.
    let lower = ["0"; 9].join(",");
    let upper = "5,5,5,30,30,30,30,30,30";
    let t = common::run_json(&[
        "tune",
        "--config",
        &cfg,
        "--per-joint",
        "--particles",
        "4",
        "--iterations",
        "2",
        "--horizon",
        "0.5",
        "--backend",
        "cpu",
        "--format",
        "json",
        "--lower",
        &lower,
        "--upper",
        upper,
    ]);
    for j in 1..=3 {
        assert!(t["gains"][format!("ks_{j}")].as_f64().unwrap() <= 5.0);
    }
    // A study's text names the per-joint gains.
    let o = common::run(&[
        "study",
        "--config",
        &cfg,
        "--per-joint",
        "--runs",
        "2",
        "--particles",
        "4",
        "--iterations",
        "2",
        "--horizon",
        "0.5",
        "--backend",
        "cpu",
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("ks_1") && text.contains("alpha2_3"), "{text}");
    // So does a merge of its shards, which reads the names from study.json.
    let out = dir.path().join("per-joint-study").display().to_string();
    for shard in ["0/2", "1/2"] {
        let o = common::run(&[
            "study",
            "--config",
            &cfg,
            "--per-joint",
            "--runs",
            "2",
            "--particles",
            "4",
            "--iterations",
            "2",
            "--horizon",
            "0.5",
            "--backend",
            "cpu",
            "--out",
            &out,
            "--shard",
            shard,
        ]);
        assert!(o.status.success(), "{}", common::stderr(&o));
    }
    let o = common::run(&[
        "merge",
        &format!("{out}/shards/0-of-2"),
        &format!("{out}/shards/1-of-2"),
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let merged = String::from_utf8_lossy(&o.stdout);
    assert!(
        merged.contains("ks_1") && merged.contains("alpha2_3"),
        "{merged}"
    );
    for (args, expect) in [
        (
            vec![
                "evaluate",
                "--config",
                &cfg,
                "--per-joint",
                "--gains",
                "1,2,3",
            ],
            "per-joint gains of rise on 3 joints are 9 values",
        ),
        (
            vec!["evaluate", "--per-joint", "--gains", "1,2,3"],
            "--per-joint needs a URDF or MJCF robot",
        ),
        (
            vec![
                "evaluate",
                "--config",
                &cfg,
                "--per-joint",
                "--gains",
                "1,1,1,1,1,1,1,1,1",
                "--gains",
                "1,1,1",
            ],
            "every gain set needs 9 values",
        ),
        (
            vec![
                "tune",
                "--config",
                &cfg,
                "--per-joint",
                "--lower",
                "0,0,0,0",
                "--upper",
                "1,1,1,1,1",
            ],
            "bounds",
        ),
    ] {
        let o = common::run(&args);
        let e = common::stderr(&o);
        assert!(!o.status.success(), "{args:?}");
        assert!(e.contains(expect), "{args:?}: {e}");
        assert_eq!(e.trim().lines().count(), 1, "{args:?}: {e}");
    }
}

#[test]
fn a_desired_trajectory_from_csv_equals_the_built_in_arm_s_spline() {
    let dir = tempfile::tempdir().unwrap();
    // Samples of q_d every 10 ms over [0, 2.05] s, the built-in arm's file format t,q1,q2,q3.
    let mut csv = String::from("t,q1,q2,q3\n");
    for k in 0..=205 {
        let t = k as f64 * 0.01;
        csv.push_str(&format!(
            "{t:?},{:?},{:?},{:?}\n",
            t.sin() + 0.1 * (5.0 * t).sin(),
            t.cos(),
            (t + 1.0).sin()
        ));
    }
    std::fs::write(dir.path().join("traj.csv"), &csv).unwrap();
    let built_in = dir.path().join("built-in.toml");
    std::fs::write(
        &built_in,
        "[scenario.desired]\nfile = \"traj.csv\"\n[scenario.disturbance]\namplitude = [0.2, 0.1, 0.1]\nfrequency = [2.0, 2.0, 1.0]\nphase = [0.0, 1.5707963267948966, 0.0]\n",
    )
    .unwrap();
    let urdf = dir.path().join("urdf.toml");
    std::fs::write(
        &urdf,
        format!(
            "[robot]\nurdf = {:?}\n[controller]\ntorque_limit = []\n[scenario.desired]\nfile = \"traj.csv\"\n\
             [scenario.disturbance]\namplitude = [0.2, 0.1, 0.1]\nfrequency = [2.0, 2.0, 1.0]\nphase = [0.0, 1.5707963267948966, 0.0]\n",
            paper_urdf_path()
        ),
    )
    .unwrap();
    let run = |cfg: &std::path::Path| {
        let o = common::run(&[
            "evaluate",
            "--metrics",
            "--backend",
            "cpu",
            "--horizon",
            "2",
            "--start",
            "trajectory",
            "--config",
            &cfg.display().to_string(),
            "--gains",
            "10,1,5",
            "--gains",
            "25,16,29",
        ]);
        assert!(o.status.success(), "{}", common::stderr(&o));
        csv_rows(&o.stdout).1
    };
    let (a, b) = (run(&urdf), run(&built_in));
    for (x, y) in a.iter().zip(&b) {
        for (u, v) in x.iter().zip(y) {
            assert!((u - v).abs() <= 1e-9 * v.abs().max(1e-300), "{u} vs {v}");
        }
    }
    // Refused in one line: samples short of the horizon, a file beside sinusoid keys, a
    // file for the disturbance, a header of other joints.
    let base = std::fs::read_to_string(&urdf).unwrap();
    for (edit, expect) in [
        (
            base.replace("[robot]", "[scenario]\nhorizon = 5.0\n[robot]"),
            "not the whole horizon",
        ),
        (
            base.replace(
                "file = \"traj.csv\"",
                "file = \"traj.csv\"\namplitude = [1.0, 1.0, 1.0]",
            ),
            "not both",
        ),
        (
            base.replace("amplitude = [0.2, 0.1, 0.1]", "file = \"traj.csv\""),
            "scenario.disturbance has no file",
        ),
        (
            base.replace("traj.csv", "two.csv"),
            "expected the header t,q1,q2,q3",
        ),
        (
            base.replace("traj.csv", "missing.csv"),
            "cannot read trajectory file",
        ),
    ] {
        std::fs::write(dir.path().join("two.csv"), "t,q1,q2\n0,0,0\n").unwrap();
        let p = dir.path().join("bad.toml");
        std::fs::write(&p, edit).unwrap();
        let o = common::run(&[
            "evaluate",
            "--config",
            &p.display().to_string(),
            "--gains",
            "1,1,1",
        ]);
        let e = common::stderr(&o);
        assert!(!o.status.success());
        assert!(e.contains(expect), "{expect}: {e}");
        assert_eq!(e.trim().lines().count(), 1, "{e}");
    }
}

#[test]
fn compare_on_the_paper_arm_as_urdf_equals_the_built_in_arm() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = paper_task(dir.path());
    let small = [
        "--runs",
        "2",
        "--particles",
        "6",
        "--iterations",
        "3",
        "--horizon",
        "1",
        "--backend",
        "cpu",
        "--format",
        "json",
    ];
    let mut a = vec!["compare", "--config", &cfg];
    a.extend(small);
    let urdf = common::run_json(&a);
    let mut b = vec!["compare"];
    b.extend(small);
    let built_in = common::run_json(&b);
    assert_eq!(urdf["controllers"], built_in["controllers"]);
    assert_eq!(urdf["robot"]["joints"].as_array().unwrap().len(), 3);
    let kinds = |r: &serde_json::Value| r["kinds"].as_array().unwrap().clone();
    let (k1, k2) = (kinds(&urdf), kinds(&built_in));
    assert_eq!(k1.len(), 4);
    for (x, y) in k1.iter().zip(&k2) {
        let runs = |k: &serde_json::Value| {
            k["runs"]
                .as_array()
                .unwrap()
                .iter()
                .map(|r| r["cost"].as_f64().unwrap())
                .collect::<Vec<_>>()
        };
        for (c1, c2) in runs(x).iter().zip(runs(y)) {
            assert!(
                (c1 - c2).abs() <= 1e-9 * c2,
                "{}: {c1} vs {c2}",
                x["controller"]
            );
        }
    }
    // The text names the robot.
    let o = common::run(&[
        "compare",
        "--config",
        &cfg,
        "--runs",
        "1",
        "--particles",
        "4",
        "--iterations",
        "2",
        "--horizon",
        "0.5",
        "--backend",
        "cpu",
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("robot 'paper_arm'"));
}

/// f32 on a robot with Coulomb friction says so in one line and checks every would-be best
/// in f64 (the best cost is then the reference's, bit for bit); without friction it does not.
#[test]
fn f32_on_a_robot_with_dry_friction_says_so_and_verifies_the_best() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(paper_urdf_path()).unwrap().replace(
        "</joint>",
        "<dynamics damping=\"0.1\" friction=\"1.0\"/></joint>",
    );
    let dry = dir.path().join("dry.urdf");
    std::fs::write(&dry, text).unwrap();
    let tune = |urdf: &str| {
        let o = common::run(&[
            "tune",
            "--urdf",
            urdf,
            "--backend",
            "cpu",
            "--precision",
            "f32",
            "--particles",
            "8",
            "--iterations",
            "3",
            "--horizon",
            "0.5",
            "--format",
            "json",
        ]);
        assert!(o.status.success(), "{}", common::stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        (common::stderr(&o), v)
    };
    let (e, v) = tune(dry.to_str().unwrap());
    let notes: Vec<&str> = e.lines().filter(|l| l.contains("Coulomb")).collect();
    assert_eq!(notes.len(), 1, "{e}");
    assert!(notes[0].contains("joint1, joint2, joint3") && notes[0].contains("verify_best"));
    assert_eq!(v["best_cost"], v["best_cost_f64"], "{v}");
    let (e, v) = tune(&paper_urdf_path());
    assert!(!e.contains("Coulomb"), "{e}");
    assert_ne!(v["best_cost"], v["best_cost_f64"], "{v}");
}
