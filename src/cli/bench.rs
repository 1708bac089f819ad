//! `rise-pso bench`: a backend's throughput in particle-steps per second.

use clap::Args;

use super::args::{BackendArgs, Format, ScenarioArgs};
use crate::config::urdf::{Setup, UrdfConfig};
use crate::config::Config;
use crate::drive::throughput::{
    bench_gains, bench_gains_of, check, real_arm_variants, time_batches, time_variant,
};
use crate::error::{Error, Result};
use crate::model::controller::Gains;
use crate::model::controller::Kind;
use crate::model::scenario::{Start, MAX_STEPS};
use crate::ops::{chain_evaluator, make_evaluator};
use crate::report::bench::{BenchReport, RealArmTiming};
use crate::report::{self, json_line, print_stdout};
use crate::sim::chain::{ChainEnsemble, ChainLoop};

/// The flags of `rise-pso bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    #[command(flatten)]
    backend: BackendArgs,
    /// Gain sets, drawn uniformly from the paper's box [0, 30]^3.
    #[arg(long, default_value_t = 2000, allow_negative_numbers = true)]
    particles: usize,
    /// RK4 steps per gain set (the horizon is steps × dt).
    #[arg(long, default_value_t = 10_000, allow_negative_numbers = true)]
    steps: u64,
    /// Seed of the gain sets.
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    seed: u64,
    /// Timed repetitions after the warm-up; the fastest is reported.
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    repeat: usize,
    /// Also compare a sample of 64 gain sets with the CPU reference.
    #[arg(long)]
    check: bool,
    /// Also time the real arm's features and the other controllers (PD, SMC, SMC-sat) against
    /// the paper's closed loop in the same run (metrics, torque limit, anti-windup, sampled
    /// control at Ts = dt, sensor noise, all), interleaved --repeat times; the fastest of each
    /// is reported.
    #[arg(long)]
    real_arm: bool,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
}

/// Largest batch `bench` accepts.
const MAX_BENCH_PARTICLES: usize = 100_000_000;

/// Times the backend on `--particles` gain sets of the paper's box, prints the
/// particle-steps per second (and, with `--check`, the comparison with the CPU reference).
pub fn exec(a: BenchArgs) -> Result<()> {
    // Unless told otherwise, a scenario in which no gain set of the box diverges, so every
    // particle-step is work on every backend and peer.
    let setup = super::args::load_setup(&a.scenario.options())?;
    check_sizes(&a)?;
    let mut cfg = match setup {
        Setup::Paper(c) => *c,
        Setup::Urdf(u) => return exec_urdf(&a, *u),
    };
    if a.scenario.start.is_none() && a.scenario.config.is_none() {
        cfg.scenario.start = Start::Trajectory;
    }
    if a.scenario.alpha1.is_none() && a.scenario.config.is_none() {
        cfg.controller.alpha1 = 1.0;
    }
    cfg.scenario.horizon = a.steps as f64 * cfg.scenario.dt;
    let ensemble = cfg.ensemble()?;
    let plants = ensemble.plants();
    let gains = bench_gains(a.particles, a.seed);
    let mut ev = make_evaluator(&a.backend.options(), ensemble.clone())?;
    let (best, mrse) = time_batches(ev.as_mut(), &gains, a.repeat)?;
    let check = if a.check {
        Some(check(ensemble, a.backend.threads, &gains, &mrse)?)
    } else {
        None
    };
    let real_arm = if a.real_arm {
        Some(time_real_arm(&a, &cfg, &gains)?)
    } else {
        None
    };
    let rep = BenchReport {
        backend: ev.backend(),
        adapter: ev.device(),
        precision: ev.precision(),
        loops_per_invocation: ev.loops_per_invocation(),
        particles: a.particles,
        steps: a.steps,
        start: cfg.scenario.start,
        alpha1: cfg.controller.alpha1,
        seconds: best,
        plants,
        // One particle-step = one RK4 step of one closed loop (gain set × plant).
        particle_steps_per_second: a.particles as f64 * plants as f64 * a.steps as f64 / best,
        diverged: mrse.iter().filter(|m| m.is_infinite()).count(),
        check,
        real_arm,
    };
    match a.format {
        Format::Json => print_stdout(&json_line(&rep)?),
        Format::Text => print_stdout(&report::bench::text(&rep)),
    }
}

