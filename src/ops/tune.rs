//! `tune`: one PSO on the paper's arm ([`run`]) or on a URDF robot ([`run_urdf`]).

use super::options::{BackendOptions, PsoOptions, ScenarioOptions};
use super::{chain_evaluator, make_evaluator, progress};
use crate::config::urdf::UrdfConfig;
use crate::config::Config;
use crate::error::Result;
use crate::eval::cpu::f64_reference;
use crate::eval::{Ensemble, Evaluator};
use crate::model::controller::Gains;
use crate::model::cost::Metrics;
use crate::report::tune::{RobotSummary, TuneReport};
use crate::report::{self, json_line, num, GainMap, Settings};
use crate::sim::chain::ChainEnsemble;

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

/// Runs `tune` on `cfg` (what `a.scenario` describes, or a configuration from elsewhere):
/// `a.pso` over its PSO settings, `a.backend`'s evaluator; `stop` is asked before every
/// iteration (see [`crate::drive::swarm::tune_until`]). A progress bar unless `quiet`.
pub fn run(
    a: &TuneOptions,
    mut cfg: Config,
    stop: &dyn Fn() -> Result<()>,
    quiet: bool,
) -> Result<Tuned> {
    a.pso.apply_checked(&mut cfg)?;
    let ensemble = cfg.ensemble()?;
    let mut ev = make_evaluator(&a.backend, ensemble.clone())?;
    // With an f32 backend: the f64 reference, which checks would-be bests (--verify-best)
    // and gives the tuned gains' reference cost.
    let mut reference = f64_reference(ev.as_ref(), a.backend.threads)?;
    let bar = progress(quiet, cfg.pso.iterations as u64, "tune");
    let r = crate::drive::swarm::tune_until(
        &cfg.pso,
        a.pso.seed,
        ev.as_mut(),
        reference.as_mut().map(|r| r as &mut dyn Evaluator),
        stop,
        |k, _| bar.set_position(k as u64),
    )?;
    bar.finish_and_clear();
    let g = Gains::from_slice(&r.best);
    let best_cost_f64 = reference
        .as_mut()
        .map(|r| r.evaluate(std::slice::from_ref(&g)).map(|c| c[0]))
        .transpose()?;
    let metrics = if r.best_cost.is_finite() {
        Some(ev.evaluate_metrics(std::slice::from_ref(&g))?)
    } else {
        None
    };
    let kind = cfg.controller.kind;
    let mut names: Vec<&str> = kind.gain_names().to_vec();
    if kind.is_rise() && g.alpha1.is_some() {
        names.push("alpha1");
    }
    let robust = cfg.uncertainty.is_some();
    let mut nominal = || -> Result<Metrics> {
        let mut ev = make_evaluator(&a.backend, Ensemble::nominal(cfg.closed_loop()?))?;
        Ok(ev.evaluate_metrics(std::slice::from_ref(&g))?[0])
    };
    let (metrics, metrics_per_plant) = split_metrics(
        metrics,
        robust.then_some(&mut nominal as &mut dyn FnMut() -> _),
    )?;
    let report = TuneReport {
        seed: a.pso.seed,
        backend: ev.backend(),
        precision: ev.precision(),
        device: ev.device(),
        robot: RobotSummary::paper(&cfg),
        controller: kind,
        start: cfg.scenario.start,
        alpha1: g.alpha1_or(cfg.controller.alpha1),
        gains: GainMap::new(&names, &kind.values(&g)),
        best_cost: r.best_cost,
        best_cost_f64,
        fitness: robust.then(|| fitness_over(&cfg, ensemble.aggregate, ensemble.plants())),
        metrics,
        metrics_per_plant,
        evaluations: r.evaluations,
        stop: r.stop,
        history: r.history,
        warning: None,
        version: env!("CARGO_PKG_VERSION"),
        alpha1_label: report::alpha1_label(&cfg),
        settings: Settings {
            config: cfg,
            uncertainty: None,
        },
    };
    Ok(Tuned {
        report,
        describe: ev.describe(),
    })
}

/// The PSO's overrides over a URDF robot's `[pso]` (`cfg`, its sections read as for the
/// paper's arm), checked: shared gains as for the paper's arm, per-joint ones with one bound
/// per gain (repeated for each joint) or one per gain and joint ([`UrdfConfig::joint_box`]).
pub fn urdf_pso(a: &PsoOptions, u: &UrdfConfig, cfg: &mut Config) -> Result<()> {
    let dim = a.dim_for(cfg.controller.kind)?;
    a.apply(&mut cfg.pso)?;
    if u.closed_loop.controller.per_joint {
        u.joint_box(&mut cfg.pso)
    } else {
        crate::drive::swarm::check_gain_dim(&cfg.pso)?;
        cfg.pso.validate(dim)
    }
}

