//! `rise-pso simulate`: one gain set's recorded closed loop, as CSV.

use std::path::PathBuf;

use clap::Args;

use super::args::ScenarioArgs;
use crate::error::Result;
use crate::files::{prepare_dir, write_atomic};
use crate::model::controller::GainValues;
use crate::report::evaluate::metrics_line;
use crate::report::simulate::chain_trajectory_csv;
use crate::report::{num, print_stdout};

/// The flags of `rise-pso simulate`.
#[derive(Args, Debug)]
pub struct SimulateArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// The gain set KS,BETA1,ALPHA2 (another controller's: its gains, see --controller; with
    /// --per-joint, each gain once per joint, gain by gain).
    #[arg(long, value_name = "KS,B1,A2", allow_hyphen_values = true)]
    gains: GainValues,
    /// Write DIR/trajectory.csv instead of printing it.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Simulate plant K (0-based) of the uncertainty set instead of the nominal arm.
    #[arg(long, value_name = "K", allow_negative_numbers = true)]
    plant: Option<usize>,
}

/// Records the closed loop; the CSV to stdout or `--out`, the metrics to stderr.
pub fn exec(a: SimulateArgs) -> Result<()> {
    let setup = super::args::load_setup(&a.scenario.options())?;
    let r = crate::ops::simulate::run(&setup, &a.gains.0, a.plant)?;
    let out_dir = a.out.as_deref().map(prepare_dir).transpose()?;
    let csv = chain_trajectory_csv(r.joints, &r.samples);
    eprintln!("rise-pso: mrse = {}", num(r.metrics.mrse));
    eprintln!("rise-pso: {}", metrics_line(&r.metrics));
    match out_dir {
        Some(dir) => write_atomic(&dir.join("trajectory.csv"), csv.as_bytes()),
        None => print_stdout(&csv),
    }
}
