//! `rise-pso compare`: the controllers (RISE, SMC-sat, SMC, PD) tuned by the same PSO with the
//! same seeds on the same arm and task, each in its own box, then compared on tracking and
//! chattering on the nominal arm (and on held-out plants with `--test`).

use std::path::PathBuf;

use clap::Args;

use super::args::{BackendArgs, Format, PsoArgs, ScenarioArgs};
use crate::error::Result;
use crate::ops::compare::{run, CompareOptions};
use crate::pso;
use crate::report::print_stdout;

/// `compare`'s flags.
// Each field documents itself as its --help text (a doc comment on a field would change
// --help).
#[allow(missing_docs)]
#[derive(Args, Debug)]
pub struct CompareArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub backend: BackendArgs,
    #[command(flatten)]
    pub pso: PsoArgs,
    /// The controllers to tune and compare, in this order, each once.
    #[arg(long, value_name = "KINDS", default_value = "rise,smc-sat,smc,pd")]
    pub controllers: String,
    /// Runs per controller; run i uses seed S + i (S = --seed), the same for every controller.
    #[arg(long, default_value_t = 10, allow_negative_numbers = true)]
    pub runs: usize,
    /// Held-out plants (an uncertainty file) on which every run's best gains are evaluated.
    #[arg(long, value_name = "FILE")]
    pub test: Option<PathBuf>,
    /// Write compare.json, compare.csv, compare.txt, tau-KIND.csv and the figures
    /// fig-torque.{svg,png} and fig-mrse-tv.{svg,png} into DIR.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
}

/// Runs `compare` and prints its report.
pub fn exec(a: CompareArgs, quiet: bool) -> Result<()> {
    let o = CompareOptions {
        scenario: a.scenario.options(),
        backend: a.backend.options(),
        pso: a.pso.options(),
        controllers: a.controllers.clone(),
        runs: a.runs,
        test: a.test.clone(),
        out: a.out.clone(),
    };
    let c = run(&o, &pso::never, quiet)?;
    super::args::warn(&c.warnings);
    match a.format {
        Format::Json => print_stdout(&c.json()?),
        Format::Text => print_stdout(&c.text()),
    }
}
