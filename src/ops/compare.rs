//! `compare`: the controllers (RISE, SMC-sat, SMC, PD) tuned by the same PSO with the same
//! seeds on the same arm and task, each in its own box, then compared on tracking and
//! chattering on the nominal arm (and on held-out plants with a test set).

use std::path::PathBuf;

use super::options::{check_runs, BackendOptions, PsoOptions, ScenarioOptions};
use super::setup::{Setup, Which};
use super::{progress, Backends};
use crate::config::Config;
use crate::drive::kinds::{parse_kinds, summarize, tune_kind, KindEvaluators, KindResult};
use crate::error::{Error, Result};
use crate::files::prepare_dir;
use crate::model::controller::Kind;
use crate::model::uncertainty::PlantSet;
use crate::pso::{self, PsoSettings};
use crate::report::compare::{CompareReport, KindReport};
use crate::report::figures::TorqueRun;
use crate::report::robot::RobotSummary;
use crate::report::{self, json_line};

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
    pub test_set: Option<PlantSet>,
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

/// The setup of one kind: the configuration with the kind set, the scenario and PSO flags
/// over it, the kind's box (`[pso]`'s for RISE, `[controller.<kind>]`'s or the default for
/// the others, per joint with `--per-joint`): what `tune --controller KIND` with the same
/// flags builds.
fn kind_setup(a: &CompareOptions, kind: Kind) -> Result<Setup> {
    let mut setup = a.scenario.load_setup_with(|mut c: Config| {
        c.controller.kind = kind;
        if !kind.is_rise() {
            // [pso] lower/upper are RISE's box; the other kinds have their own.
            let rise = PsoSettings::default();
            c.pso.lower = rise.lower;
            c.pso.upper = rise.upper;
        }
        a.scenario.over(c)
    })?;
    // --tune-alpha1 is RISE's fourth gain; the sliding-mode kinds tune their λ anyway.
    let mut pso = a.pso.clone();
    pso.tune_alpha1 &= kind.is_rise();
    setup.apply_pso(&pso)?;
    Ok(setup)
}

/// The checks before any work: no `--controller`, no `--lower`/`--upper`, the kinds and the
/// runs. Returns the kinds.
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

/// Runs `compare` on what `a.scenario` describes (any robot): refuses bad input before any
/// work, tunes every kind with the same seeds (one study of `--runs` seeds each, one batch
/// per iteration, on its uncertainty set if any), evaluates the runs' best gains on the
/// nominal robot and, with `--test`, on held-out plants, and with `--out` writes the files
/// (N joints' torques). `stop` is asked before every iteration. A progress bar unless
/// `quiet`.
pub fn run(a: &CompareOptions, stop: &dyn Fn() -> Result<()>, quiet: bool) -> Result<Compared> {
    let kinds = common_checks(a)?;
    let setups = kinds
        .iter()
        .map(|&k| kind_setup(a, k))
        .collect::<Result<Vec<_>>>()?;
    if a.runs.saturating_mul(setups[0].config().pso.particles) > pso::MAX_PARTICLES {
        return Err(Error::config(format!(
            "--runs x particles must be at most {}",
            pso::MAX_PARTICLES
        )));
    }
    let test_set = a
        .test
        .as_deref()
        .map(|p| setups[0].load_plant_set(p))
        .transpose()?;
    for s in &setups {
        if let Some(t) = &test_set {
            s.plants(Which::Set(t))?;
        }
    }
    if let Some(dir) = &a.out {
        prepare_dir(dir)?;
    }
    let seeds: Vec<u64> = (0..a.runs as u64).map(|i| a.pso.seed + i).collect();
    let backends = Backends::new(&a.backend);
    let iterations: usize = setups.iter().map(|s| s.config().pso.iterations).sum();
    let bar = progress(quiet, iterations as u64, "compare");
    let step = || {
        bar.inc(1);
        stop()
    };
    let mut kinds_out = Vec::with_capacity(kinds.len());
    let mut trajectories = Vec::with_capacity(kinds.len());
    let mut about = None;
    let (robot, warnings) = (setups[0].robot(), setups[0].warnings().to_vec());
    for (&kind, setup) in kinds.iter().zip(setups) {
        bar.set_message(format!("compare {kind}"));
        let mut tune = setup.evaluator(&backends, Which::Fitness)?;
        let mut nominal = match setup.aggregate() {
            Some(_) => Some(setup.evaluator(&backends, Which::Nominal)?),
            None => None,
        };
        let mut test = test_set
            .as_ref()
            .map(|t| setup.evaluator(&backends, Which::Set(t)))
            .transpose()?;
        let cfg = setup.config();
        let (pso, note) = setup.pso_for(tune.as_ref());
        if let Some(w) = &note {
            a.backend.notify.warn(w);
        }
        let runs = tune_kind(
            &pso,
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
        if a.out.is_some() {
            // The best run's gains on the nominal robot, recorded (the f64 CPU reference).
            let best = &runs[summary.best_run].gains;
            trajectories.push(TorqueRun::of(&setup.record(best, None, "--plant")?.samples));
        }
        kinds_out.push(KindResult {
            kind,
            gain_names: setup.gain_names(cfg.pso.dim()),
            settings: setup.settings()?,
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
        robot,
        warnings,
    };
    if let Some(dir) = &a.out {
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
