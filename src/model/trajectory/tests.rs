use super::*;
use crate::config::Config;
use crate::model::scenario::Scenario;

/// The paper's q_d sampled every `h` over [0, 10] as a spline.
fn sampled_paper(h: f64) -> CubicSpline {
    let paper = Desired::paper();
    let n = (10.0 / h).round() as usize;
    let t: Vec<f64> = (0..=n).map(|i| i as f64 * h).collect();
    let q = std::array::from_fn(|j| t.iter().map(|&x| paper.eval(x).0[j]).collect());
    CubicSpline::new(t, q).unwrap()
}

/// Within the cubic spline's error bounds, M4 = max |q⁗| = 1 for the paper's unit
/// sinusoids. Away from the ends (interval 2 on) those of the complete spline (Hall and
/// Meyer 1976): |q − s| ≤ 5/384 h⁴ M4, |q̇ − s'| ≤ 1/24 h³ M4, |q̈ − s''| ≤ 3/8 h² M4, plus
/// the rounding of the samples (8ε, 16ε/h, 64ε/h²); measured: at most 0.27 of them. On the
/// two end intervals at each end, where not-a-knot's constants are larger, 4 times those
/// bounds; measured: 2.2, 3.5 and 1.7 times. Off-knot times at 1/20 … 19/20 of every
/// interval of [0, 10].
#[test]
fn spline_of_a_sampled_sine_is_within_the_error_bounds() {
    let paper = Desired::paper();
    for h in [1e-3, 1e-2] {
        let s = sampled_paper(h);
        let n = (10.0 / h).round() as usize;
        let eps = f64::EPSILON;
        let bound = [
            5.0 / 384.0 * h.powi(4) + 8.0 * eps,
            h.powi(3) / 24.0 + 16.0 * eps / h,
            3.0 / 8.0 * h * h + 64.0 * eps / (h * h),
        ];
        // The largest error / bound, on the end intervals and inside.
        let (mut ends, mut inside) = ([0.0f64; 3], [0.0f64; 3]);
        for i in 0..n {
            let worst = if i < 2 || i >= n - 2 {
                &mut ends
            } else {
                &mut inside
            };
            for k in 1..20 {
                let t = (i as f64 + k as f64 / 20.0) * h;
                let (q, dq) = s.eval(t);
                let ddq = s.second_derivative(t);
                let (wq, wdq) = paper.eval(t);
                let wddq = paper.second_derivative(t);
                for j in 0..3 {
                    let err = [q[j] - wq[j], dq[j] - wdq[j], ddq[j] - wddq[j]];
                    for d in 0..3 {
                        worst[d] = worst[d].max(err[d].abs() / bound[d]);
                    }
                }
            }
        }
        eprintln!("h = {h}: error / bound inside {inside:.3?}, on the end intervals {ends:.3?}; bounds {bound:?}");
        assert!(inside.iter().all(|&r| r <= 1.0), "h = {h}: {inside:?}");
        assert!(ends.iter().all(|&r| r <= 4.0), "h = {h}: {ends:?}");
    }
}

fn one_term(s: &Sinusoids) -> SinusoidSums {
    SinusoidSums {
        amplitude: s.amplitude.map(|x| vec![x]),
        frequency: s.frequency.map(|x| vec![x]),
        phase: s.phase.map(|x| vec![x]),
    }
}

#[test]
fn one_term_sums_give_the_sinusoids_bits() {
    let odd = Sinusoids {
        amplitude: [-0.7, 1.3, 0.0],
        frequency: [2.5, -1.0, 3.0],
        phase: [0.0, -0.4, 1e-3],
    };
    for sines in [Sinusoids::paper_trajectory(), odd] {
        let one = Desired::Sinusoids {
            sines: sines.clone(),
            offset: [0.0; 3],
        };
        let sum = Desired::Sums {
            sums: one_term(&sines),
            offset: [0.0; 3],
        };
        for i in 0..2000 {
            let t = i as f64 * 0.0137 - 1.0;
            let bits = |d: &Desired| {
                let (q, dq) = d.eval(t);
                let ddq = d.second_derivative(t);
                [q, dq, ddq].map(|v| v.map(f64::to_bits))
            };
            assert_eq!(bits(&one), bits(&sum), "t = {t}");
        }
    }
    // And the config's lists of one term each load as that sum.
    let c = Config::parse(
        "[scenario.desired]\namplitude = [[1.0], [1.0], [1.0]]\nphase = [0.0, 1.5707963267948966, 1.0471975511965979]\n",
    )
    .unwrap();
    assert_eq!(
        c.scenario.desired,
        Desired::Sums {
            sums: one_term(&Sinusoids::paper_trajectory()),
            offset: [0.0; 3]
        }
    );
}

