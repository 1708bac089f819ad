//! The PSO's unit tests: minima of sphere and Rosenbrock found, seeding, the history,
//! topologies, boundaries, stalling, refused settings, verified bests and the stop hook.

use super::*;

fn rows(x: &[f64], dim: usize, f: impl Fn(&[f64]) -> f64) -> Result<Vec<f64>> {
    Ok(x.chunks_exact(dim).map(f).collect())
}

fn rosenbrock(p: &[f64]) -> f64 {
    (0..p.len() - 1)
        .map(|i| 100.0 * (p[i + 1] - p[i] * p[i]).powi(2) + (1.0 - p[i]).powi(2))
        .sum()
}

fn boxed(dim: usize, lo: f64, hi: f64, particles: usize, iterations: usize) -> PsoSettings {
    PsoSettings {
        particles,
        iterations,
        lower: vec![lo; dim],
        upper: vec![hi; dim],
        ..PsoSettings::default()
    }
}

#[test]
fn finds_sphere_minimum_inside_box() {
    let centre = [3.0, -1.5, 7.25];
    let s = boxed(3, -10.0, 10.0, 20, 100);
    let r = minimize(
        &s,
        1,
        |x| {
            rows(x, 3, |p| {
                p.iter().zip(&centre).map(|(a, c)| (a - c) * (a - c)).sum()
            })
        },
        |_, _| {},
    )
    .unwrap();
    for (b, c) in r.best.iter().zip(&centre) {
        assert!((b - c).abs() < 1e-3, "{:?}", r.best);
    }
    assert!(r.best_cost < 1e-6);
}

#[test]
fn finds_rosenbrock_minimum_inside_box() {
    let s = boxed(3, -2.0, 2.0, 40, 1000);
    let r = minimize(&s, 3, |x| rows(x, 3, rosenbrock), |_, _| {}).unwrap();
    for b in &r.best {
        assert!((b - 1.0).abs() < 1e-2, "{:?} cost {}", r.best, r.best_cost);
    }
}

#[test]
fn history_is_monotone_with_one_entry_per_iteration() {
    let s = boxed(3, 0.0, 30.0, 20, 50);
    let r = minimize(
        &s,
        9,
        |x| rows(x, 3, |p| p.iter().map(|v| (v - 4.0).abs()).sum()),
        |_, _| {},
    )
    .unwrap();
    assert_eq!(r.history.len(), 50);
    assert!(r.history.windows(2).all(|w| w[1] <= w[0]));
    assert_eq!(r.evaluations, 1000);
}

#[test]
fn same_seed_same_run_other_seed_other_run() {
    let s = boxed(3, 0.0, 30.0, 20, 30);
    let f = |x: &[f64]| rows(x, 3, |p| (p[0] - 1.0).powi(2) + p[1].sin() + p[2]);
    let a = minimize(&s, 42, f, |_, _| {}).unwrap();
    let b = minimize(&s, 42, f, |_, _| {}).unwrap();
    let c = minimize(&s, 43, f, |_, _| {}).unwrap();
    assert_eq!(a, b);
    assert_ne!(a.best, c.best);
}

#[test]
fn positions_stay_in_box_and_all_infinite_costs_are_survivable() {
    let s = boxed(3, 0.0, 30.0, 20, 20);
    let mut swarm = Swarm::new(&s, 5).unwrap();
    while !swarm.is_done() {
        assert!(swarm.positions().iter().all(|v| (0.0..=30.0).contains(v)));
        let costs = vec![f64::NAN; 20];
        swarm.tell(&costs);
    }
    let r = swarm.into_result();
    assert_eq!(r.best_cost, f64::INFINITY);
    assert_eq!(r.best.len(), 3);
}

#[test]
fn ring_topology_finds_rosenbrock_minimum() {
    let s = PsoSettings {
        topology: Topology::Ring,
        neighbors: 2,
        ..boxed(3, -2.0, 2.0, 40, 4000)
    };
    let r = minimize(&s, 3, |x| rows(x, 3, rosenbrock), |_, _| {}).unwrap();
    for b in &r.best {
        assert!((b - 1.0).abs() < 1e-2, "{:?} cost {}", r.best, r.best_cost);
    }
    // It is a different algorithm from gbest, not the same one relabelled.
    let g = minimize(
        &boxed(3, -2.0, 2.0, 40, 1500),
        3,
        |x| rows(x, 3, rosenbrock),
        |_, _| {},
    )
    .unwrap();
    assert_ne!(r.history, g.history);
}

