//! `rise-pso evaluate`: the MRSE (or `[cost]`, or every metric) of gain sets, as CSV.

use std::path::PathBuf;

use clap::Args;

use super::args::{BackendArgs, ScenarioArgs};
use crate::config::urdf::{Setup, UrdfConfig};
use crate::error::{Error, Result};
use crate::eval::Evaluator;
use crate::files::{read_gains_file_of, read_rows_file};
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

/// A URDF robot's per-joint gain sets from `--gains` or `--gains-file`: the rows and their
/// length, checked against the robot's joints.
fn rows_of(a: &EvaluateArgs, u: &UrdfConfig, ev: &dyn Evaluator) -> Result<(Vec<f64>, usize)> {
    let dims = per_joint_dims(u);
    let (rows, dim) = match &a.gains_file {
        Some(path) => {
            let headers: Vec<Vec<String>> = dims.iter().map(|&d| u.gain_names(d)).collect();
            read_rows_file(path, &headers)?
        }
        None if a.gains.is_empty() => return Err(Error::input(
            "give --gains with one value of each gain per joint (repeatable) or --gains-file FILE",
        )),
        None => {
            let dim = a.gains[0].0.len();
            if let Some(g) = a.gains.iter().find(|g| g.0.len() != dim) {
                return Err(Error::input(format!(
                    "--gains: every gain set needs {dim} values like the first, got {}",
                    g.0.len()
                )));
            }
            (a.gains.iter().flat_map(|g| g.0.clone()).collect(), dim)
        }
    };
    ev.check_dim(dim)?;
    Ok((rows, dim))
}

/// The lengths of a per-joint gain set of `u`'s controller: k·N, and 4·N for RISE with α1.
fn per_joint_dims(u: &UrdfConfig) -> Vec<usize> {
    let (kind, n) = (u.closed_loop.controller.kind, u.closed_loop.joints());
    let mut dims = vec![kind.dim() * n];
    if kind.is_rise() {
        dims.push(4 * n);
    }
    dims
}

/// `evaluate` of a URDF robot with per-joint gains: columns ks_1..alpha2_N (and alpha1_j),
/// then the fitness or the metrics (per plant with `--per-plant` or `--metrics` on an
/// uncertainty set).
fn exec_urdf_per_joint(a: &EvaluateArgs, u: &UrdfConfig, mut ev: Box<dyn Evaluator>) -> Result<()> {
    let (rows, dim) = rows_of(a, u, ev.as_ref())?;
    let names = u.gain_names(dim);
    let cost = u.closed_loop.cost;
    let m = ev.plants();
    let what = if cost.is_mrse() { "mrse" } else { "cost" };
    let out = if a.metrics {
        let metrics = ev.evaluate_positions_metrics(&rows, dim)?;
        let costs: Option<Vec<f64>> =
            (!cost.is_mrse()).then(|| metrics.iter().map(|x| cost.of(x)).collect());
        report::evaluate::rows_metrics_csv(&names, &rows, m, &metrics, costs.as_deref())
    } else if a.per_plant {
        let each = ev.evaluate_positions_each(&rows, dim)?;
        report::evaluate::rows_csv(&names, &rows, m, what, &each)
    } else {
        let fitness = ev.evaluate_positions(&rows, dim)?;
        let what = match &u.uncertainty {
            Some(x) => format!("{}_{what}", x.aggregate),
            None => what.to_string(),
        };
        report::evaluate::rows_csv(&names, &rows, 1, &what, &fitness)
    };
    print_stdout(&out)
}

/// `evaluate` of a URDF robot: the same columns, on the CPU reference.
fn exec_urdf(a: &EvaluateArgs, u: &UrdfConfig) -> Result<()> {
    let robust = u.uncertainty.is_some();
    if a.per_plant && !robust {
        return Err(needs_uncertainty("--per-plant"));
    }
    let mut ev = chain_evaluator(&a.backend.options(), u.ensemble()?)?;
    if u.closed_loop.controller.per_joint {
        return exec_urdf_per_joint(a, u, ev);
    }
    let kind = u.closed_loop.controller.kind;
    let alpha1 = u.closed_loop.controller.alpha1;
    let gains = gains_of(a, kind)?;
    let m = ev.plants();
    let cost = u.closed_loop.cost;
    let what = if cost.is_mrse() { "mrse" } else { "cost" };
    let out = if a.metrics {
        let metrics = ev.evaluate_metrics(&gains)?;
        let costs: Option<Vec<f64>> =
            (!cost.is_mrse()).then(|| metrics.iter().map(|x| cost.of(x)).collect());
        report::evaluate::metrics_csv(&gains, kind, alpha1, m, &metrics, costs.as_deref())
    } else if a.per_plant {
        let each = ev.evaluate_each(&gains)?;
        report::evaluate::per_plant_csv(&gains, kind, alpha1, m, what, &each)
    } else {
        let fitness = ev.evaluate(&gains)?;
        let aggregate = u.uncertainty.as_ref().map(|x| x.aggregate);
        report::evaluate::csv(&gains, kind, alpha1, aggregate, what, &fitness)
    };
    print_stdout(&out)
}

/// Prints `ks,beta1,alpha2,mrse` (eq. 10) for every gain set given, one CSV row each (per
/// plant with `--per-plant`).
pub fn exec(a: EvaluateArgs) -> Result<()> {
    let cfg = match super::args::load_setup(&a.scenario.options())? {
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
