//! `rise-pso tune`: one PSO.

use clap::Args;

use super::args::{BackendArgs, Format, PsoArgs, ScenarioArgs};
use crate::config::urdf::Setup;
use crate::error::Result;
use crate::ops::tune::{run, run_urdf, TuneOptions};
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
    let t = match super::args::load_setup(&o.scenario)? {
        Setup::Paper(cfg) => run(&o, *cfg, &crate::pso::never, quiet)?,
        Setup::Urdf(u) => run_urdf(&o, *u, &crate::pso::never, quiet)?,
    };
    match a.format {
        Format::Json => print_stdout(&t.json()?),
        Format::Text => print_stdout(&t.text()),
    }
}