#[test]
fn sum_of_two_terms_and_an_offset() {
    let c = Config::parse(
        "[scenario.desired]\n\
         amplitude = [[1.0, 0.2], [0.5, -0.3], [2, 0.1]]\n\
         frequency = [[1.0, 3.0], [2.0, 0.5], [1, 7]]\n\
         phase = [[0.0, 0.25], [1.0, 0.0], [0, -1]]\n\
         offset = [0.5, -1.0, 0.0]\n",
    )
    .unwrap();
    let d = &c.scenario.desired;
    let term = |a: f64, w: f64, p: f64, t: f64| {
        (
            a * (w * t + p).sin(),
            a * w * (w * t + p).cos(),
            -a * w * w * (w * t + p).sin(),
        )
    };
    for i in 0..500 {
        let t = i as f64 * 0.021;
        let want = [
            (term(1.0, 1.0, 0.0, t), term(0.2, 3.0, 0.25, t), 0.5),
            (term(0.5, 2.0, 1.0, t), term(-0.3, 0.5, 0.0, t), -1.0),
            (term(2.0, 1.0, 0.0, t), term(0.1, 7.0, -1.0, t), 0.0),
        ];
        let (q, dq) = d.eval(t);
        let ddq = d.second_derivative(t);
        for j in 0..3 {
            let ((a0, a1, a2), (b0, b1, b2), o) = want[j];
            assert!(
                (q[j] - (a0 + b0 + o)).abs() <= 1e-15 * 4.0,
                "t {t} joint {j}"
            );
            assert!((dq[j] - (a1 + b1)).abs() <= 1e-15 * 4.0, "t {t} joint {j}");
            assert!((ddq[j] - (a2 + b2)).abs() <= 1e-14, "t {t} joint {j}");
        }
    }
    // The same table in JSON.
    let json = r#"{"scenario": {"desired": {"amplitude": [[1.0, 0.2], [0.5, -0.3], [2, 0.1]],
        "frequency": [[1.0, 3.0], [2.0, 0.5], [1, 7]], "phase": [[0.0, 0.25], [1.0, 0.0], [0, -1]],
        "offset": [0.5, -1.0, 0.0]}}}"#;
    assert_eq!(Config::parse_json(json).unwrap(), c);
    // Written back with its offset, it loads back the same.
    let commented = c.to_commented_toml().unwrap();
    assert!(
        commented.contains("# Desired trajectory q_d,j = sum over k"),
        "{commented}"
    );
    assert_eq!(Config::parse(&commented).unwrap(), c);
    let text = toml::to_string(&c).unwrap();
    assert!(text.contains("offset = [0.5, -1.0, 0.0]"), "{text}");
    assert_eq!(Config::parse(&text).unwrap(), c);
    // A one-sinusoid table with an offset too; a zero offset is not written.
    let c = Config::parse("[scenario.desired]\noffset = [0.1, 0.2, 0.3]\n").unwrap();
    let (q, _) = c.scenario.desired.eval(0.0);
    let (p, _) = Desired::paper().eval(0.0);
    assert_eq!(q, [p[0] + 0.1, p[1] + 0.2, p[2] + 0.3]);
    assert_eq!(Config::parse(&toml::to_string(&c).unwrap()).unwrap(), c);
    let c = Config::parse("[scenario.desired]\noffset = [0, 0, 0]\n").unwrap();
    assert_eq!(c, Config::default());
    assert!(!toml::to_string(&c).unwrap().contains("\noffset"));
    // Lists of a joint of different lengths, mixed entries, a missing joint.
    let bad = |table: &str| {
        let c = Config::parse(&format!("[scenario.desired]\n{table}\n"));
        c.map_err(|e| e.to_string())
            .and_then(|c| c.scenario.validate().map_err(|e| e.to_string()))
            .unwrap_err()
    };
    let e = bad("amplitude = [[1.0, 0.2], [1.0], [1.0]]");
    assert!(
        e.contains("joint 1 has amplitudes: 2, frequencies: 1, phases: 1"),
        "{e}"
    );
    assert!(bad("amplitude = [[], [1.0], [1.0]]\nfrequency = [[], [1.0], [1.0]]\nphase = [[], [1.0], [1.0]]").contains("joint 1"));
    assert!(bad("amplitude = [[1.0], 1.0, [1.0]]").contains("3 lists"));
    assert!(bad("amplitude = [[1.0], [1.0]]").contains("got 2 entries"));
    assert!(bad("amplitude = [1.0, 1.0]").contains("got 2 entries"));
    assert!(bad("amplitude = [[1.0, nan], [1.0], [1.0]]\nfrequency = [[1, 1], [1], [1]]\nphase = [[0, 0], [0], [0]]").contains("finite"));
    assert!(bad("offset = [0.0, inf, 0.0]").contains("finite"));
}

