//! `robust`: the same seeds tuned on the nominal plant and on a training uncertainty set, and
//! every result evaluated on held-out plants ([`crate::drive::nominal_robust::compare`]), for the paper's arm
//! or a URDF robot.

use std::path::PathBuf;

use super::options::{check_runs, BackendOptions, PsoOptions, ScenarioOptions};
use super::tune::urdf_pso;
use super::{chain_evaluator, progress, Backends};
use crate::config::urdf::Setup;
use crate::config::Config;
use crate::drive::nominal_robust::{Evaluators, Method};
use crate::error::{Error, Result};
use crate::eval::Ensemble;
use crate::model::controller::{Gains, Kind};
use crate::model::uncertainty::{ChainUncertainty, Uncertainty};
use crate::report::robot::RobotSummary;
use crate::report::robust::{RobustReport, TestSet};
use crate::sim::chain::ChainEnsemble;

/// What `robust` is asked.
#[derive(Clone, Debug)]
pub struct RobustOptions {
    /// The scenario and the training set (`uncertainty`).
    pub scenario: ScenarioOptions,
    /// The backend.
    pub backend: BackendOptions,
    /// The PSO and the first seed.
    pub pso: PsoOptions,
    /// Held-out plants (an uncertainty file) on which every result is evaluated.
    pub test: PathBuf,
    /// Seeds S..S+R-1, each tuned both ways.
    pub runs: usize,
}

/// The held-out set of either model, owned.
#[derive(Clone, Debug)]
pub enum HeldOut {
    /// The paper arm's.
    Paper(Uncertainty),
    /// A URDF robot's (lists of one value per joint).
    Chain(ChainUncertainty),
}

impl HeldOut {
    /// As the reports hold it.
    pub fn as_test_set(&self) -> TestSet<'_> {
        match self {
            HeldOut::Paper(u) => TestSet::Paper(u),
            HeldOut::Chain(u) => TestSet::Chain(u),
        }
    }
}

/// What `robust` computed.
pub struct Robusted {
    /// Every setting, the training set included (a URDF robot's sections read as for the
    /// paper's arm).
    pub settings: Config,
    /// A URDF robot's training set (the paper's arm's is in `settings`).
    pub urdf_uncertainty: Option<crate::model::uncertainty::ChainUncertainty>,
    /// The held-out plants.
    pub test_set: HeldOut,
    /// A URDF robot as read (None: the paper's arm).
    pub robot: RobotSummary,
    /// What the robot's reader found odd, for the caller to show (`Setup::warnings`).
    pub warnings: Vec<String>,
    /// The names of a gain set's values, in order.
    pub gain_names: Vec<String>,
    /// See [`RobustReport`].
    pub backend: &'static str,
    /// See [`RobustReport`].
    pub precision: &'static str,
    /// See [`RobustReport`].
    pub adapter: String,
    /// See [`RobustReport`].
    pub seeds: Vec<u64>,
    /// See [`RobustReport`].
    pub train_plants: usize,
    /// See [`RobustReport`].
    pub test_plants: usize,
    /// See [`RobustReport`].
    pub aggregate: String,
    /// Nominal-tuned, robust-tuned and (the paper's arm, RISE) the paper's gains.
    pub methods: Vec<Method>,
}

impl Robusted {
    /// The report to print or write.
    pub fn report(&self) -> RobustReport<'_> {
        RobustReport {
            version: env!("CARGO_PKG_VERSION"),
            robot: &self.robot,
            backend: self.backend,
            precision: self.precision,
            adapter: self.adapter.clone(),
            seeds: self.seeds.clone(),
            train_plants: self.train_plants,
            test_plants: self.test_plants,
            aggregate: self.aggregate.clone(),
            settings: crate::report::Settings {
                config: &self.settings,
                uncertainty: self.urdf_uncertainty.clone(),
            },
            test_set: self.test_set.as_test_set(),
            methods: &self.methods,
            gain_names: self.gain_names.clone(),
        }
    }
}

/// The names of the paper arm's gain set of `dim` values of `kind`.
fn paper_gain_names(kind: Kind, dim: usize) -> Vec<String> {
    let mut names: Vec<String> = kind.gain_names().iter().map(|n| n.to_string()).collect();
    if kind.is_rise() && dim == 4 {
        names.push("alpha1".to_string());
    }
    names
}

/// Refuses a setup without a training set.
fn no_training_set() -> Error {
    Error::config("robust needs a training set: --uncertainty FILE or [uncertainty] in the config")
}

