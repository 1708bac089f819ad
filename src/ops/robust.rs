//! `robust`: the same seeds tuned on the nominal plant and on a training uncertainty set, and
//! every result evaluated on held-out plants ([`crate::drive::nominal_robust::compare`]), for the paper's arm
//! or a URDF robot.

use std::path::PathBuf;

use super::options::{check_runs, BackendOptions, PsoOptions, ScenarioOptions};
use super::setup::Which;
use super::{progress, Backends};
use crate::config::Config;
use crate::config::Settings;
use crate::drive::nominal_robust::{Evaluators, Method};
use crate::error::{Error, Result};
use crate::model::uncertainty::PlantSet;
use crate::report::robot::RobotSummary;
use crate::report::robust::RobustReport;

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

/// What `robust` computed.
pub struct Robusted {
    /// Every setting, the training set included.
    pub settings: Settings<Config>,
    /// The held-out plants.
    pub test_set: PlantSet,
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
            settings: &self.settings,
            test_set: &self.test_set,
            methods: &self.methods,
            gain_names: self.gain_names.clone(),
        }
    }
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
    let mut setup = a.scenario.load_setup()?;
    let Some(aggregate) = setup.aggregate() else {
        return Err(no_training_set());
    };
    setup.apply_pso(&a.pso)?;
    check_runs(a.runs, a.pso.seed)?;
    let test_set = setup.load_plant_set(&a.test)?;
    let backends = Backends::new(&a.backend);
    let mut ev_nominal = setup.evaluator(&backends, Which::Nominal)?;
    let mut ev_train = setup.evaluator(&backends, Which::Fitness)?;
    let mut ev_test = setup.evaluator(&backends, Which::Set(&test_set))?;
    ready()?;
    let (train_plants, test_plants) = (ev_train.plants(), ev_test.plants());
    let train_name = format!("robust-tuned ({aggregate} of {train_plants})");
    let cfg = setup.config().clone();
    // The paper's gains are RISE's on the paper's arm: a reference there alone.
    let reference = setup.paper_gains().map(|g| ("paper's gains", g));
    let evaluators = Evaluators {
        nominal: ev_nominal.as_mut(),
        train: ev_train.as_mut(),
        test: ev_test.as_mut(),
    };
    let bar = progress(quiet, 1, "robust comparison");
    let methods = crate::drive::nominal_robust::compare(
        &cfg.pso,
        &seeds,
        reference,
        evaluators,
        &train_name,
    )?;
    bar.finish_and_clear();
    Ok(Robusted {
        gain_names: setup.gain_names(cfg.pso.dim()),
        backend: ev_test.backend(),
        precision: ev_test.precision(),
        adapter: ev_test.device(),
        seeds,
        train_plants,
        test_plants,
        aggregate: aggregate.to_string(),
        robot: setup.robot(),
        settings: setup.settings()?,
        test_set,
        warnings: setup.warnings().to_vec(),
        methods,
    })
}
