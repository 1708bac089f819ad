//! `scenario.integrator = "euler" | "implicitfast"` on the paper's arm against a semi-implicit
//! loop written here (the arm of Section II solved by nalgebra, `common::paper_arm`), and the
//! refusals where an integrator does not run. The chains are checked against MuJoCo's own
//! integrators (python/tests/test_mjcf_integrators.py) and the GPU against the CPU
//! (tests/gpu_chain.rs).

mod common;
use common::paper_arm::{reference, Arm};
use common::*;

use rise_pso::config::Config;
use rise_pso::model::controller::Kind;
use rise_pso::model::cost::Metrics;
use rise_pso::model::scenario::Integrator;
use rise_pso::sim::{self, ClosedLoop};

/// The law of one run: RISE with α1 = 5 (its ks, β1, α2), or a stateless law of the two gains.
#[derive(Clone, Copy, Debug)]
enum Law {
    Rise([f64; 3]),
    Pd([f64; 2]),
    Position([f64; 2]),
}

/// One run stepped by hand at h = 1e-3 over T = 10 s from q = 0: the law at the step's start
/// (or held since the last of samples every `sample` steps), τ clamped to ±L, then
/// (M + diag(extra)) q̈ = τ − C q̇ − G − τ_d with extra = h·kv·[|τ| < L] under implicitfast
/// for the position law (the arm has no damping), q̇ += h q̈, q += h q̇ (the new q̇), ν += h ν̇;
/// the metrics as model/cost.rs defines them.
fn by_hand(arm: &Arm, law: Law, limit: f64, sample: Option<usize>, implicit_kv: bool) -> Metrics {
    let (h, n) = (1e-3, 10_000usize);
    let (mut q, mut w, mut nu) = ([0.0; 3], [0.0; 3], [0.0; 3]);
    let e2 = |t: f64, q: &[f64; 3], w: &[f64; 3]| -> [f64; 3] {
        let (qd, qd_dot, _) = reference(t);
        std::array::from_fn(|j| (qd_dot[j] - w[j]) + 5.0 * (qd[j] - q[j]))
    };
    let e2_0 = e2(0.0, &q, &w);
    // (commanded τ, ν̇) at t.
    let command = |t: f64, q: &[f64; 3], w: &[f64; 3], nu: &[f64; 3]| -> ([f64; 3], [f64; 3]) {
        let (qd, qd_dot, _) = reference(t);
        let mut tau = [0.0; 3];
        let mut rate = [0.0; 3];
        for j in 0..3 {
            let (e1, e1_dot) = (qd[j] - q[j], qd_dot[j] - w[j]);
            tau[j] = match law {
                Law::Rise([ks, beta1, alpha2]) => {
                    let e = e2(t, q, w)[j];
                    rate[j] =
                        (ks + 1.0) * alpha2 * e + beta1 * e.signum() * (e != 0.0) as u8 as f64;
                    (ks + 1.0) * (e - e2_0[j]) + nu[j]
                }
                Law::Pd([kp, kd]) => kp * e1 + kd * e1_dot,
                Law::Position([kp, kv]) => kp * e1 - kv * w[j],
            };
        }
        (tau, rate)
    };
    let mut held = command(0.0, &q, &w, &nu).0.map(|x| x.clamp(-limit, limit));
    let (mut sum, mut sq, mut peak, mut tv, mut max_e) = (0.0, 0.0, 0.0f64, 0.0, 0.0f64);
    let mut prev: Option<[f64; 3]> = None;
    for i in 0..n {
        let t = i as f64 * h;
        let (_, _, tau_d) = reference(t);
        let (cmd, rate) = match sample {
            Some(_) => (held, [0.0; 3]),
            None => command(t, &q, &w, &nu),
        };
        let tau = cmd.map(|x| x.clamp(-limit, limit));
        let extra: [f64; 3] = std::array::from_fn(|j| match law {
            Law::Position([_, kv]) if implicit_kv && sample.is_none() && cmd[j].abs() < limit => {
                h * kv
            }
            _ => 0.0,
        });
        let a = arm.qddot_implicit(q, w, tau, tau_d, extra);
        for j in 0..3 {
            w[j] += h * a[j];
            q[j] += h * w[j];
            nu[j] += h * rate[j];
        }
        let t1 = (i + 1) as f64 * h;
        if let Some(m) = sample {
            if (i + 1) % m == 0 {
                held = command(t1, &q, &w, &nu).0.map(|x| x.clamp(-limit, limit));
            }
        }
        if q.iter()
            .chain(&w)
            .chain(&nu)
            .any(|v| v.is_nan() || v.abs() > 1e6)
        {
            return Metrics::DIVERGED;
        }
        let (qd, _, _) = reference(t1);
        let e = (0..3).map(|j| (qd[j] - q[j]).powi(2)).sum::<f64>().sqrt();
        sum += e;
        max_e = max_e.max(e);
        sq += tau.iter().map(|v| v * v).sum::<f64>();
        peak = tau.iter().fold(peak, |p, v| p.max(v.abs()));
        if let Some(p) = prev {
            tv += (0..3).map(|j| (tau[j] - p[j]).abs()).sum::<f64>();
        }
        prev = Some(tau);
    }
    Metrics {
        mrse: sum / n as f64,
        rms_tau: (sq / n as f64).sqrt(),
        peak_tau: peak,
        tv_tau: tv / 10.0,
        max_e,
    }
}

