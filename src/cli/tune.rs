//! `rise-pso tune`: one PSO.

use clap::Args;

use super::args::{BackendArgs, Format, PsoArgs, ScenarioArgs};
use crate::error::Result;
use crate::ops::tune::{run, TuneOptions};
use crate::report::print_stdout;

/// `tune`'s flags.
#[allow(missing_docs)]
#[derive(Args, Debug)]
pub struct TuneArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub backend: BackendArgs,
    #[command(flatten)]
    pub pso: PsoArgs,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
}

/// Runs `tune` and prints its report.
pub fn exec(a: TuneArgs, quiet: bool) -> Result<()> {
    let o = TuneOptions {
        scenario: a.scenario.options(),
        backend: a.backend.options(),
        pso: a.pso.options(),
    };
    let setup = super::args::load_setup(&o.scenario)?;
    let t = run(&o, setup, &crate::pso::never, quiet)?;
    match a.format {
        Format::Json => print_stdout(&t.json()?),
        Format::Text => print_stdout(&t.text()),
    }
}
