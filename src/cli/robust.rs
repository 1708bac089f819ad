//! `rise-pso robust`: nominal- against robust-tuned gains, on held-out plants.

use std::path::PathBuf;

use clap::Args;

use super::args::{BackendArgs, Format, PsoArgs, ScenarioArgs};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::eval::Ensemble;
use crate::files::prepare_dir;
use crate::model::controller::Gains;
use crate::model::uncertainty::Uncertainty;
use crate::ops::options::check_runs;
use crate::ops::{progress, Backends};
use crate::report::robust::RobustReport;
use crate::report::{self, json_line, print_stdout};

/// The flags of `rise-pso robust`.
#[derive(Args, Debug)]
pub struct RobustArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    #[command(flatten)]
    backend: BackendArgs,
    #[command(flatten)]
    pso: PsoArgs,
    /// Held-out plants (an uncertainty file) on which every result is evaluated.
    #[arg(long, value_name = "FILE")]
    test: PathBuf,
    /// Seeds S..S+R-1 (S = --seed), each tuned both ways.
    #[arg(long, default_value_t = 10, allow_negative_numbers = true)]
    runs: usize,
    /// Write robust.json, heldout.csv and the figure heldout-cdf.{svg,png} into DIR.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
}

/// Tunes `--runs` seeds on the nominal arm and on the training set, evaluates both (and the
/// paper's gains) on the `--test` plants ([`crate::robust::compare`]) and reports them.
pub fn exec(a: RobustArgs, quiet: bool) -> Result<()> {
    let mut cfg = a.scenario.options().load_config()?;
    if cfg.uncertainty.is_none() {
        return Err(Error::config(
            "robust needs a training set: --uncertainty FILE or [uncertainty] in the config",
        ));
    }
    a.pso.options().apply_checked(&mut cfg)?;
    check_runs(a.runs, a.pso.seed)?;
    let test_set = Uncertainty::load(&a.test)?;
    let train = cfg.ensemble()?;
    let test = Config {
        uncertainty: Some(test_set.clone()),
        ..cfg.clone()
    }
    .ensemble()?;
    let nominal = Ensemble::nominal(cfg.closed_loop()?);
    let out_dir = a.out.as_deref().map(prepare_dir).transpose()?;
    let (train_plants, test_plants) = (train.plants(), test.plants());
    let aggregate = train.aggregate.to_string();
    let backend = a.backend.options();
    let backends = Backends::new(&backend);
    let mut ev_nominal = backends.make(nominal)?;
    let mut ev_train = backends.make(train)?;
    let mut ev_test = backends.make(test)?;
    let seeds: Vec<u64> = (0..a.runs as u64).map(|i| a.pso.seed + i).collect();
    let train_name = format!("robust-tuned ({aggregate} of {train_plants})");
    let bar = progress(quiet, 1, "robust comparison");
    // The paper's gains are RISE's: a reference for RISE alone.
    let paper = Gains {
        alpha1: Some(cfg.controller.alpha1),
        ..Gains::PAPER
    };
    let methods = crate::robust::compare(
        &cfg.pso,
        &seeds,
        cfg.controller
            .kind
            .is_rise()
            .then_some(("paper's gains", paper)),
        crate::robust::Evaluators {
            nominal: ev_nominal.as_mut(),
            train: ev_train.as_mut(),
            test: ev_test.as_mut(),
        },
        &train_name,
    )?;
    bar.finish_and_clear();
    let rep = RobustReport {
        version: env!("CARGO_PKG_VERSION"),
        backend: ev_test.backend(),
        precision: ev_test.precision(),
        adapter: ev_test.device(),
        seeds,
        train_plants,
        test_plants,
        aggregate,
        settings: &cfg,
        test_set: &test_set,
        methods: &methods,
    };
    let text = report::robust::text(&rep);
    if let Some(dir) = &out_dir {
        report::robust::write_outputs(dir, &rep, &text)?;
    }
    match a.format {
        Format::Json => print_stdout(&json_line(&rep)?),
        Format::Text => print_stdout(&text),
    }
}
