//! `rise-pso robust`: nominal- against robust-tuned gains, on held-out plants.

use std::path::PathBuf;

use clap::Args;

use super::args::{BackendArgs, Format, PsoArgs, ScenarioArgs};
use crate::error::Result;
use crate::files::prepare_dir;
use crate::ops::robust::RobustOptions;
use crate::report::{self, json_line, print_stdout};

/// The flags of `rise-pso robust`.
#[derive(Args, Debug)]
pub struct RobustArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    #[command(flatten)]
    backend: BackendArgs,
    #[command(flatten)]
    pso: PsoArgs,
    /// Held-out plants (an uncertainty file) on which every result is evaluated.
    #[arg(long, value_name = "FILE")]
    test: PathBuf,
    /// Seeds S..S+R-1 (S = --seed), each tuned both ways.
    #[arg(long, default_value_t = 10, allow_negative_numbers = true)]
    runs: usize,
    /// Write robust.json, heldout.csv and the figure heldout-cdf.{svg,png} into DIR.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
}

/// Tunes `--runs` seeds on the nominal plant and on the training set, evaluates both (and,
/// for the paper's arm, the paper's gains) on the `--test` plants ([`crate::ops::robust`]) and
/// reports them.
pub fn exec(a: RobustArgs, quiet: bool) -> Result<()> {
    let options = RobustOptions {
        scenario: a.scenario.options(),
        backend: a.backend.options(),
        pso: a.pso.options(),
        test: a.test.clone(),
        runs: a.runs,
    };
    let mut out_dir = None;
    let done = crate::ops::robust::run(&options, quiet, &mut || {
        out_dir = a.out.as_deref().map(prepare_dir).transpose()?;
        Ok(())
    })?;
    super::args::warn(&done.warnings);
    let rep = done.report();
    let text = report::robust::text(&rep);
    if let Some(dir) = &out_dir {
        report::robust::write_outputs(dir, &rep, &text)?;
    }
    match a.format {
        Format::Json => print_stdout(&json_line(&rep)?),
        Format::Text => print_stdout(&text),
    }
}
