//! `rise-pso evaluate`: the MRSE (or `[cost]`, or every metric) of gain sets, as CSV.

use std::path::PathBuf;

use clap::Args;

use super::args::{BackendArgs, ScenarioArgs};
use crate::config::urdf::{Setup, UrdfConfig};
use crate::error::{Error, Result};
use crate::eval::Evaluator;
use crate::files::read_gains_file_of;
use crate::model::controller::{GainValues, Gains, Kind};
use crate::ops::options::needs_uncertainty;
use crate::ops::{chain_evaluator, make_evaluator};
use crate::report::{self, print_stdout};

/// The flags of `rise-pso evaluate`.
#[derive(Args, Debug)]
pub struct EvaluateArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    #[command(flatten)]
    backend: BackendArgs,
    /// A gain set KS,BETA1,ALPHA2 (repeatable).
    #[arg(long, value_name = "KS,B1,A2", allow_hyphen_values = true)]
    gains: Vec<GainValues>,
    /// CSV file with header ks,beta1,alpha2.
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
}

/// The gain sets of `--gains` or `--gains-file`, as `kind`'s gains.
fn gains_of(a: &EvaluateArgs, kind: Kind) -> Result<Vec<Gains>> {
    match &a.gains_file {
        Some(path) => read_gains_file_of(path, kind),
        None if a.gains.is_empty() => Err(Error::input(
            "give --gains KS,B1,A2 (repeatable) or --gains-file FILE",
        )),
        None => a.gains.iter().map(|g| g.of(kind)).collect(),
    }
}

/// `evaluate` of a URDF robot: the same columns, on the CPU reference.
fn exec_urdf(a: &EvaluateArgs, u: &UrdfConfig) -> Result<()> {
    let kind = u.closed_loop.controller.kind;
    let alpha1 = u.closed_loop.controller.alpha1;
    let gains = gains_of(a, kind)?;
    if a.per_plant {
        return Err(needs_uncertainty("--per-plant"));
    }
    let mut ev = chain_evaluator(&a.backend.options(), u.closed_loop.clone())?;
    let cost = u.closed_loop.cost;
    let what = if cost.is_mrse() { "mrse" } else { "cost" };
    let out = if a.metrics {
        let metrics = ev.evaluate_metrics(&gains)?;
        let costs: Option<Vec<f64>> =
            (!cost.is_mrse()).then(|| metrics.iter().map(|x| cost.of(x)).collect());
        report::evaluate::metrics_csv(&gains, kind, alpha1, 1, &metrics, costs.as_deref())
    } else {
        let fitness = ev.evaluate(&gains)?;
        report::evaluate::csv(&gains, kind, alpha1, None, what, &fitness)
    };
    print_stdout(&out)
}

/// Prints `ks,beta1,alpha2,mrse` (eq. 10) for every gain set given, one CSV row each (per
/// plant with `--per-plant`).
pub fn exec(a: EvaluateArgs) -> Result<()> {
    let cfg = match a.scenario.options().load_setup()? {
        Setup::Paper(c) => *c,
        Setup::Urdf(u) => return exec_urdf(&a, &u),
    };
    let ensemble = cfg.ensemble()?;
    let gains = gains_of(&a, cfg.controller.kind)?;
    let robust = cfg.uncertainty.is_some();
    if a.per_plant && !robust {
        return Err(needs_uncertainty("--per-plant"));
    }
    let m = ensemble.plants();
    let aggregate = ensemble.aggregate;
    let mut ev = make_evaluator(&a.backend.options(), ensemble)?;
    let alpha1 = cfg.controller.alpha1;
    let kind = cfg.controller.kind;
    // The column of the fitness: the MRSE, or the weighted cost of `[cost]`.
    let what = if cfg.cost.is_mrse() { "mrse" } else { "cost" };
    let out = if a.metrics {
        let metrics = ev.evaluate_metrics(&gains)?;
        let costs: Option<Vec<f64>> =
            (!cfg.cost.is_mrse()).then(|| metrics.iter().map(|x| cfg.cost.of(x)).collect());
        report::evaluate::metrics_csv(&gains, kind, alpha1, m, &metrics, costs.as_deref())
    } else if a.per_plant {
        let each = ev.evaluate_each(&gains)?;
        report::evaluate::per_plant_csv(&gains, kind, alpha1, m, what, &each)
    } else {
        // Nominal: the MRSE; robust: the aggregate over the M plants, named by its rule.
        let fitness = ev.evaluate(&gains)?;
        report::evaluate::csv(
            &gains,
            kind,
            alpha1,
            robust.then_some(aggregate),
            what,
            &fitness,
        )
    };
    print_stdout(&out)
}
