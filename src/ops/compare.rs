//! `compare`: the controllers (RISE, SMC-sat, SMC, PD) tuned by the same PSO with the same
//! seeds on the same arm and task, each in its own box, then compared on tracking and
//! chattering on the nominal arm (and on held-out plants with a test set).

use std::path::PathBuf;

use super::options::{check_runs, BackendOptions, PsoOptions, ScenarioOptions};
use super::robust::HeldOut;
use super::{chain_evaluator, progress, Backends};
use crate::config::urdf::{load_setup, names_a_urdf, setup_from_json, Setup, UrdfConfig};
use crate::config::Config;
use crate::drive::kinds::{
    gain_names, parse_kinds, summarize, tune_kind, KindEvaluators, KindResult,
};
use crate::error::{Error, Result};
use crate::eval::Ensemble;
use crate::files::prepare_dir;
use crate::model::controller::{Gains, Kind};
use crate::model::uncertainty::{ChainUncertainty, Uncertainty};
use crate::pso::{self, PsoSettings};
use crate::report::compare::{CompareReport, KindReport};
use crate::report::figures::TorqueRun;
use crate::report::robot::RobotSummary;
use crate::report::{self, json_line};
use crate::sim::chain::ChainEnsemble;
use crate::sim::group::GainSets;

/// What `compare` takes.
#[derive(Clone, Debug)]
pub struct CompareOptions {
    /// What is simulated (its controller must be None: the kinds are `controllers`).
    pub scenario: ScenarioOptions,
    /// Which backend evaluates.
    pub backend: BackendOptions,
    /// The PSO's overrides (no lower/upper: each kind has its own box) and the first seed S.
    pub pso: PsoOptions,
    /// The controllers to tune and compare, comma-separated, in this order, each once.
    pub controllers: String,
    /// Runs per controller; run i uses seed S + i.
    pub runs: usize,
    /// Held-out plants (an uncertainty file) on which every run's best gains are evaluated.
    pub test: Option<PathBuf>,
    /// The folder of compare.json, compare.csv, compare.txt, the torques and the figures.
    pub out: Option<PathBuf>,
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
    pub test_set: Option<HeldOut>,
    /// The evaluator's backend (`cpu`, `gpu`), precision, device and description.
    pub backend: &'static str,
    /// See `backend`.
    pub precision: &'static str,
    /// See `backend`.
    pub device: String,
    /// See `backend`.
    pub describe: String,
    /// A URDF robot as read (None: the paper's arm).
    pub robot: RobotSummary,
    /// What the robot's reader found odd, for the caller to show (`Setup::warnings`).
    pub warnings: Vec<String>,
}

/// The configuration of one kind: the file (or the paper's defaults) with the kind set, the
/// scenario and PSO flags over it, the kind's box (`[pso]`'s for RISE, `[controller.<kind>]`'s
/// or the default for the others): what `tune --controller KIND` with the same flags builds.
fn kind_config(a: &CompareOptions, file: &Config, kind: Kind) -> Result<Config> {
    let mut c = file.clone();
    c.controller.kind = kind;
    if !kind.is_rise() {
        // [pso] lower/upper are RISE's box; the other kinds have their own.
        let rise = PsoSettings::default();
        c.pso.lower = rise.lower;
        c.pso.upper = rise.upper;
    }
    let mut c = a.scenario.over_paper(c)?;
    // --tune-alpha1 is RISE's fourth gain; the sliding-mode kinds tune their λ anyway.
    let mut pso = a.pso.clone();
    pso.tune_alpha1 &= kind.is_rise();
    let dim = pso.dim_for(kind)?;
    pso.apply(&mut c.pso)?;
    c.pso.validate(dim)?;
    c.ensemble()?;
    Ok(c)
}

/// Whether `a` names a URDF robot (`urdf`, `tip`, or robot.urdf in the config file).
fn names_urdf(a: &CompareOptions) -> bool {
    let in_file = a.scenario.config.as_deref().is_some_and(names_a_urdf);
    a.scenario.urdf.is_some() || a.scenario.tip.is_some() || in_file
}

