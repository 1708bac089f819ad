//! `rise-pso tune`: one PSO.

use clap::Args;

use super::args::{BackendArgs, Format, PsoArgs, ScenarioArgs};
use super::{make_evaluator, progress};
use crate::error::Result;
use crate::eval::{f64_reference, Evaluator};
use crate::model::rise::Gains;
use crate::pso;
use crate::report::tune::TuneReport;
use crate::report::{self, json_line, print_stdout};

#[derive(Args, Debug)]
pub struct TuneArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    #[command(flatten)]
    backend: BackendArgs,
    #[command(flatten)]
    pso: PsoArgs,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
}

pub fn exec(a: TuneArgs, quiet: bool) -> Result<()> {
    let mut cfg = a.scenario.load_config()?;
    a.pso.apply(&mut cfg.pso)?;
    cfg.pso.validate(a.pso.dim())?;
    let mut ev = make_evaluator(&a.backend, cfg.ensemble()?)?;
    // With an f32 backend: the f64 reference, which checks would-be bests (--verify-best)
    // and gives the tuned gains' reference cost.
    let mut reference = f64_reference(ev.as_ref(), a.backend.threads)?;
    let bar = progress(quiet, cfg.pso.iterations as u64, "tune");
    let r = pso::tune(
        &cfg.pso,
        a.pso.seed,
        ev.as_mut(),
        reference.as_mut().map(|r| r as &mut dyn Evaluator),
        |k, _| bar.set_position(k as u64),
    )?;
    bar.finish_and_clear();
    let g = Gains::from_slice(&r.best);
    let best_cost_f64 = reference
        .as_mut()
        .map(|r| r.evaluate(std::slice::from_ref(&g)).map(|c| c[0]))
        .transpose()?;
    match a.format {
        Format::Json => {
            let rep = TuneReport {
                seed: a.pso.seed,
                backend: ev.backend(),
                start: cfg.scenario.start,
                alpha1: g.alpha1_or(cfg.controller.alpha1),
                ks: g.ks,
                beta1: g.beta1,
                alpha2: g.alpha2,
                best_cost: r.best_cost,
                best_cost_f64,
                evaluations: r.evaluations,
                stop: r.stop,
                history: &r.history,
                precision: ev.precision(),
                adapter: ev.device(),
                version: env!("CARGO_PKG_VERSION"),
                settings: &cfg,
            };
            print_stdout(&json_line(&rep)?)
        }
        Format::Text => print_stdout(&report::tune::text(
            &cfg,
            a.pso.seed,
            &ev.describe(),
            ev.ensemble(),
            &g,
            &r,
            best_cost_f64,
        )),
    }
}
