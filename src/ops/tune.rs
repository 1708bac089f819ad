//! `tune`: one PSO, on any robot.

use super::options::{BackendOptions, PsoOptions, ScenarioOptions};
use super::setup::{Setup, Which};
use super::{progress, Backends};
use crate::config::Config;
use crate::error::Result;
use crate::eval::Evaluator;
use crate::model::cost::Metrics;
use crate::report::tune::TuneReport;
use crate::report::{json_line, GainMap};

/// What `tune` takes: the scenario, the backend and the PSO's overrides.
#[derive(Clone, Debug, Default)]
pub struct TuneOptions {
    /// What is simulated.
    pub scenario: ScenarioOptions,
    /// Which backend evaluates.
    pub backend: BackendOptions,
    /// The PSO's overrides and seed.
    pub pso: PsoOptions,
}

/// What one `tune` found, before it is printed: the report (one shape for every robot) and
/// the evaluator as it describes itself.
pub struct Tuned {
    /// `tune --format json`'s content.
    pub report: TuneReport,
    /// The evaluator as it describes itself.
    pub describe: String,
}

impl Tuned {
    /// What `tune --format json` prints.
    pub fn json(&self) -> Result<String> {
        json_line(&self.report)
    }

    /// What `tune` prints.
    pub fn text(&self) -> String {
        self.report.text(&self.describe)
    }
}

/// `fitness` of the report: what the fitness is over an uncertainty set of `plants` plants.
fn fitness_over(cfg: &Config, aggregate: impl std::fmt::Display, plants: usize) -> String {
    let what = if cfg.cost.is_mrse() { "MRSE" } else { "cost" };
    format!("{aggregate} {what} over {plants} plants")
}

/// `metrics` and `metrics_per_plant` of the report: the metrics on the nominal plant (`nominal`
/// evaluates them, given with an uncertainty set; without one the fitness's single plant is
/// the nominal one), and with an uncertainty set those on each plant (`each`).
fn split_metrics(
    each: Option<Vec<Metrics>>,
    nominal: Option<&mut dyn FnMut() -> Result<Metrics>>,
) -> Result<(Option<Metrics>, Option<Vec<Metrics>>)> {
    let Some(each) = each else {
        return Ok((None, None));
    };
    Ok(match nominal {
        None => (each.first().copied(), None),
        Some(f) => (Some(f()?), Some(each)),
    })
}

/// Runs `tune` on `setup` (what `a.scenario` describes, or a setup from elsewhere): `a.pso`
/// over its PSO settings, `a.backend`'s evaluator; `stop` is asked before every iteration (see
/// [`crate::drive::swarm::tune_until`]). A progress bar unless `quiet`. The stiffness warning,
/// and the warning of a first iteration that diverged everywhere, go to `a.backend.notify`
/// and into the report.
pub fn run(
    a: &TuneOptions,
    mut setup: Setup,
    stop: &dyn Fn() -> Result<()>,
    quiet: bool,
) -> Result<Tuned> {
    setup.apply_pso(&a.pso)?;
    let stiff = setup.stiffness_warning();
    if let Some(w) = &stiff {
        a.backend.notify.warn(w);
    }
    let backends = Backends::new(&a.backend);
    let mut ev = setup.evaluator(&backends, Which::Fitness)?;
    // With an f32 backend: the f64 reference, which checks would-be bests (--verify-best)
    // and gives the tuned gains' reference cost.
    let mut reference = ev.f64_reference(a.backend.threads)?;
    let cfg = setup.config().clone();
    let (pso, note) = setup.pso_for(ev.as_ref());
    if let Some(w) = &note {
        a.backend.notify.warn(w);
    }
    let bar = progress(quiet, cfg.pso.iterations as u64, "tune");
    let r = crate::drive::swarm::tune_until(
        &pso,
        a.pso.seed,
        ev.as_mut(),
        reference.as_mut().map(|r| r.as_mut() as &mut dyn Evaluator),
        stop,
        |k, _| bar.set_position(k as u64),
    )?;
    bar.finish_and_clear();
    let dim = r.best.len();
    let best_cost_f64 = match reference.as_mut() {
        Some(f64) if dim > 0 => Some(f64.evaluate_positions(&r.best, dim)?[0]),
        _ => None,
    };
    let warning = first_iteration_warning(&r.history, stiff);
    if let Some(w) = &warning {
        a.backend.notify.warn(w);
    }
    let metrics = if r.best_cost.is_finite() {
        Some(ev.evaluate_positions_metrics(&r.best, dim)?)
    } else {
        None
    };
    let aggregate = setup.aggregate();
    let mut nominal = || -> Result<Metrics> {
        let mut ev = setup.evaluator(&backends, Which::Nominal)?;
        Ok(ev.evaluate_positions_metrics(&r.best, dim)?[0])
    };
    let (metrics, metrics_per_plant) = split_metrics(
        metrics,
        aggregate
            .is_some()
            .then_some(&mut nominal as &mut dyn FnMut() -> _),
    )?;
    let (alpha1, alpha1_label) = setup.alpha1_of(&r.best);
    let report = TuneReport {
        seed: a.pso.seed,
        backend: ev.backend(),
        precision: ev.precision(),
        device: ev.device(),
        robot: setup.robot(),
        controller: cfg.controller.kind,
        start: cfg.scenario.start,
        alpha1,
        gains: GainMap::new(&setup.gain_names(dim), &r.best),
        best_cost: r.best_cost,
        best_cost_f64,
        fitness: aggregate.map(|x| fitness_over(&cfg, x, ev.plants())),
        metrics,
        metrics_per_plant,
        evaluations: r.evaluations,
        stop: r.stop,
        history: r.history,
        warning,
        version: env!("CARGO_PKG_VERSION"),
        alpha1_label,
        settings: setup.settings()?,
    };
    Ok(Tuned {
        report,
        describe: ev.describe(),
    })
}

/// The warning of a first iteration that diverged everywhere (with the stiffness warning's
/// reason, if there is one).
fn first_iteration_warning(history: &[f64], stiff: Option<String>) -> Option<String> {
    if history.first().is_none_or(|c| c.is_finite()) {
        return None;
    }
    Some(match stiff {
        Some(w) => format!("every gain set of the first iteration diverged: {w}"),
        None => "every gain set of the first iteration diverged (fitness inf): try robot.armature, a smaller dt or a smaller box".to_string(),
    })
}
