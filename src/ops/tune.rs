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
use crate::pso::PsoResult;
use crate::report::tune::{BestChecks, RobotSummary, TuneReport, UrdfTuneReport};
use crate::report::{self, json_line};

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

/// What one `tune` found, before it is printed: the report's content.
pub struct Tuned {
    /// Every setting, the flags applied.
    pub cfg: Config,
    /// The PSO's seed.
    pub seed: u64,
    /// The best gains (with α1 when it was tuned).
    pub gains: Gains,
    /// The run: best position and cost, history, evaluations, why it stopped.
    pub result: PsoResult,
    /// With an f32 backend: the best gains' cost on the f64 CPU reference.
    pub best_cost_f64: Option<f64>,
    /// The best gains' metrics on each plant (`model::cost`), computed by the evaluator; None
    /// when every evaluation diverged.
    pub metrics: Option<Vec<Metrics>>,
    /// The evaluator's backend (`cpu`, `gpu`), precision and device, and how it describes
    /// itself.
    pub backend: &'static str,
    /// See `backend`.
    pub precision: &'static str,
    /// See `backend`.
    pub device: String,
    /// See `backend`.
    pub describe: String,
    /// The plants the fitness was taken over.
    pub ensemble: Ensemble,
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
    Ok(Tuned {
        seed: a.pso.seed,
        gains: g,
        result: r,
        best_cost_f64,
        metrics,
        backend: ev.backend(),
        precision: ev.precision(),
        device: ev.device(),
        describe: ev.describe(),
        ensemble,
        cfg,
    })
}

impl Tuned {
    /// `tune --format json`'s content.
    pub fn report(&self) -> TuneReport<'_> {
        let (g, r, cfg) = (&self.gains, &self.result, &self.cfg);
        let kind = cfg.controller.kind;
        TuneReport {
            seed: self.seed,
            backend: self.backend,
            start: cfg.scenario.start,
            alpha1: g.alpha1_or(cfg.controller.alpha1),
            controller: (!kind.is_rise()).then_some(kind),
            ks: kind.is_rise().then_some(g.ks),
            beta1: kind.is_rise().then_some(g.beta1),
            alpha2: kind.is_rise().then_some(g.alpha2),
            gains: (!kind.is_rise()).then(|| {
                kind.gain_names()
                    .iter()
                    .copied()
                    .zip(kind.values(g))
                    .collect()
            }),
            best_cost: r.best_cost,
            best_cost_f64: self.best_cost_f64,
            metrics: self.metrics.as_deref(),
            evaluations: r.evaluations,
            stop: r.stop,
            history: &r.history,
            precision: self.precision,
            adapter: self.device.clone(),
            version: env!("CARGO_PKG_VERSION"),
            settings: cfg,
        }
    }

    /// What `tune --format json` prints.
    pub fn json(&self) -> Result<String> {
        json_line(&self.report())
    }

    /// What `tune` prints.
    pub fn text(&self) -> String {
        report::tune::text(
            &self.cfg,
            self.seed,
            &self.describe,
            &self.ensemble,
            &self.gains,
            &self.result,
            &BestChecks {
                best_cost_f64: self.best_cost_f64,
                metrics: self.metrics.as_deref(),
            },
        )
    }
}

/// What `tune` found for a URDF robot: the report (the robot's summary in place of the paper
/// arm's settings) and the evaluator's description.
pub struct UrdfTuned {
    /// `tune --format json`'s content.
    pub report: UrdfTuneReport,
    /// The evaluator as it describes itself.
    pub describe: String,
}

impl UrdfTuned {
    /// What `tune --format json` prints.
    pub fn json(&self) -> Result<String> {
        json_line(&self.report)
    }

    /// What `tune` prints.
    pub fn text(&self) -> String {
        self.report.text(&self.describe)
    }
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
) -> Result<UrdfTuned> {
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
        Some(ev.evaluate_positions_metrics(&r.best, dim)?[0])
    } else {
        None
    };
    let cl = &first;
    let names = u.gain_names(dim);
    let (alpha1, gains) = if per_joint {
        (
            cl.controller.alpha1,
            names.iter().cloned().zip(r.best.iter().copied()).collect(),
        )
    } else {
        let g = Gains::from_slice(&r.best);
        let values = kind.values(&g);
        (
            g.alpha1_or(cl.controller.alpha1),
            kind.gain_names()
                .iter()
                .map(|n| n.to_string())
                .zip(values)
                .collect(),
        )
    };
    let report = UrdfTuneReport {
        seed: a.pso.seed,
        backend: ev.backend(),
        precision: ev.precision(),
        device: ev.device(),
        robot: RobotSummary::of(&u.urdf, cl),
        controller: kind,
        alpha1,
        gain_order: if per_joint {
            names
        } else {
            kind.gain_names().iter().map(|n| n.to_string()).collect()
        },
        gains,
        best_cost: r.best_cost,
        best_cost_f64,
        fitness: u.uncertainty.as_ref().map(|x| {
            let what = if cfg.cost.is_mrse() { "MRSE" } else { "cost" };
            format!("{} {what} over {} plants", x.aggregate, ev.plants())
        }),
        metrics,
        evaluations: r.evaluations,
        stop: r.stop,
        history: r.history.clone(),
        warning,
        version: env!("CARGO_PKG_VERSION"),
    };
    Ok(UrdfTuned {
        describe: ev.describe(),
        report,
    })
}