fn closed_loop(toml: &str) -> ClosedLoop {
    Config::parse(toml).unwrap().closed_loop().unwrap()
}

#[test]
fn the_paper_arm_under_each_integrator_matches_a_loop_by_hand() {
    let cases = [
        (Law::Position([400.0, 20.0]), "position", None),
        (Law::Position([2000.0, 150.0]), "position", None),
        (Law::Pd([300.0, 30.0]), "pd", Some(2)),
        (Law::Pd([100.0, 8.0]), "pd", Some(2)),
        (Law::Rise([20.0, 2.0, 5.0]), "rise", None),
    ];
    let mut tight = 0;
    for integrator in [Integrator::Euler, Integrator::ImplicitFast] {
        for (law, kind, sample) in cases {
            for limit in [f64::INFINITY, 20.0] {
                // Euler's explicit kv = 150 with the limit clamping is chaotic (the torque
                // alternates between the limit's ends; 1e-4 between two f64 loops), and is
                // compared by neither as a number.
                if integrator == Integrator::Euler
                    && matches!(law, Law::Position([_, kv]) if kv > 100.0)
                    && limit.is_finite()
                {
                    continue;
                }
                let mut toml = format!(
                    "[scenario]\nintegrator = \"{integrator}\"\n[controller]\nkind = \"{kind}\"\n"
                );
                if limit.is_finite() {
                    toml.push_str(&format!(
                        "torque_limit = [{limit:?}, {limit:?}, {limit:?}]\n"
                    ));
                }
                if let Some(m) = sample {
                    toml.push_str(&format!("sample_period = {:?}\n", m as f64 * 1e-3));
                }
                let cl = closed_loop(&toml);
                let g = match law {
                    Law::Rise(g) => g.to_vec(),
                    Law::Pd(g) | Law::Position(g) => g.to_vec(),
                };
                let k: Kind = kind.parse().unwrap();
                let gains = k.gains(&g).unwrap();
                let (_, got) = sim::simulate_recorded(&cl, &gains);
                let want = by_hand(
                    &Arm::of(&cl),
                    law,
                    limit,
                    sample,
                    integrator == Integrator::ImplicitFast,
                );
                let what = format!("{integrator} {law:?} limit {limit}");
                eprintln!("{what}: {got:?}");
                // Euler's explicit kv = 150 diverges (kv·h/M is past its limit), and so does the
                // held PD of large Kd under both (a motor torque: nothing implicit); a diverged
                // run must be diverged in both.
                assert_eq!(got.finite(), want.finite(), "{what}: {got:?} / {want:?}");
                if !want.finite() {
                    continue;
                }
                // A chaotic run (a 1e-12 change of the gains moves the loop by hand by more
                // than 1e-10) is compared as a range, 1e-3; every other one to 1e-9.
                let scaled = |x: f64| x * (1.0 + 1e-12);
                let moved = by_hand(
                    &Arm::of(&cl),
                    match law {
                        Law::Rise(g) => Law::Rise(g.map(scaled)),
                        Law::Pd(g) => Law::Pd(g.map(scaled)),
                        Law::Position(g) => Law::Position(g.map(scaled)),
                    },
                    limit,
                    sample,
                    integrator == Integrator::ImplicitFast,
                );
                let chaotic = (moved.mrse - want.mrse).abs() > 1e-10 * want.mrse;
                let tol = if chaotic { 1e-3 } else { 1e-9 };
                tight += usize::from(!chaotic);
                eprintln!("{what}: chaotic {chaotic}");
                for (a, b, name) in [
                    (got.mrse, want.mrse, "mrse"),
                    (got.rms_tau, want.rms_tau, "rms_tau"),
                    (got.peak_tau, want.peak_tau, "peak_tau"),
                    (got.tv_tau, want.tv_tau, "tv_tau"),
                    (got.max_e, want.max_e, "max_e"),
                ] {
                    assert!(
                        (a - b).abs() <= tol * b.abs(),
                        "{what}: {name} {a} against {b}"
                    );
                }
            }
        }
    }
    assert!(tight >= 10, "only {tight} cases compared to 1e-9");
}