/// Writes `files` into a fresh folder.
fn folder(files: &[(&str, &str)]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for (name, text) in files {
        std::fs::write(dir.path().join(name), text).unwrap();
    }
    dir
}

fn csv(points: &[[f64; 4]]) -> String {
    let mut s = String::from("t,q1,q2,q3\n");
    for p in points {
        s += &format!("{},{},{},{}\n", p[0], p[1], p[2], p[3]);
    }
    s
}

#[test]
fn a_file_is_read_relative_to_the_config_and_written_back_as_points() {
    let pts: Vec<[f64; 4]> = (0..=20)
        .map(|i| {
            let t = i as f64 * 0.1;
            [t, t.sin(), t * t, 1.0 - t]
        })
        .collect();
    let dir = folder(&[
        ("traj.csv", &csv(&pts)),
        (
            "cfg.toml",
            "[scenario]\nhorizon = 2.0\n[scenario.desired]\nfile = \"traj.csv\"\n",
        ),
    ]);
    let c = Config::load(&dir.path().join("cfg.toml")).unwrap();
    c.scenario.validate().unwrap();
    let Desired::Spline(s) = &c.scenario.desired else {
        panic!("{:?}", c.scenario.desired)
    };
    assert_eq!(s.len(), 21);
    assert_eq!(s.source(), Some(dir.path().join("traj.csv").as_path()));
    assert_eq!(s.times()[20], 2.0);
    assert_eq!(s.angles(2)[20], pts[20][3]);
    // The spline of a line is the line; of a parabola, the parabola.
    let (q, dq) = c.scenario.desired.eval(0.55);
    assert!(
        (q[2] - 0.45).abs() < 1e-15 && (dq[2] + 1.0).abs() < 1e-14,
        "{q:?} {dq:?}"
    );
    assert!(
        (q[1] - 0.3025).abs() < 1e-15 && (dq[1] - 1.1).abs() < 1e-14,
        "{q:?} {dq:?}"
    );
    assert!((c.scenario.desired.second_derivative(1.23)[1] - 2.0).abs() < 1e-12);
    // The same file by an absolute path, in JSON: the same configuration.
    let path = dir.path().join("traj.csv");
    let json = format!(
        r#"{{"scenario": {{"horizon": 2.0, "desired": {{"file": {}}}}}}}"#,
        serde_json::to_string(&path).unwrap()
    );
    assert_eq!(Config::parse_json(&json).unwrap(), c);
    // Written back: the points, which load back as the same spline, in TOML and in JSON.
    let text = toml::to_string(&c).unwrap();
    assert!(text.contains("q3 = [") && !text.contains("file"), "{text}");
    assert_eq!(Config::parse(&text).unwrap(), c);
    let json = serde_json::to_string(&c.scenario.desired).unwrap();
    assert_eq!(
        serde_json::from_str::<Desired>(&json).unwrap(),
        c.scenario.desired
    );
    // The commented TOML too, which says what the points are.
    let text = c.to_commented_toml().unwrap();
    assert_eq!(Config::parse(&text).unwrap(), c);
    assert!(text.contains("cubic spline with not-a-knot ends"), "{text}");
    // Inline points need all four keys and no sinusoid keys.
    assert!(Config::parse("[scenario.desired]\nt = [0, 1, 2, 3]\nq1 = [0, 1, 2, 3]\n").is_err());
    assert!(Config::parse(
        "[scenario.desired]\nt = [0, 1, 2, 3]\nq1 = [0, 1, 2, 3]\nq2 = [0, 1, 2, 3]\nq3 = [0, 1, 2, 3]\nphase = [0, 0, 0]\n"
    )
    .is_err());
}

/// A well-formed file of `n` samples q = 0 from t0, dt apart.
fn good(n: usize, t0: f64, dt: f64) -> String {
    csv(&(0..n)
        .map(|i| [t0 + i as f64 * dt, 0.0, 0.0, 0.0])
        .collect::<Vec<_>>())
}

