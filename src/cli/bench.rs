//! `rise-pso bench`: a backend's throughput in particle-steps per second.

use clap::Args;

use super::args::{BackendArgs, Format, ScenarioArgs};
use crate::error::Result;
use crate::ops::bench::{run, BenchOptions};
use crate::report::{self, json_line, print_stdout};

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

/// Times the batches and prints the report.
pub fn exec(a: BenchArgs) -> Result<()> {
    let o = BenchOptions {
        scenario: a.scenario.options(),
        backend: a.backend.options(),
        particles: a.particles,
        steps: a.steps,
        seed: a.seed,
        repeat: a.repeat,
        check: a.check,
        real_arm: a.real_arm,
    };
    let setup = super::args::load_setup(&o.scenario)?;
    let rep = run(&o, &setup)?;
    match a.format {
        Format::Json => print_stdout(&json_line(&rep)?),
        Format::Text => print_stdout(&report::bench::text(&rep)),
    }
}
