//! `evaluate`: the fitness (or `[cost]`, or every metric) of gain sets on any robot, as CSV.

use std::path::PathBuf;

use super::options::{needs_uncertainty, BackendOptions, ScenarioOptions};
use super::setup::{Setup, Which};
use super::Backends;
use crate::error::{Error, Result};
use crate::eval::Evaluator;
use crate::files::{read_gains_file_of, read_rows_file};
use crate::model::controller::{GainValues, Gains};
use crate::report;

/// What `evaluate` takes.
#[derive(Clone, Debug, Default)]
pub struct EvaluateOptions {
    /// What is simulated.
    pub scenario: ScenarioOptions,
    /// Which backend evaluates.
    pub backend: BackendOptions,
    /// Gain sets as typed (`--gains`): the controller's values, or with per-joint gains each
    /// of them per joint.
    pub gains: Vec<GainValues>,
    /// A CSV file of gain sets instead (a header of the gains' names).
    pub gains_file: Option<PathBuf>,
    /// Each plant's cost of an uncertainty set instead of the aggregate.
    pub per_plant: bool,
    /// Every metric of every plant.
    pub metrics: bool,
    /// The gains the robot's actuators ship instead ([`Setup::shipped`]).
    pub shipped: bool,
}

/// Evaluates the gain sets of `a` on `setup`: what `evaluate` prints, as CSV. The gain sets
/// are read and checked before the evaluator is built.
pub fn run(a: &EvaluateOptions, setup: &Setup) -> Result<String> {
    if a.shipped {
        if !a.gains.is_empty() || a.gains_file.is_some() {
            return Err(Error::input(
                "--shipped evaluates the actuators' own gains: give it without --gains or --gains-file",
            ));
        }
        let (servo, gains) = setup.shipped()?;
        let a = EvaluateOptions {
            gains: vec![GainValues(gains)],
            shipped: false,
            ..a.clone()
        };
        return run(&a, &servo);
    }
    if a.per_plant && setup.aggregate().is_none() {
        return Err(needs_uncertainty("--per-plant"));
    }
    let backends = Backends::new(&a.backend);
    match setup.per_joint_dims() {
        Some(dims) => {
            let (rows, dim) = rows_of(a, setup, &dims)?;
            let mut ev = setup.evaluator(&backends, Which::Fitness)?;
            ev.check_dim(dim)?;
            per_joint(a, setup, ev.as_mut(), &rows, dim)
        }
        None => {
            let gains = gains_of(a, setup)?;
            let mut ev = setup.evaluator(&backends, Which::Fitness)?;
            shared(a, setup, ev.as_mut(), &gains)
        }
    }
}

/// `a`'s gain sets the joints share, each checked against the controller.
fn gains_of(a: &EvaluateOptions, setup: &Setup) -> Result<Vec<Gains>> {
    let kind = setup.kind();
    match &a.gains_file {
        Some(path) => read_gains_file_of(path, kind),
        None if a.gains.is_empty() => Err(Error::input(
            "give --gains KS,B1,A2 (repeatable) or --gains-file FILE",
        )),
        None => a.gains.iter().map(|g| g.of(kind)).collect(),
    }
}

/// `a`'s per-joint gain sets, rows of one of the lengths `dims`, checked against the robot.
fn rows_of(a: &EvaluateOptions, setup: &Setup, dims: &[usize]) -> Result<(Vec<f64>, usize)> {
    let (rows, dim) = match &a.gains_file {
        Some(path) => {
            let headers: Vec<Vec<String>> = dims.iter().map(|&d| setup.gain_names(d)).collect();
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
    setup.check_dim(dim)?;
    Ok((rows, dim))
}

/// The column of the fitness: the MRSE, or the weighted cost of `[cost]`.
fn what(setup: &Setup) -> &'static str {
    if setup.config().cost.is_mrse() {
        "mrse"
    } else {
        "cost"
    }
}

/// Gain sets the joints share.
fn shared(
    a: &EvaluateOptions,
    setup: &Setup,
    ev: &mut dyn Evaluator,
    gains: &[Gains],
) -> Result<String> {
    let cfg = setup.config();
    let (kind, alpha1, cost) = (cfg.controller.kind, cfg.controller.alpha1, cfg.cost);
    let m = ev.plants();
    Ok(if a.metrics {
        let metrics = ev.evaluate_metrics(gains)?;
        let costs: Option<Vec<f64>> =
            (!cost.is_mrse()).then(|| metrics.iter().map(|x| cost.of(x)).collect());
        report::evaluate::metrics_csv(gains, kind, alpha1, m, &metrics, costs.as_deref())
    } else if a.per_plant {
        let each = ev.evaluate_each(gains)?;
        report::evaluate::per_plant_csv(gains, kind, alpha1, m, what(setup), &each)
    } else {
        // Nominal: the MRSE; robust: the aggregate over the M plants, named by its rule.
        let fitness = ev.evaluate(gains)?;
        let aggregate = setup.aggregate();
        report::evaluate::csv(gains, kind, alpha1, aggregate, what(setup), &fitness)
    })
}

/// Per-joint gain sets, rows of `dim` values.
fn per_joint(
    a: &EvaluateOptions,
    setup: &Setup,
    ev: &mut dyn Evaluator,
    rows: &[f64],
    dim: usize,
) -> Result<String> {
    let names = setup.gain_names(dim);
    let cost = setup.config().cost;
    let m = ev.plants();
    Ok(if a.metrics {
        let metrics = ev.evaluate_positions_metrics(rows, dim)?;
        let costs: Option<Vec<f64>> =
            (!cost.is_mrse()).then(|| metrics.iter().map(|x| cost.of(x)).collect());
        report::evaluate::rows_metrics_csv(&names, rows, m, &metrics, costs.as_deref())
    } else if a.per_plant {
        let each = ev.evaluate_positions_each(rows, dim)?;
        report::evaluate::rows_csv(&names, rows, m, what(setup), &each)
    } else {
        let fitness = ev.evaluate_positions(rows, dim)?;
        let what = match setup.aggregate() {
            Some(x) => format!("{x}_{}", what(setup)),
            None => what(setup).to_string(),
        };
        report::evaluate::rows_csv(&names, rows, 1, &what, &fitness)
    })
}