/// A bad file: its name, its text, the other keys of `[scenario.desired]`, and what its
/// error says.
type BadFile = (&'static str, String, &'static str, Vec<&'static str>);

/// The bad files [`bad_files_are_refused_with_one_line`] reads.
fn bad_files() -> Vec<BadFile> {
    vec![
        (
            "missing",
            String::new(),
            "",
            vec!["cannot read trajectory file", "missing.csv"],
        ),
        (
            "empty",
            String::new(),
            "",
            vec!["empty file", "expected the header t,q1,q2,q3"],
        ),
        (
            "no header",
            "0,0,0,0\n1,1,1,1\n".into(),
            "",
            vec!["line 1", "expected the header"],
        ),
        (
            "other header",
            "\n time,q1,q2,q3\n".into(),
            "",
            vec![
                "line 2",
                "expected the header t,q1,q2,q3, got 'time,q1,q2,q3'",
            ],
        ),
        (
            "bom",
            "\u{feff}t,q1,q2,q3\n0,0,0,0\n".into(),
            "",
            vec!["1 samples", "at least 4"],
        ),
        (
            "word",
            "t,q1,q2,q3\n0,0,0,0\n1,x,0,0\n".into(),
            "",
            vec!["line 3", "expected 4 numbers", "1,x,0,0"],
        ),
        (
            "three",
            "t,q1,q2,q3\n0,0,0,0\n\n1,0,0\n".into(),
            "",
            vec!["line 4", "expected 4 numbers"],
        ),
        (
            "five",
            "t,q1,q2,q3\n0,0,0,0,0\n".into(),
            "",
            vec!["line 2", "expected 4 numbers"],
        ),
        (
            "nan",
            "t,q1,q2,q3\n0,0,0,0\n1,0,NaN,0\n".into(),
            "",
            vec!["line 3", "not a finite number"],
        ),
        (
            "inf",
            "t,q1,q2,q3\n0,0,0,0\ninf,0,0,0\n".into(),
            "",
            vec!["line 3", "not a finite number"],
        ),
        (
            "back",
            "t,q1,q2,q3\n0,0,0,0\n1,0,0,0\n1,0,0,0\n2,0,0,0\n".into(),
            "",
            vec!["line 4", "t = 1 is not after the previous t = 1"],
        ),
        (
            "few",
            good(3, 0.0, 5.0),
            "",
            vec!["3 samples", "at least 4"],
        ),
        (
            "late",
            good(10, 0.5, 2.0),
            "",
            vec!["covers t = 0.5 .. 18.5 s", "horizon 0 .. 10 s"],
        ),
        (
            "early",
            good(10, 0.0, 1.0),
            "",
            vec!["covers t = 0 .. 9 s", "horizon 0 .. 10 s"],
        ),
        (
            "both",
            good(11, 0.0, 1.0),
            "amplitude = [1, 1, 1]\n",
            vec!["file excludes every other key"],
        ),
    ]
}

/// Every bad file is refused before any simulation with one line that names the file and
/// the problem (and the line of the file where there is one).
#[test]
fn bad_files_are_refused_with_one_line() {
    for (name, text, extra, want) in bad_files() {
        let file = format!("{}.csv", name.replace(' ', "_"));
        let cfg = format!("[scenario.desired]\nfile = \"{file}\"\n{extra}");
        let mut files = vec![("cfg.toml", cfg.as_str())];
        if name != "missing" {
            files.push((&file, &text));
        }
        let dir = folder(&files);
        let e = Config::load(&dir.path().join("cfg.toml"))
            .and_then(|c| c.closed_loop().map(|_| ()))
            .unwrap_err();
        assert!(matches!(e, Error::Config(_)), "{name}: {e:?}");
        let e = e.to_string();
        assert_eq!(e.lines().count(), 1, "{name}: {e}");
        if name != "both" {
            assert!(e.contains(&file), "{name}: {e}");
        }
        for w in want {
            assert!(e.contains(w), "{name}: want '{w}' in: {e}");
        }
    }
}

/// A file that covers [0, T] just so is fine.
#[test]
fn a_file_that_just_covers_the_horizon_is_fine() {
    let dir = folder(&[("ok.csv", &good(11, 0.0, 1.0))]);
    let s = Scenario {
        desired: Desired::from_csv(&dir.path().join("ok.csv")).unwrap(),
        ..Scenario::default()
    };
    s.validate().unwrap();
}