/// The largest ks of a RISE box: its first value, or with per-joint gains the largest of the
/// first N (ks_1..ks_N).
pub fn ks_upper(upper: &[f64], cl: &crate::sim::chain::ChainLoop) -> f64 {
    let n = if cl.controller.per_joint {
        cl.joints()
    } else {
        1
    };
    upper[..n.min(upper.len())]
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max)
}

/// `tune` of a URDF robot on the CPU reference: the same PSO as [`run`]. The stiffness
/// warning, and the warning of a first iteration that diverged everywhere, go to stderr and
/// into the report.
pub fn run_urdf(
    a: &TuneOptions,
    u: UrdfConfig,
    stop: &dyn Fn() -> Result<()>,
    quiet: bool,
) -> Result<Tuned> {
    let mut cfg = u.base.clone();
    let kind = cfg.controller.kind;
    urdf_pso(&a.pso, &u, &mut cfg)?;
    let per_joint = u.closed_loop.controller.per_joint;
    let cl = u.closed_loop.clone();
    let stiff = kind
        .is_rise()
        .then(|| cl.stiffness_warning(Some(ks_upper(&cfg.pso.upper, &cl))))
        .flatten();
    if let Some(w) = &stiff {
        eprintln!("rise-pso: warning: {w}");
    }
    let plants = u.ensemble()?;
    let first = plants.first().clone();
    // With an f32 backend: the f64 CPU reference, which checks would-be bests (--verify-best)
    // and gives the tuned gains' reference cost.
    let mut ev = chain_evaluator(&a.backend, plants.clone())?;
    let mut reference = (ev.precision() == "f32")
        .then(|| crate::eval::chain::ChainEvaluator::with_plants(plants, a.backend.threads))
        .transpose()?;
    let bar = progress(quiet, cfg.pso.iterations as u64, "tune");
    let r = crate::drive::swarm::tune_until(
        &cfg.pso,
        a.pso.seed,
        ev.as_mut(),
        reference.as_mut().map(|r| r as &mut dyn Evaluator),
        stop,
        |k, _| bar.set_position(k as u64),
    )?;
    bar.finish_and_clear();
    let best_cost_f64 = match reference.as_mut() {
        Some(r_) if !r.best.is_empty() => Some(r_.evaluate_positions(&r.best, r.best.len())?[0]),
        _ => None,
    };
    let first_diverged = r.history.first().is_some_and(|c| !c.is_finite());
    let warning = match (first_diverged, stiff) {
        (false, _) => None,
        (true, Some(w)) => Some(format!("every gain set of the first iteration diverged: {w}")),
        (true, None) => Some(
            "every gain set of the first iteration diverged (fitness inf): try robot.armature, a smaller dt or a smaller box"
                .to_string(),
        ),
    };
    if let Some(w) = &warning {
        eprintln!("rise-pso: warning: {w}");
    }
    let dim = r.best.len();
    let metrics = if r.best_cost.is_finite() {
        Some(ev.evaluate_positions_metrics(&r.best, dim)?)
    } else {
        None
    };
    let cl = &first;
    let names = u.gain_names(dim);
    let (alpha1, alpha1_label) = if per_joint {
        let tuned = dim > kind.dim() * cl.joints();
        let a1 = cl.controller.alpha1;
        (
            a1,
            if tuned {
                "tuned per joint".to_string()
            } else {
                num(a1)
            },
        )
    } else {
        let g = Gains::from_slice(&r.best);
        (
            g.alpha1_or(cl.controller.alpha1),
            report::alpha1_label(&cfg),
        )
    };
    let robust = u.uncertainty.is_some();
    let mut nominal = || -> Result<Metrics> {
        let mut ev = chain_evaluator(&a.backend, ChainEnsemble::nominal(u.closed_loop.clone()))?;
        Ok(ev.evaluate_positions_metrics(&r.best, dim)?[0])
    };
    let (metrics, metrics_per_plant) = split_metrics(
        metrics,
        robust.then_some(&mut nominal as &mut dyn FnMut() -> _),
    )?;
    let report = TuneReport {
        seed: a.pso.seed,
        backend: ev.backend(),
        precision: ev.precision(),
        device: ev.device(),
        robot: RobotSummary::of(&u.urdf, cl),
        controller: kind,
        start: cfg.scenario.start,
        alpha1,
        gains: GainMap::new(&names, &r.best),
        best_cost: r.best_cost,
        best_cost_f64,
        fitness: u
            .uncertainty
            .as_ref()
            .map(|x| fitness_over(&cfg, x.aggregate, ev.plants())),
        metrics,
        metrics_per_plant,
        evaluations: r.evaluations,
        stop: r.stop,
        history: r.history,
        warning,
        version: env!("CARGO_PKG_VERSION"),
        alpha1_label,
        settings: Settings {
            config: cfg,
            uncertainty: u.uncertainty.clone(),
        },
    };
    Ok(Tuned {
        describe: ev.describe(),
        report,
    })
}