#[test]
fn reflect_and_random_keep_every_particle_in_the_box() {
    for boundary in [Boundary::Reflect, Boundary::Random] {
        // A large v_max throws particles out of the box often.
        let s = PsoSettings {
            boundary,
            vmax: 50.0,
            ..boxed(3, 0.0, 30.0, 30, 40)
        };
        let mut swarm = Swarm::new(&s, 11).unwrap();
        let mut seen_edge = 0;
        while !swarm.is_done() {
            let x = swarm.positions();
            assert!(x.iter().all(|v| (0.0..=30.0).contains(v)), "{boundary:?}");
            seen_edge += x.iter().filter(|v| **v == 0.0 || **v == 30.0).count();
            let costs: Vec<f64> = x
                .chunks_exact(3)
                .map(|p| (p[0] - 29.0).powi(2) + p[1] + p[2])
                .collect();
            swarm.tell(&costs);
        }
        // Unlike clamp, neither piles particles up on the bounds.
        assert!(
            seen_edge < 30,
            "{boundary:?}: {seen_edge} coordinates on a bound"
        );
    }
}

#[test]
fn stall_stops_early_and_says_so() {
    let s = PsoSettings {
        stall_iterations: Some(5),
        stall_tolerance: 1e-9,
        ..boxed(3, -10.0, 10.0, 20, 500)
    };
    let r = minimize(
        &s,
        4,
        |x| rows(x, 3, |p| p.iter().map(|v| v.abs().floor()).sum()),
        |_, _| {},
    )
    .unwrap();
    assert_eq!(r.stop, StopReason::Stall);
    assert!(r.history.len() < 500);
    let n = r.history.len();
    assert_eq!(r.history[n - 1], r.history[n - 6]);
    let full = minimize(
        &boxed(3, -10.0, 10.0, 20, 30),
        4,
        |x| rows(x, 3, |p| p[0] * p[0]),
        |_, _| {},
    )
    .unwrap();
    assert_eq!(full.stop, StopReason::Iterations);
}

#[test]
fn decreasing_inertia_changes_the_path_and_still_converges() {
    let sphere = |p: &[f64]| p.iter().map(|v| (v - 2.0) * (v - 2.0)).sum::<f64>();
    let s = PsoSettings {
        inertia: 0.9,
        inertia_end: Some(0.4),
        c1: 2.0,
        c2: 2.0,
        ..boxed(3, -10.0, 10.0, 20, 200)
    };
    let r = minimize(&s, 5, |x| rows(x, 3, sphere), |_, _| {}).unwrap();
    assert!(r.best_cost < 1e-4, "{}", r.best_cost);
    let c = minimize(
        &boxed(3, -10.0, 10.0, 20, 200),
        5,
        |x| rows(x, 3, sphere),
        |_, _| {},
    )
    .unwrap();
    assert_ne!(r.history, c.history);
}

#[test]
fn refuses_bad_settings() {
    let ok = PsoSettings::default();
    assert!(ok.validate(3).is_ok());
    let bad = [
        PsoSettings {
            particles: 0,
            ..ok.clone()
        },
        PsoSettings {
            iterations: 0,
            ..ok.clone()
        },
        PsoSettings {
            vmax: 0.0,
            ..ok.clone()
        },
        PsoSettings {
            vmax: f64::NAN,
            ..ok.clone()
        },
        PsoSettings {
            lower: vec![0.0; 2],
            ..ok.clone()
        },
        PsoSettings {
            lower: vec![30.0; 3],
            ..ok.clone()
        },
        PsoSettings {
            particles: MAX_PARTICLES + 1,
            ..ok.clone()
        },
    ];
    for b in bad {
        assert!(b.validate(3).is_err(), "{b:?}");
    }
}

/// A sphere on a floor of 1, and the same with noise of ±20 % of the cost, a deterministic
/// function of the position: a cost whose luckiest evaluations mislead a swarm.
fn exact(p: &[f64]) -> f64 {
    1.0 + p.iter().map(|v| v * v).sum::<f64>()
}
fn noisy(p: &[f64]) -> f64 {
    let h = (p[0] * 12.9898 + p[1] * 78.233 + p[2] * 37.719).sin() * 43758.5453;
    exact(p) * (1.0 + 0.2 * (2.0 * (h - h.floor()) - 1.0))
}