/// Tunes `runs` seeds both ways and evaluates them on the `test` plants. `ready` runs once
/// every input is checked, before the long work (`robust --out` prepares its folder there).
pub fn run(
    a: &RobustOptions,
    quiet: bool,
    ready: &mut dyn FnMut() -> Result<()>,
) -> Result<Robusted> {
    let seeds: Vec<u64> = (0..a.runs as u64).map(|i| a.pso.seed + i).collect();
    let run_all = |cfg: &Config,
                   train_name: &str,
                   reference: Option<(&str, Gains)>,
                   ev: Evaluators|
     -> Result<Vec<Method>> {
        let bar = progress(quiet, 1, "robust comparison");
        let methods =
            crate::drive::nominal_robust::compare(&cfg.pso, &seeds, reference, ev, train_name)?;
        bar.finish_and_clear();
        Ok(methods)
    };
    match a.scenario.load_setup()? {
        Setup::Paper(cfg) => {
            let mut cfg = *cfg;
            if cfg.uncertainty.is_none() {
                return Err(no_training_set());
            }
            a.pso.apply_checked(&mut cfg)?;
            check_runs(a.runs, a.pso.seed)?;
            let test_set = Uncertainty::load(&a.test)?;
            let train = cfg.ensemble()?;
            let test = Config {
                uncertainty: Some(test_set.clone()),
                ..cfg.clone()
            }
            .ensemble()?;
            let nominal = Ensemble::nominal(cfg.closed_loop()?);
            ready()?;
            let (train_plants, test_plants) = (train.plants(), test.plants());
            let aggregate = train.aggregate.to_string();
            let backends = Backends::new(&a.backend);
            let mut ev_nominal = backends.make(nominal)?;
            let mut ev_train = backends.make(train)?;
            let mut ev_test = backends.make(test)?;
            let train_name = format!("robust-tuned ({aggregate} of {train_plants})");
            // The paper's gains are RISE's: a reference for RISE alone.
            let paper = Gains {
                alpha1: Some(cfg.controller.alpha1),
                ..Gains::PAPER
            };
            let reference = cfg
                .controller
                .kind
                .is_rise()
                .then_some(("paper's gains", paper));
            let evaluators = Evaluators {
                nominal: ev_nominal.as_mut(),
                train: ev_train.as_mut(),
                test: ev_test.as_mut(),
            };
            let methods = run_all(&cfg, &train_name, reference, evaluators)?;
            Ok(Robusted {
                gain_names: paper_gain_names(cfg.controller.kind, cfg.pso.dim()),
                backend: ev_test.backend(),
                precision: ev_test.precision(),
                adapter: ev_test.device(),
                seeds,
                train_plants,
                test_plants,
                aggregate,
                robot: RobotSummary::paper(&cfg),
                settings: cfg,
                urdf_uncertainty: None,
                test_set: HeldOut::Paper(test_set),
                warnings: Vec::new(),
                methods,
            })
        }
        Setup::Urdf(u) => {
            if u.uncertainty.is_none() {
                return Err(no_training_set());
            }
            let mut cfg = u.base.clone();
            urdf_pso(&a.pso, &u, &mut cfg)?;
            check_runs(a.runs, a.pso.seed)?;
            let test_set = ChainUncertainty::load(&a.test)?;
            let train = u.ensemble()?;
            let test = ChainEnsemble::new(&u.closed_loop, &test_set).map_err(|e| match e {
                Error::Config(m) => Error::config(format!("{}: {m}", a.test.display())),
                e => e,
            })?;
            let nominal = ChainEnsemble::nominal(u.closed_loop.clone());
            let (train_plants, test_plants) = (train.plants(), test.plants());
            let aggregate = train.aggregate.to_string();
            let mut ev_nominal = chain_evaluator(&a.backend, nominal)?;
            let mut ev_train = chain_evaluator(&a.backend, train)?;
            let mut ev_test = chain_evaluator(&a.backend, test)?;
            ready()?;
            let train_name = format!("robust-tuned ({aggregate} of {train_plants})");
            let evaluators = Evaluators {
                nominal: ev_nominal.as_mut(),
                train: ev_train.as_mut(),
                test: ev_test.as_mut(),
            };
            let methods = run_all(&cfg, &train_name, None, evaluators)?;
            Ok(Robusted {
                gain_names: u.gain_names(cfg.pso.dim()),
                backend: ev_test.backend(),
                precision: ev_test.precision(),
                adapter: ev_test.device(),
                seeds,
                train_plants,
                test_plants,
                aggregate,
                settings: cfg,
                urdf_uncertainty: u.uncertainty.clone(),
                test_set: HeldOut::Chain(test_set),
                robot: RobotSummary::of(&u.urdf, &u.closed_loop),
                warnings: u.closed_loop.model.warnings.clone(),
                methods,
            })
        }
    }
}