/// A URDF robot is refused where the paper's arm is expected (the Python binding's dict).
fn refuse_urdf(a: &CompareOptions) -> Result<()> {
    if names_urdf(a) {
        return Err(Error::config(
            "this compare takes the paper's arm; a URDF robot's compare is the command line's, for now",
        ));
    }
    Ok(())
}

/// The checks both arms share, before any work: no `--controller`, no `--lower`/`--upper`,
/// the kinds and the runs. Returns the kinds.
fn common_checks(a: &CompareOptions) -> Result<Vec<Kind>> {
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
    Ok(kinds)
}

/// Runs `compare` on what `a` names: the paper's arm ([`file_config`], [`run`]) or a URDF
/// robot ([`run_urdf`]).
pub fn run_any(a: &CompareOptions, stop: &dyn Fn() -> Result<()>, quiet: bool) -> Result<Compared> {
    if names_urdf(a) {
        return run_urdf(a, None, stop, quiet);
    }
    run(a, file_config(a)?, stop, quiet)
}

/// `compare` of a URDF robot on the CPU reference: every kind tuned with the same seeds on the
/// robot's task (its uncertainty set, if any), each in its own box (per joint with
/// `--per-joint`), compared on the nominal robot and, with `--test`, on held-out plants.
/// `--out` writes the paper arm's files, with N joints' torques.
/// `dict` is the configuration as JSON (the Python binding's dict) instead of the config file.
pub fn run_urdf(
    a: &CompareOptions,
    dict: Option<&str>,
    stop: &dyn Fn() -> Result<()>,
    quiet: bool,
) -> Result<Compared> {
    let kinds = common_checks(a)?;
    let mut setups = Vec::with_capacity(kinds.len());
    for &kind in &kinds {
        let over = |mut c: Config| {
            c.controller.kind = kind;
            if !kind.is_rise() {
                let rise = PsoSettings::default();
                c.pso.lower = rise.lower;
                c.pso.upper = rise.upper;
            }
            a.scenario.over(c)
        };
        let flags = a.scenario.robot_flags();
        let setup = match dict {
            Some(json) => setup_from_json(json, flags, over)?,
            None => load_setup(a.scenario.config.as_deref(), flags, over)?,
        };
        let Setup::Urdf(u) = setup else {
            return Err(Error::config(
                "compare: the configuration names no URDF robot",
            ));
        };
        let mut cfg = u.base.clone();
        let mut pso = a.pso.clone();
        pso.tune_alpha1 &= kind.is_rise();
        super::tune::urdf_pso(&pso, &u, &mut cfg)?;
        setups.push((kind, cfg, u));
    }
    if a.runs.saturating_mul(setups[0].1.pso.particles) > pso::MAX_PARTICLES {
        return Err(Error::config(format!(
            "--runs x particles must be at most {}",
            pso::MAX_PARTICLES
        )));
    }
    let test_set = a.test.as_deref().map(ChainUncertainty::load).transpose()?;
    let test_plants = |u: &UrdfConfig| -> Result<Option<ChainEnsemble>> {
        test_set
            .as_ref()
            .map(|t| ChainEnsemble::new(&u.closed_loop, t))
            .transpose()
    };
    test_plants(&setups[0].2)?;
    if let Some(dir) = &a.out {
        prepare_dir(dir)?;
    }
    let seeds: Vec<u64> = (0..a.runs as u64).map(|i| a.pso.seed + i).collect();
    let iterations: usize = setups.iter().map(|(_, c, _)| c.pso.iterations).sum();
    let bar = progress(quiet, iterations as u64, "compare");
    let step = || {
        bar.inc(1);
        stop()
    };
    let mut kinds_out = Vec::with_capacity(kinds.len());
    let mut trajectories = Vec::with_capacity(kinds.len());
    let mut about = None;
    let robot = RobotSummary::of(&setups[0].2.urdf, &setups[0].2.closed_loop);
    let warnings = setups[0].2.closed_loop.model.warnings.clone();
    for (kind, cfg, u) in setups {
        bar.set_message(format!("compare {kind}"));
        let mut ev = chain_evaluator(&a.backend, u.ensemble()?)?;
        let mut nominal = match u.uncertainty {
            Some(_) => Some(chain_evaluator(
                &a.backend,
                ChainEnsemble::nominal(u.closed_loop.clone()),
            )?),
            None => None,
        };
        let mut test = test_plants(&u)?
            .map(|e| chain_evaluator(&a.backend, e))
            .transpose()?;
        let runs = tune_kind(
            &cfg.pso,
            &seeds,
            KindEvaluators {
                tune: ev.as_mut(),
                nominal: nominal.as_mut().map(|e| e.as_mut() as _),
                test: test.as_mut().map(|e| e.as_mut() as _),
            },
            a.backend.threads,
            &step,
        )?;
        about.get_or_insert_with(|| {
            (
                ev.backend(),
                ev.precision(),
                ev.device(),
                ev.describe(),
                ev.plants(),
            )
        });
        let summary = summarize(&runs)?;
        if a.out.is_some() {
            let best = &runs[summary.best_run].gains;
            let cl = &u.closed_loop;
            let shared = [Gains::from_slice(best)];
            let sets = if cl.controller.per_joint {
                GainSets::PerJoint {
                    rows: best,
                    dim: best.len(),
                    joints: cl.joints(),
                }
            } else {
                GainSets::Shared(&shared)
            };
            trajectories.push(TorqueRun::of_chain(&cl.simulate_recorded_set(sets)?.0));
        }
        let names = u.gain_names(cfg.pso.dim());
        kinds_out.push(KindResult {
            kind,
            settings: cfg,
            runs,
            summary,
            gain_names: names,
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
        test_set: test_set.map(HeldOut::Chain),
        backend,
        precision,
        device,
        describe,
        robot,
        warnings,
    };
    if let Some(dir) = &a.out {
        report::compare::write_outputs(dir, &c.report(), &c.text(), &trajectories)?;
    }
    Ok(c)
}

/// The configuration file `compare` starts from (the paper's defaults without one), the flags
/// not yet applied ([`run`] applies them kind by kind).
pub fn file_config(a: &CompareOptions) -> Result<Config> {
    refuse_urdf(a)?;
    match &a.scenario.config {
        Some(path) => Config::load(path),
        None => Ok(Config::default()),
    }
}

/// Runs `compare` on the configuration `file` (the --config file's, or one from elsewhere: the
/// Python binding's dict), the flags of `a` over it: refuses bad input before any work, tunes every kind (one study of `--runs`
/// seeds each, one batch per iteration), evaluates the runs' best gains and, with `--out`,
/// writes the files. `stop` is asked before every iteration. A progress bar unless `quiet`.
pub fn run(
    a: &CompareOptions,
    file: Config,
    stop: &dyn Fn() -> Result<()>,
    quiet: bool,
) -> Result<Compared> {
    refuse_urdf(a)?;
    let kinds = common_checks(a)?;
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
        let names = gain_names(kind, cfg.pso.dim());
        kinds_out.push(KindResult {
            kind,
            settings: cfg,
            runs,
            summary,
            gain_names: names.iter().map(|n| n.to_string()).collect(),
        });
    }
    bar.finish_and_clear();
    let (backend, precision, device, describe, train_plants) =
        about.ok_or_else(|| Error::config("no controllers to compare"))?;
    let robot = RobotSummary::paper(&kinds_out[0].settings);
    let c = Compared {
        kinds: kinds_out,
        runs: a.runs,
        seed: a.pso.seed,
        train_plants,
        test_set: test_set.map(HeldOut::Paper),
        backend,
        precision,
        device,
        describe,
        robot,
        warnings: Vec::new(),
    };
    if let Some(dir) = &a.out {
        let trajectories = c
            .kinds
            .iter()
            .map(|k| k.best_trajectory().map(|s| TorqueRun::of(&s)))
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
            test_set: self.test_set.as_ref().map(HeldOut::as_test_set),
            robot: &self.robot,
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
