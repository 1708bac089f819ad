//! `rise-pso compare`: the controllers (RISE, SMC-sat, SMC, PD) tuned by the same PSO with the
//! same seeds on the same arm and task, each in its own box, then compared on tracking and
//! chattering on the nominal arm (and on held-out plants with `--test`).

use std::path::PathBuf;

use clap::Args;

use super::args::{check_runs, BackendArgs, Format, PsoArgs, ScenarioArgs};
use super::{progress, Backends};
use crate::compare::{parse_kinds, summarize, tune_kind, KindEvaluators, KindResult};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::eval::Ensemble;
use crate::files::prepare_dir;
use crate::model::controller::Kind;
use crate::model::uncertainty::Uncertainty;
use crate::pso::{self, PsoSettings};
use crate::report::compare::{CompareReport, KindReport};
use crate::report::{self, json_line, print_stdout};

/// `compare`'s flags.
// Public fields, so that a binding can build the same flags; each documents itself as its
// --help text (a doc comment on a field would change --help).
#[allow(missing_docs)]
#[derive(Args, Debug)]
pub struct CompareArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub backend: BackendArgs,
    #[command(flatten)]
    pub pso: PsoArgs,
    /// The controllers to tune and compare, in this order, each once.
    #[arg(long, value_name = "KINDS", default_value = "rise,smc-sat,smc,pd")]
    pub controllers: String,
    /// Runs per controller; run i uses seed S + i (S = --seed), the same for every controller.
    #[arg(long, default_value_t = 10, allow_negative_numbers = true)]
    pub runs: usize,
    /// Held-out plants (an uncertainty file) on which every run's best gains are evaluated.
    #[arg(long, value_name = "FILE")]
    pub test: Option<PathBuf>,
    /// Write compare.json, compare.csv, compare.txt, tau-KIND.csv and the figures
    /// fig-torque.{svg,png} and fig-mrse-tv.{svg,png} into DIR.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
}

/// What `compare` found, before it is printed.
pub struct Compared {
    /// Each controller's settings, runs and summary, in the order of `--controllers`.
    pub kinds: Vec<KindResult>,
    /// Runs per controller.
    pub runs: usize,
    /// The first seed.
    pub seed: u64,
    /// The plants the PSO's fitness is taken over (1: the nominal arm).
    pub train_plants: usize,
    /// The held-out plants, with `--test`.
    pub test_set: Option<Uncertainty>,
    /// The evaluator's backend (`cpu`, `gpu`), precision, device and description.
    pub backend: &'static str,
    /// See `backend`.
    pub precision: &'static str,
    /// See `backend`.
    pub device: String,
    /// See `backend`.
    pub describe: String,
}

/// The configuration of one kind: the file (or the paper's defaults) with the kind set, the
/// scenario and PSO flags over it, the kind's box (`[pso]`'s for RISE, `[controller.<kind>]`'s
/// or the default for the others): what `tune --controller KIND` with the same flags builds.
fn kind_config(a: &CompareArgs, file: &Config, kind: Kind) -> Result<Config> {
    let mut c = file.clone();
    c.controller.kind = kind;
    if !kind.is_rise() {
        // [pso] lower/upper are RISE's box; the other kinds have their own.
        let rise = PsoSettings::default();
        c.pso.lower = rise.lower;
        c.pso.upper = rise.upper;
    }
    let mut c = a.scenario.over(c)?;
    // --tune-alpha1 is RISE's fourth gain; the sliding-mode kinds tune their λ anyway.
    let mut pso = a.pso.clone();
    pso.tune_alpha1 &= kind.is_rise();
    let dim = pso.dim_for(kind)?;
    pso.apply(&mut c.pso)?;
    c.pso.validate(dim)?;
    c.ensemble()?;
    Ok(c)
}