/// implicitfast takes the position law's kv implicitly: with large kv it differs from euler,
/// and with kv = 0 it is euler bit for bit (the paper's arm has no damping).
#[test]
fn implicitfast_is_euler_without_a_velocity_gain() {
    let at = |integrator: &str, g: [f64; 2]| {
        let cl = closed_loop(&format!(
            "[scenario]\nintegrator = \"{integrator}\"\n[controller]\nkind = \"position\"\n"
        ));
        sim::simulate_recorded(&cl, &Kind::Position.gains(&g).unwrap()).1
    };
    assert_eq!(at("euler", [300.0, 0.0]), at("implicitfast", [300.0, 0.0]));
    let (e, i) = (
        at("euler", [300.0, 60.0]),
        at("implicitfast", [300.0, 60.0]),
    );
    assert!((e.mrse - i.mrse).abs() > 1e-6 * i.mrse, "{e:?} {i:?}");
}

#[test]
fn rk4_is_the_default_and_other_integrators_are_refused_where_they_do_not_run() {
    assert_eq!(Config::default().scenario.integrator, Integrator::Rk4);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let cfg = dir.join("euler.toml");
    std::fs::write(&cfg, "[scenario]\nintegrator = \"euler\"\nhorizon = 0.1\n").unwrap();
    let cfg = cfg.to_str().unwrap();
    for (backend, precision, want) in [
        ("cpu", "f32", "not on the paper arm's f32 kernel"),
        ("gpu", "f32", "not on the paper arm's GPU kernels"),
    ] {
        let o = run(&[
            "evaluate",
            "--config",
            cfg,
            "--gains",
            "1,1,1",
            "--backend",
            backend,
            "--precision",
            precision,
        ]);
        let e = stderr(&o);
        assert!(!o.status.success(), "{backend} {precision}");
        if backend == "gpu"
            && e.contains("adapter")
            && std::env::var_os("RISE_PSO_REQUIRE_GPU").is_none()
        {
            continue;
        }
        assert!(
            e.contains(want) && e.trim().lines().count() == 1,
            "{backend} {precision}: {e}"
        );
    }
    let o = run(&[
        "evaluate",
        "--config",
        cfg,
        "--gains",
        "1,1,1",
        "--backend",
        "cpu",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::write(
        dir.join("bad.toml"),
        "[scenario]\nintegrator = \"verlet\"\n",
    )
    .unwrap();
    let o = run(&[
        "evaluate",
        "--config",
        dir.join("bad.toml").to_str().unwrap(),
        "--gains",
        "1,1,1",
    ]);
    let e = stderr(&o);
    assert!(
        !o.status.success() && e.contains("verlet") && e.trim().lines().count() == 1,
        "{e}"
    );
}
