//! `rise-pso tune`: one PSO.

use clap::Args;

use super::args::{BackendArgs, Format, PsoArgs, ScenarioArgs};
use super::{make_evaluator, progress};
use crate::config::Config;
use crate::error::Result;
use crate::eval::cpu::f64_reference;
use crate::eval::{Ensemble, Evaluator};
use crate::model::controller::Gains;
use crate::model::cost::Metrics;
use crate::pso::PsoResult;
use crate::report::tune::{BestChecks, TuneReport};
use crate::report::{self, json_line, print_stdout};

// Public fields, so that the Python binding builds the same flags; each documents itself as
// its --help text (a doc comment on a field would change --help).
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
/// iteration (see [`crate::tune::tune_until`]). A progress bar unless `quiet`.
pub fn run(
    a: &TuneArgs,
    mut cfg: Config,
    stop: &dyn Fn() -> Result<()>,
    quiet: bool,
) -> Result<Tuned> {
    a.pso.apply(&mut cfg.pso)?;
    cfg.pso.validate(a.pso.dim_for(cfg.controller.kind)?)?;
    let mut ev = make_evaluator(&a.backend, cfg.ensemble()?)?;
    // With an f32 backend: the f64 reference, which checks would-be bests (--verify-best)
    // and gives the tuned gains' reference cost.
    let mut reference = f64_reference(ev.as_ref(), a.backend.threads)?;
    let bar = progress(quiet, cfg.pso.iterations as u64, "tune");
    let r = crate::tune::tune_until(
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
        ensemble: ev.ensemble().clone(),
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

/// Runs `tune` and prints its report.
pub fn exec(a: TuneArgs, quiet: bool) -> Result<()> {
    let cfg = a.scenario.load_config()?;
    let t = run(&a, cfg, &crate::pso::never, quiet)?;
    match a.format {
        Format::Json => print_stdout(&t.json()?),
        Format::Text => print_stdout(&t.text()),
    }
}