/// With a verifier the best cost is always a verified one: a noisy cost on a flat floor
/// fools the plain swarm (its best cost is well below its best position's true cost, the
/// luckiest of its evaluations), not the verified one, which still converges.
#[test]
fn verified_best_is_the_verifiers_cost() {
    let s = boxed(3, -10.0, 10.0, 20, 60);
    let plain = minimize(&s, 9, |x| rows(x, 3, noisy), |_, _| {}).unwrap();
    assert!(
        plain.best_cost < 0.9 * exact(&plain.best),
        "{} {}",
        plain.best_cost,
        exact(&plain.best)
    );
    let mut verify = |x: &[f64]| rows(x, 3, exact);
    let v = minimize_verified(&s, 9, |x| rows(x, 3, noisy), Some(&mut verify), |_, _| {}).unwrap();
    assert_eq!(v.best_cost, exact(&v.best));
    assert!(v.best_cost < 1.05, "{}", v.best_cost);
    assert!(v.history.windows(2).all(|w| w[1] <= w[0]));
}

/// In a ring, what steers a particle is its neighbourhood's best pBest: with a verifier
/// every one of those is a verified cost after every iteration; without one, lucky noisy
/// evaluations are.
#[test]
fn verified_ring_steers_by_verified_costs() {
    let s = PsoSettings {
        topology: Topology::Ring,
        neighbors: 2,
        ..boxed(3, -10.0, 10.0, 20, 40)
    };
    // Neighbourhood bests whose pBest cost is not their position's exact cost.
    let unverified_hood_bests = |sw: &Swarm| {
        let (n, k, dim) = (s.particles, s.neighbors, 3);
        (0..n)
            .filter(|&j| {
                let best = (0..=2 * k)
                    .map(|o| (j + n + o - k) % n)
                    .min_by(|&a, &b| sw.pbest_f[a].total_cmp(&sw.pbest_f[b]))
                    .unwrap();
                sw.pbest_f[best] != exact(&sw.pbest_x[best * dim..(best + 1) * dim])
            })
            .count()
    };
    for verified in [false, true] {
        let mut sw = Swarm::new(&s, 4).unwrap();
        let mut seen = 0;
        while !sw.is_done() {
            let mut costs = rows(sw.positions(), 3, noisy).unwrap();
            if verified {
                let (idx, x) = sw.candidates(&costs);
                for (&i, c) in idx.iter().zip(rows(&x, 3, exact).unwrap()) {
                    costs[i] = c;
                }
            }
            sw.tell(&costs);
            seen += unverified_hood_bests(&sw);
        }
        if verified {
            assert_eq!(seen, 0);
        } else {
            assert!(seen > 0);
        }
    }
}

/// A stop that never fires leaves the run as it was; one that fires before iteration k
/// ends it there with the stop's error, after k - 1 iterations.
#[test]
fn stop_is_asked_before_every_iteration() {
    let s = boxed(3, -2.0, 2.0, 12, 9);
    let plain = minimize(&s, 5, |x| rows(x, 3, rosenbrock), |_, _| {}).unwrap();
    let asked = std::cell::Cell::new(0);
    let counting = || {
        asked.set(asked.get() + 1);
        Ok(())
    };
    let until = minimize_until(
        &s,
        5,
        |x| rows(x, 3, rosenbrock),
        None,
        &counting,
        |_, _| {},
    )
    .unwrap();
    assert_eq!(until, plain);
    assert_eq!(asked.get(), 9);
    let done = std::cell::Cell::new(0);
    let stop = || {
        if done.get() == 4 {
            Err(Error::Interrupted {
                message: "stopped".into(),
                exit_code: 130,
            })
        } else {
            Ok(())
        }
    };
    let e = minimize_until(
        &s,
        5,
        |x| rows(x, 3, rosenbrock),
        None,
        &stop,
        |k, _| done.set(k),
    )
    .unwrap_err();
    assert!(
        matches!(e, Error::Interrupted { exit_code: 130, .. }),
        "{e}"
    );
    assert_eq!(done.get(), 4);
}
