//! `rise-pso evaluate`: the MRSE (or `[cost]`, or every metric) of gain sets, as CSV.

use std::path::PathBuf;

use clap::Args;

use super::args::{BackendArgs, ScenarioArgs};
use crate::error::Result;
use crate::model::controller::GainValues;
use crate::ops::evaluate::{run, EvaluateOptions};
use crate::report::print_stdout;

/// The flags of `rise-pso evaluate`.
#[derive(Args, Debug)]
pub struct EvaluateArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    #[command(flatten)]
    backend: BackendArgs,
    /// A gain set KS,BETA1,ALPHA2 (repeatable); with --per-joint, each gain once per joint,
    /// gain by gain (KS_1,..,KS_N,BETA1_1,..).
    #[arg(long, value_name = "KS,B1,A2", allow_hyphen_values = true)]
    gains: Vec<GainValues>,
    /// CSV file with header ks,beta1,alpha2 (with --per-joint: ks_1,..,ks_N,beta1_1,..).
    #[arg(long, value_name = "FILE", conflicts_with = "gains")]
    gains_file: Option<PathBuf>,
    /// With an uncertainty set: one row per gain set and plant (column `plant`, 0-based)
    /// instead of one aggregated row per gain set.
    #[arg(long)]
    per_plant: bool,
    /// Also the metrics of each run, computed where the fitness is: mrse, rms_tau, peak_tau,
    /// tv_tau (the chattering index) and max_e (one row per plant with an uncertainty set).
    #[arg(long)]
    metrics: bool,
    /// The gains an MJCF robot's actuators ship (its `<position kp kv>` servos, or `<general>`
    /// ones of that form), evaluated as the position servo, per joint, instead of --gains.
    #[arg(long, conflicts_with_all = ["gains", "gains_file"])]
    shipped: bool,
}

/// Evaluates the gain sets and prints the CSV.
pub fn exec(a: EvaluateArgs) -> Result<()> {
    let o = EvaluateOptions {
        scenario: a.scenario.options(),
        backend: a.backend.options(),
        gains: a.gains,
        gains_file: a.gains_file,
        per_plant: a.per_plant,
        metrics: a.metrics,
        shipped: a.shipped,
    };
    let setup = super::args::load_setup(&o.scenario)?;
    print_stdout(&run(&o, &setup)?)
}