/// Refuses a batch, a step count or a repeat count out of range.
fn check_sizes(a: &BenchArgs) -> Result<()> {
    if a.particles == 0 || a.particles > MAX_BENCH_PARTICLES {
        return Err(Error::config(format!(
            "--particles must be in 1..={MAX_BENCH_PARTICLES}, got {}",
            a.particles
        )));
    }
    if a.steps == 0 || a.steps > MAX_STEPS {
        return Err(Error::config(format!(
            "--steps must be in 1..={MAX_STEPS}, got {}",
            a.steps
        )));
    }
    if a.repeat == 0 {
        return Err(Error::config("--repeat must be at least 1"));
    }
    Ok(())
}

/// `bench` of a URDF robot on the CPU reference: the same batch of gain sets of the paper's box
/// over `--steps` steps of the robot's task (its configuration's start, α1 and limits).
fn exec_urdf(a: &BenchArgs, u: UrdfConfig) -> Result<()> {
    if a.real_arm {
        return Err(Error::config(
            "--real-arm is for the paper's arm (a URDF robot's features are its configuration's)",
        ));
    }
    let mut cl = u.closed_loop;
    cl.task.horizon = a.steps as f64 * cl.task.dt;
    let cl = ChainLoop::new(cl.model, cl.task, cl.controller, cl.cost)?;
    let (start, alpha1, kind) = (cl.task.start, cl.controller.alpha1, cl.controller.kind);
    let plants = match &u.uncertainty {
        Some(x) => ChainEnsemble::new(&cl, x)?,
        None => ChainEnsemble::nominal(cl),
    };
    let m = plants.plants();
    let gains = match kind {
        Kind::Rise => bench_gains(a.particles, a.seed),
        k => bench_gains_of(k, a.particles, a.seed),
    };
    let reference = a.check.then(|| plants.clone());
    let mut ev = chain_evaluator(&a.backend.options(), plants)?;
    let (best, mrse) = time_batches(ev.as_mut(), &gains, a.repeat)?;
    // --check: a sample of the batch on the f64 CPU reference.
    let check = match reference {
        Some(p) => {
            let mut r = crate::eval::chain::ChainEvaluator::with_plants(p, a.backend.threads)?;
            Some(crate::drive::throughput::check_against(
                &mut r, &gains, &mrse,
            )?)
        }
        None => None,
    };
    let rep = BenchReport {
        backend: ev.backend(),
        adapter: ev.device(),
        precision: ev.precision(),
        loops_per_invocation: None,
        particles: a.particles,
        steps: a.steps,
        start,
        alpha1,
        seconds: best,
        plants: m,
        particle_steps_per_second: a.particles as f64 * m as f64 * a.steps as f64 / best,
        diverged: mrse.iter().filter(|m| m.is_infinite()).count(),
        check,
        real_arm: None,
    };
    match a.format {
        Format::Json => print_stdout(&json_line(&rep)?),
        Format::Text => print_stdout(&report::bench::text(&rep)),
    }
}

/// Every variant of [`real_arm_variants`] on the same gain sets, `--repeat` rounds, each round
/// timing every variant once; the fastest of each, and its ratio to the paper's.
fn time_real_arm(a: &BenchArgs, cfg: &Config, gains: &[Gains]) -> Result<Vec<RealArmTiming>> {
    let variants = real_arm_variants(cfg);
    let mut evs = Vec::new();
    for (_, c, _) in &variants {
        evs.push(make_evaluator(&a.backend.options(), c.ensemble()?)?);
    }
    // Each kind its own gain sets (RISE's are `gains`).
    let kind_gains: Vec<Vec<Gains>> = variants
        .iter()
        .map(|(_, c, _)| match c.controller.kind {
            Kind::Rise => gains.to_vec(),
            k => bench_gains_of(k, gains.len(), a.seed),
        })
        .collect();
    let mut best = vec![(f64::INFINITY, 0); variants.len()];
    for _ in 0..a.repeat {
        for (k, ((_, _, metrics), ev)) in variants.iter().zip(evs.iter_mut()).enumerate() {
            let (t, diverged) = time_variant(ev.as_mut(), &kind_gains[k], *metrics)?;
            if t < best[k].0 {
                best[k] = (t, diverged);
            }
        }
    }
    let loops = gains.len() as f64 * cfg.ensemble()?.plants() as f64 * a.steps as f64;
    Ok(variants
        .iter()
        .zip(&best)
        .map(|((name, _, _), &(t, diverged))| RealArmTiming {
            variant: name,
            seconds: t,
            particle_steps_per_second: loops / t,
            relative: best[0].0 / t,
            diverged,
        })
        .collect())
}
