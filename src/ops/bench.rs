//! `bench`: a backend's throughput in particle-steps per second, on any robot.

use super::options::{BackendOptions, ScenarioOptions};
use super::setup::{Setup, Which};
use super::Backends;
use crate::config::Config;
use crate::drive::throughput::{
    bench_gains_of, check_against, real_arm_variants, time_batches, time_variant,
};
use crate::error::{Error, Result};
use crate::eval::Precision;
use crate::model::controller::{Gains, Kind};
use crate::model::scenario::MAX_STEPS;
use crate::report::bench::{BenchReport, RealArmTiming};

/// What `bench` takes.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// What is simulated.
    pub scenario: ScenarioOptions,
    /// Which backend evaluates.
    pub backend: BackendOptions,
    /// Gain sets per batch.
    pub particles: usize,
    /// RK4 steps of each closed loop.
    pub steps: u64,
    /// The seed of the gain sets (uniform in the controller's box).
    pub seed: u64,
    /// Timed batches; the fastest counts.
    pub repeat: usize,
    /// A sample of the batch checked against the f64 CPU reference.
    pub check: bool,
    /// The real arm's variants of the paper's arm timed too.
    pub real_arm: bool,
}

/// The most gain sets of one bench batch.
pub const MAX_BENCH_PARTICLES: usize = 100_000_000;

fn check_sizes(a: &BenchOptions) -> Result<()> {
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

/// Times `a.repeat` batches of `a.particles` gain sets of `setup`'s controller over `a.steps`
/// steps (the paper's arm without a configuration file: from the trajectory's start with
/// alpha1 = 1, a scenario in which no gain set of RISE's box diverges, so every particle-step
/// is work on every backend and peer).
pub fn run(a: &BenchOptions, setup: &Setup) -> Result<BenchReport> {
    check_sizes(a)?;
    let defaults = a.scenario.config.is_none() && a.scenario.table.is_none();
    let setup = setup.for_bench(
        a.steps,
        defaults && a.scenario.start.is_none(),
        defaults && a.scenario.alpha1.is_none(),
    )?;
    const REAL_ARM: &str =
        "--real-arm is for the paper's arm (a URDF robot's features are its configuration's)";
    if a.real_arm {
        setup.closed_form(REAL_ARM)?;
    }
    let cfg = setup.config();
    let gains = bench_gains_of(cfg.controller.kind, a.particles, a.seed);
    let backends = Backends::new(&a.backend);
    let plants = setup.plants(Which::Fitness)?;
    let m = plants.count();
    let mut ev = backends.make(plants.as_ref())?;
    let (best, mrse) = time_batches(ev.as_mut(), &gains, a.repeat)?;
    // --check: a sample of the batch on the f64 CPU reference.
    let check = match a.check {
        true => {
            let mut r = plants.cpu(a.backend.threads, Precision::F64)?;
            Some(check_against(r.as_mut(), &gains, &mrse)?)
        }
        false => None,
    };
    let real_arm = match a.real_arm {
        true => Some(time_real_arm(
            a,
            &backends,
            setup.closed_form(REAL_ARM)?,
            &gains,
        )?),
        false => None,
    };
    Ok(BenchReport {
        backend: ev.backend(),
        adapter: ev.device(),
        precision: ev.precision(),
        loops_per_invocation: ev.loops_per_invocation(),
        particles: a.particles,
        steps: a.steps,
        start: cfg.scenario.start,
        alpha1: cfg.controller.alpha1,
        seconds: best,
        plants: m,
        // One particle-step = one RK4 step of one closed loop (gain set × plant).
        particle_steps_per_second: a.particles as f64 * m as f64 * a.steps as f64 / best,
        diverged: mrse.iter().filter(|m| m.is_infinite()).count(),
        check,
        real_arm,
    })
}

/// The real arm's variants of the paper's arm `cfg`, each timed as the batch was.
fn time_real_arm(
    a: &BenchOptions,
    backends: &Backends,
    cfg: &Config,
    gains: &[Gains],
) -> Result<Vec<RealArmTiming>> {
    let variants = real_arm_variants(cfg);
    let mut evs = Vec::new();
    for (_, c, _) in &variants {
        evs.push(backends.make(&c.ensemble()?)?);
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