/// Runs `compare` on the configuration `file` (the --config file's, or one from elsewhere: the
/// Python binding's dict), the flags of `a` over it: refuses bad input before any work, tunes every kind (one study of `--runs`
/// seeds each, one batch per iteration), evaluates the runs' best gains and, with `--out`,
/// writes the files. `stop` is asked before every iteration. A progress bar unless `quiet`.
pub fn run(
    a: &CompareArgs,
    file: Config,
    stop: &dyn Fn() -> Result<()>,
    quiet: bool,
) -> Result<Compared> {
    if a.scenario.controller.is_some() {
        return Err(Error::config(
            "compare tunes the controllers of --controllers KINDS; --controller is for one kind (tune, study)",
        ));
    }
    if a.pso.lower.is_some() || a.pso.upper.is_some() {
        return Err(Error::config(
            "compare tunes each controller in its own box: set [pso] lower/upper (rise) or [controller.<kind>] lower/upper in --config, not --lower/--upper",
        ));
    }
    let kinds = parse_kinds(&a.controllers)?;
    check_runs(a.runs, a.pso.seed)?;
    let configs = kinds
        .iter()
        .map(|&k| kind_config(a, &file, k))
        .collect::<Result<Vec<_>>>()?;
    if a.runs.saturating_mul(configs[0].pso.particles) > pso::MAX_PARTICLES {
        return Err(Error::config(format!(
            "--runs x particles must be at most {}",
            pso::MAX_PARTICLES
        )));
    }
    let test_set = a.test.as_deref().map(Uncertainty::load).transpose()?;
    let test_ensemble = |c: &Config| -> Result<Option<Ensemble>> {
        test_set
            .as_ref()
            .map(|t| {
                Config {
                    uncertainty: Some(t.clone()),
                    ..c.clone()
                }
                .ensemble()
            })
            .transpose()
    };
    for c in &configs {
        test_ensemble(c)?;
    }
    if let Some(dir) = &a.out {
        prepare_dir(dir)?;
    }

    let seeds: Vec<u64> = (0..a.runs as u64).map(|i| a.pso.seed + i).collect();
    let backends = Backends::new(&a.backend);
    let iterations: usize = configs.iter().map(|c| c.pso.iterations).sum();
    let bar = progress(quiet, iterations as u64, "compare");
    let step = || {
        bar.inc(1);
        stop()
    };
    let mut kinds_out = Vec::with_capacity(kinds.len());
    let mut about = None;
    for (&kind, cfg) in kinds.iter().zip(configs) {
        bar.set_message(format!("compare {kind}"));
        let mut tune = backends.make(cfg.ensemble()?)?;
        let mut nominal = match cfg.uncertainty {
            Some(_) => Some(backends.make(Ensemble::nominal(cfg.closed_loop()?))?),
            None => None,
        };
        let mut test = test_ensemble(&cfg)?.map(|e| backends.make(e)).transpose()?;
        let runs = tune_kind(
            &cfg.pso,
            &seeds,
            KindEvaluators {
                tune: tune.as_mut(),
                nominal: nominal.as_deref_mut().map(|e| e as _),
                test: test.as_deref_mut().map(|e| e as _),
            },
            a.backend.threads,
            &step,
        )?;
        about.get_or_insert_with(|| {
            (
                tune.backend(),
                tune.precision(),
                tune.device(),
                tune.describe(),
                tune.plants(),
            )
        });
        let summary = summarize(&runs)?;
        kinds_out.push(KindResult {
            kind,
            settings: cfg,
            runs,
            summary,
        });
    }
    bar.finish_and_clear();
    let (backend, precision, device, describe, train_plants) =
        about.ok_or_else(|| Error::config("no controllers to compare"))?;
    let c = Compared {
        kinds: kinds_out,
        runs: a.runs,
        seed: a.pso.seed,
        train_plants,
        test_set,
        backend,
        precision,
        device,
        describe,
    };
    if let Some(dir) = &a.out {
        let trajectories = c
            .kinds
            .iter()
            .map(KindResult::best_trajectory)
            .collect::<Result<Vec<_>>>()?;
        report::compare::write_outputs(dir, &c.report(), &c.text(), &trajectories)?;
    }
    Ok(c)
}

impl Compared {
    /// `compare --format json`'s content, and compare.json's.
    pub fn report(&self) -> CompareReport<'_> {
        CompareReport {
            version: env!("CARGO_PKG_VERSION"),
            backend: self.backend,
            precision: self.precision,
            adapter: self.device.clone(),
            runs: self.runs,
            seed: self.seed,
            train_plants: self.train_plants,
            controllers: self.kinds.iter().map(|k| k.kind).collect(),
            test_set: self.test_set.as_ref(),
            kinds: self.kinds.iter().map(KindReport::of).collect(),
        }
    }

    /// What `compare --format json` prints.
    pub fn json(&self) -> Result<String> {
        json_line(&self.report())
    }

    /// What `compare` prints.
    pub fn text(&self) -> String {
        report::compare::text(&self.report(), &self.describe)
    }
}

/// Runs `compare` and prints its report.
pub fn exec(a: CompareArgs, quiet: bool) -> Result<()> {
    let file = match &a.scenario.config {
        Some(path) => Config::load(path)?,
        None => Config::default(),
    };
    let c = run(&a, file, &pso::never, quiet)?;
    match a.format {
        Format::Json => print_stdout(&c.json()?),
        Format::Text => print_stdout(&c.text()),
    }
}
