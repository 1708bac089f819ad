//! The one place above `sim/` where it matters which file a robot came from: a [`Setup`]
//! (the paper's closed-form arm, or a chain read from a URDF file) gives every operation what
//! it needs — its plants as [`Plants`] (so an evaluator of any backend), its gain names, its
//! summary, its settings, a swept copy, a recorded run — and is matched here alone.

use std::path::Path;

use super::backends::Backends;
use super::options::{needs_uncertainty, PsoOptions};
use crate::config::sections::chain_settings;
use crate::config::Config;
use crate::config::Settings;
use crate::error::{Error, Result};
use crate::eval::{Ensemble, Evaluator, Plants};
use crate::export::LawSettings;
use crate::model::controller::{AntiWindup, GainValues, Gains, Kind};
use crate::model::cost::Metrics;
use crate::model::uncertainty::{Aggregate, ChainUncertainty, PlantSet, Uncertainty};
use crate::report::robot::RobotSummary;
use crate::report::{self, num};
use crate::sim::chain::{ChainEnsemble, ChainLoop, ChainSample};
use crate::sim::group::GainSets;
use crate::sim::{simulate_recorded, with_measured};

pub use crate::config::chain::{ChainConfig, Setup};

/// Which plants of a setup an evaluator is built on.
#[derive(Clone, Copy, Debug)]
pub enum Which<'a> {
    /// Those the fitness is taken over: the nominal plant, or the setup's uncertainty set.
    Fitness,
    /// The nominal plant alone.
    Nominal,
    /// Another uncertainty set around the nominal plant (held-out plants).
    Set(&'a PlantSet),
}

/// A recorded closed loop: one sample per step, and its metrics.
pub struct Recorded {
    /// The joints.
    pub joints: usize,
    /// t_i = i·dt, i = 0..N.
    pub samples: Vec<ChainSample>,
    /// The run's metrics.
    pub metrics: Metrics,
}

impl Setup {
    /// What the robot's reader accepted but found odd, one line each, for the front end to
    /// show ([`crate::model::chain::ChainModel::warnings`]); none for the paper's arm.
    pub fn warnings(&self) -> &[String] {
        match self {
            Setup::Paper(_) => &[],
            Setup::Chain(u) => &u.closed_loop.model.warnings,
        }
    }

    /// The sections every robot reads alike, with the flags applied: `[pso]`, the
    /// controller's kind and box, the scenario's scalars, `[cost]` (the paper's arm: its
    /// whole configuration).
    pub fn config(&self) -> &Config {
        match self {
            Setup::Paper(c) => c,
            Setup::Chain(u) => &u.base,
        }
    }

    /// The controller whose gains are tuned.
    pub fn kind(&self) -> Kind {
        self.config().controller.kind
    }

    /// Whether each joint has gains of its own (`--per-joint`; a chain only).
    pub fn per_joint(&self) -> bool {
        match self {
            Setup::Paper(_) => false,
            Setup::Chain(u) => u.closed_loop.controller.per_joint,
        }
    }

    /// The robot's joint count.
    pub fn joints(&self) -> usize {
        match self {
            Setup::Paper(_) => 3,
            Setup::Chain(u) => u.closed_loop.joints(),
        }
    }

    /// How the training set's costs become one fitness; None without one.
    pub fn aggregate(&self) -> Option<Aggregate> {
        match self {
            Setup::Paper(c) => c.uncertainty.as_ref().map(|u| u.aggregate),
            Setup::Chain(u) => u.uncertainty.as_ref().map(|x| x.aggregate),
        }
    }

    /// An uncertainty file of this robot (held-out plants), checked against it; errors name
    /// the file.
    pub fn load_plant_set(&self, path: &Path) -> Result<PlantSet> {
        let set = match self {
            Setup::Paper(_) => PlantSet::ClosedForm(Uncertainty::load(path)?),
            Setup::Chain(_) => PlantSet::Chain(ChainUncertainty::load(path)?),
        };
        self.plants(Which::Set(&set)).map_err(|e| match e {
            Error::Config(m) if !m.contains(&path.display().to_string()) => {
                Error::config(format!("{}: {m}", path.display()))
            }
            e => e,
        })?;
        Ok(set)
    }

    /// The plants `which` names, for any backend.
    pub fn plants(&self, which: Which) -> Result<Box<dyn Plants>> {
        Ok(match (self, which) {
            (Setup::Paper(c), Which::Fitness) => Box::new(c.ensemble()?),
            (Setup::Paper(c), Which::Nominal) => Box::new(Ensemble::nominal(c.closed_loop()?)),
            (Setup::Paper(c), Which::Set(PlantSet::ClosedForm(set))) => Box::new(
                Config {
                    uncertainty: Some(set.clone()),
                    ..(**c).clone()
                }
                .ensemble()?,
            ),
            (Setup::Chain(u), Which::Fitness) => Box::new(u.ensemble()?),
            (Setup::Chain(u), Which::Nominal) => {
                Box::new(ChainEnsemble::nominal(u.closed_loop.clone()))
            }
            (Setup::Chain(u), Which::Set(PlantSet::Chain(set))) => {
                Box::new(ChainEnsemble::new(&u.closed_loop, set)?)
            }
            (_, Which::Set(_)) => {
                return Err(Error::config(
                    "the uncertainty set is of another robot than the configuration's",
                ))
            }
        })
    }

    /// The evaluator of `which`'s plants that `backends` build.
    pub fn evaluator(&self, backends: &Backends, which: Which) -> Result<Box<dyn Evaluator>> {
        backends.make(self.plants(which)?.as_ref())
    }

    /// The PSO's overrides over `[pso]`, checked: the box of a gain set the joints share, or
    /// with per-joint gains one bound per gain (repeated for each joint) or one per gain and
    /// joint ([`ChainConfig::joint_box`]).
    pub fn apply_pso(&mut self, a: &PsoOptions) -> Result<()> {
        match self {
            Setup::Paper(c) => a.apply_checked(c),
            Setup::Chain(u) => {
                let dim = a.dim_for(u.base.controller.kind)?;
                a.apply(&mut u.base.pso)?;
                if u.closed_loop.controller.per_joint {
                    let mut pso = u.base.pso.clone();
                    u.joint_box(&mut pso)?;
                    u.base.pso = pso;
                    Ok(())
                } else {
                    crate::drive::swarm::check_gain_dim(&u.base.pso)?;
                    u.base.pso.validate(dim)
                }
            }
        }
    }

    /// The PSO settings an evaluator `ev` tunes with, and a note when they differ from the
    /// configuration's: f32 on a robot with Coulomb friction (f sgn(q̇), a URDF's `<dynamics
    /// friction>` or an MJCF's `frictionloss`) misses the f32 accuracy criterion, because the
    /// sign flips on rounding near rest, so every would-be best is checked on the f64 reference
    /// first (`verify_best`), as `--verify-best` does.
    pub fn pso_for(&self, ev: &dyn Evaluator) -> (crate::pso::PsoSettings, Option<String>) {
        let mut pso = self.config().pso.clone();
        let Setup::Chain(u) = self else {
            return (pso, None);
        };
        let dry: Vec<&str> = u
            .closed_loop
            .model
            .bodies
            .iter()
            .filter(|b| b.friction != 0.0)
            .map(|b| b.joint.as_str())
            .collect();
        if ev.precision() != "f32" || dry.is_empty() {
            return (pso, None);
        }
        let note = (!pso.verify_best).then(|| {
            format!(
                "f32 on a robot with Coulomb friction (joints {}): its sign flips on rounding near rest, so f32 costs miss the f64 ones by more than the f32 criterion; every would-be best is checked in f64 (verify_best on)",
                dry.join(", ")
            )
        });
        pso.verify_best = true;
        (pso, note)
    }

    /// With RISE on a chain, whether the box's largest ks is too stiff for RK4 at dt
    /// ([`ChainLoop::stiffness_warning`]); the paper's arm is not.
    pub fn stiffness_warning(&self) -> Option<String> {
        let Setup::Chain(u) = self else { return None };
        if !u.base.controller.kind.is_rise() {
            return None;
        }
        let cl = &u.closed_loop;
        let n = if cl.controller.per_joint {
            cl.joints()
        } else {
            1
        };
        let upper = &u.base.pso.upper;
        let ks = upper[..n.min(upper.len())]
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        cl.stiffness_warning(Some(ks))
    }

    /// The names of a gain set of `dim` values, in order: the controller's (RISE's alpha1 as
    /// a fourth), or with per-joint gains each of them per joint, `ks_1..ks_N, ...`.
    pub fn gain_names(&self, dim: usize) -> Vec<String> {
        match self {
            Setup::Paper(c) => {
                let kind = c.controller.kind;
                let mut names: Vec<String> =
                    kind.gain_names().iter().map(|n| n.to_string()).collect();
                if kind.is_rise() && dim == 4 {
                    names.push("alpha1".to_string());
                }
                names
            }
            Setup::Chain(u) => u.gain_names(dim),
        }
    }

    /// Per-joint gains' names in the reports (None where a gain set's values are the
    /// controller's own names).
    pub fn per_joint_names(&self, dim: usize) -> Option<Vec<String>> {
        self.per_joint().then(|| self.gain_names(dim))
    }

    /// The gain-set lengths this robot's evaluators take with per-joint gains (k·N, and 4·N
    /// for RISE with α1); None where the joints share them.
    pub fn per_joint_dims(&self) -> Option<Vec<usize>> {
        if !self.per_joint() {
            return None;
        }
        let (kind, n) = (self.kind(), self.joints());
        let mut dims = vec![kind.dim() * n];
        if kind.is_rise() {
            dims.push(4 * n);
        }
        Some(dims)
    }

    /// Checks that gain sets of `dim` values are this robot's: 2 to 4 shared by the joints,
    /// or with per-joint gains k·N.
    pub fn check_dim(&self, dim: usize) -> Result<()> {
        match self {
            Setup::Paper(_) => crate::model::controller::check_shared_dim(dim),
            Setup::Chain(u) => crate::eval::chain::check_dim(&u.closed_loop, dim),
        }
    }

    /// alpha1 of a tuned gain set (its fourth value, or the configuration's) and how the
    /// text report names it.
    pub fn alpha1_of(&self, best: &[f64]) -> (f64, String) {
        let cfg = self.config();
        let a1 = cfg.controller.alpha1;
        if self.per_joint() {
            let tuned = best.len() > self.kind().dim() * self.joints();
            let label = if tuned {
                "tuned per joint".to_string()
            } else {
                num(a1)
            };
            return (a1, label);
        }
        let g = Gains::from_slice(best);
        (g.alpha1_or(a1), report::alpha1_label(cfg))
    }

    /// The paper's gains (Table 3's RISE gains with the configuration's alpha1) where they
    /// mean something: RISE on the paper's arm; None otherwise.
    pub fn paper_gains(&self) -> Option<Gains> {
        match self {
            Setup::Paper(c) if c.controller.kind.is_rise() => Some(Gains {
                alpha1: Some(c.controller.alpha1),
                ..Gains::PAPER
            }),
            _ => None,
        }
    }

    /// The robot as the reports describe it.
    pub fn robot(&self) -> RobotSummary {
        match self {
            Setup::Paper(c) => RobotSummary::paper(c),
            Setup::Chain(u) => RobotSummary::of(u),
        }
    }

    /// `settings` in the reports.
    pub fn settings(&self) -> Result<Settings<Config>> {
        Ok(Settings {
            config: self.config().clone(),
            uncertainty: match self {
                Setup::Paper(_) => None,
                Setup::Chain(u) => u.uncertainty.clone(),
            },
            chain: match self {
                Setup::Paper(_) => None,
                Setup::Chain(u) => Some(chain_settings(
                    &u.base,
                    &u.sections,
                    u.closed_loop.task.integrator.name(),
                )?),
            },
        })
    }

    /// What a study's fingerprint holds beyond the settings: a chain's closed loop as read
    /// (every number printed so that it reads back exactly) and its uncertainty set; None for
    /// the paper's arm, whose configuration says all.
    pub fn fingerprint_extra(&self) -> Option<String> {
        let Setup::Chain(u) = self else { return None };
        // The default hold and integrator are left out, so that a study begun before
        // `controller.hold` and `scenario.integrator` existed
        // resumes with the same fingerprint.
        let mut read = format!("{:?}", u.closed_loop)
            .replace(", hold: Torque", "")
            .replace(", integrator: Rk4", "");
        if let Some(x) = &u.uncertainty {
            read.push_str(&format!("{x:?}"));
        }
        Some(read)
    }

    /// A copy with `cfg` (this setup's sections with swept settings: `--sweep KEY=V`) taken
    /// into the robot's closed loop and checked; `key` (with its value `value`) names it in
    /// errors. A swept torque_limit is one limit on every joint.
    pub fn with_config(&self, cfg: Config, key: &str, value: &str) -> Result<Setup> {
        let point = match self {
            Setup::Paper(_) => {
                crate::drive::swarm::check_gain_dim(&cfg.pso)?;
                cfg.pso.validate(cfg.pso.dim())?;
                cfg.ensemble()?;
                Setup::Paper(Box::new(cfg))
            }
            Setup::Chain(u) => {
                let mut cl = u.closed_loop.clone();
                cl.controller.alpha1 = cfg.controller.alpha1;
                cl.controller.sample_period = cfg.controller.sample_period;
                cl.task.horizon = cfg.scenario.horizon;
                cl.task.dt = cfg.scenario.dt;
                cl.task.start = cfg.scenario.start;
                if key == "torque_limit" {
                    let l = cfg.controller.torque_limit.map_or(f64::INFINITY, |l| l[0]);
                    cl.controller.torque_limit = Some(vec![l; cl.joints()]);
                }
                let cl = ChainLoop::new(cl.model, cl.task, cl.controller, cfg.cost).map_err(
                    |e| match e {
                        Error::Config(m) => Error::config(format!("--sweep {key}={value}: {m}")),
                        e => e,
                    },
                )?;
                let mut point = (**u).clone();
                point.closed_loop = cl;
                point.ensemble()?;
                cfg.pso.validate(cfg.pso.dim())?;
                point.base = cfg;
                Setup::Chain(Box::new(point))
            }
        };
        Ok(point)
    }

    /// The same setup over `steps` steps of its dt (`bench --steps`); the paper's arm from
    /// the trajectory's start with `trajectory_start`, with alpha1 = 1 with `alpha1_one` (what
    /// `bench` takes without a configuration file: a scenario in which no gain set of RISE's
    /// box diverges).
    pub fn for_bench(&self, steps: u64, trajectory_start: bool, alpha1_one: bool) -> Result<Setup> {
        Ok(match self {
            Setup::Paper(c) => {
                let mut c = (**c).clone();
                if trajectory_start {
                    c.scenario.start = crate::model::scenario::Start::Trajectory;
                }
                if alpha1_one {
                    c.controller.alpha1 = 1.0;
                }
                c.scenario.horizon = steps as f64 * c.scenario.dt;
                Setup::Paper(Box::new(c))
            }
            Setup::Chain(u) => {
                let mut u = (**u).clone();
                let mut cl = u.closed_loop;
                cl.task.horizon = steps as f64 * cl.task.dt;
                u.base.scenario.horizon = cl.task.horizon;
                u.closed_loop = ChainLoop::new(cl.model, cl.task, cl.controller, cl.cost)?;
                Setup::Chain(Box::new(u))
            }
        })
    }

    /// The paper arm's configuration, for what only it has (the real arm's variants of
    /// `bench --real-arm`, the paper's tables); any other robot is refused with `refusal`.
    pub fn closed_form(&self, refusal: &str) -> Result<&Config> {
        match self {
            Setup::Paper(c) => Ok(c),
            Setup::Chain(_) => Err(Error::config(refusal)),
        }
    }

    /// A chain's configuration, for what only a chain read from a file has (`robot`); `what`
    /// names the command in the refusal.
    pub fn chain(&self, what: &str) -> Result<&ChainConfig> {
        match self {
            Setup::Chain(u) => Ok(u),
            Setup::Paper(_) => Err(Error::config(format!(
                "{what} needs a URDF or MJCF robot (--urdf FILE, --mjcf FILE, or robot.urdf or robot.mjcf in the config)"
            ))),
        }
    }

    /// The gains the robot's actuators ship, as the position servo they are (`evaluate
    /// --shipped`): this setup with `controller.kind = "position"` and per-joint gains, and
    /// kp_1..kp_N, kv_1..kv_N. Refused in one line for a robot without actuators (the paper's
    /// arm, a URDF), a joint without one or with one that is not a servo, and another
    /// controller asked for (the default, RISE, is replaced).
    pub fn shipped(&self) -> Result<(Setup, Vec<f64>)> {
        let u = self.chain("--shipped")?;
        let Some(m) = &u.mjcf else {
            return Err(Error::config(
                "--shipped needs an MJCF robot: a URDF has no actuators and so ships no gains",
            ));
        };
        let kind = u.base.controller.kind;
        if !matches!(kind, Kind::Rise | Kind::Position) {
            return Err(Error::config(format!(
                "--shipped evaluates the position servo the actuators ship, not controller.kind = \"{kind}\""
            )));
        }
        let mut kp = Vec::new();
        let mut kv = Vec::new();
        for (b, a) in u.closed_loop.model.bodies.iter().zip(&m.actuators) {
            let Some(a) = a else {
                return Err(Error::config(format!(
                    "--shipped: joint '{}' has no actuator, so ships no gains",
                    b.joint
                )));
            };
            let (p, v) = a
                .shipped_position()
                .map_err(|e| Error::config(format!("--shipped: {e}")))?;
            kp.push(p);
            kv.push(v);
        }
        let mut c = u.clone();
        c.base.controller.kind = Kind::Position;
        c.closed_loop.controller.kind = Kind::Position;
        c.closed_loop.controller.per_joint = true;
        kp.extend(kv);
        Ok((Setup::Chain(Box::new(c)), kp))
    }

    /// One gain set (`--gains`: the controller's values, or with per-joint gains each of
    /// them per joint), recorded step by step on the nominal plant or on plant `plant` of the
    /// uncertainty set (the f64 CPU reference).
    /// `flag` names the plant's setting in errors (`--plant`, or Python's `plant`).
    pub fn record(&self, x: &[f64], plant: Option<usize>, flag: &str) -> Result<Recorded> {
        let joints = self.joints();
        let shared = match self.per_joint() {
            true => Gains::default(),
            false => GainValues(x.to_vec()).of(self.kind())?,
        };
        if plant.is_some() && self.aggregate().is_none() {
            return Err(needs_uncertainty(flag));
        }
        match self {
            Setup::Paper(c) => {
                let cl = match plant {
                    None => c.closed_loop()?,
                    Some(k) => plant_of(c.ensemble()?.loops, k, flag)?,
                };
                let (samples, metrics) = simulate_recorded(&cl, &shared);
                let mut samples: Vec<ChainSample> = samples
                    .into_iter()
                    .map(|s| ChainSample {
                        t: s.t,
                        q: s.q.to_vec(),
                        qdot: s.qdot.to_vec(),
                        qd: s.qd.to_vec(),
                        qd_dot: s.qd_dot.to_vec(),
                        e1: s.e1.to_vec(),
                        tau: s.tau.to_vec(),
                        ..ChainSample::default()
                    })
                    .collect();
                if let (Some(z), Some(k)) = (&cl.noise, cl.sample_steps()) {
                    with_measured(&mut samples, z.as_flattened(), k as usize, 3);
                }
                Ok(Recorded {
                    joints,
                    samples,
                    metrics,
                })
            }
            Setup::Chain(u) => {
                let cl = match plant {
                    None => u.closed_loop.clone(),
                    Some(k) => plant_of(u.ensemble()?.loops, k, flag)?,
                };
                let shared = [shared];
                let sets = if cl.controller.per_joint {
                    self.check_dim(x.len())?;
                    GainSets::PerJoint {
                        rows: x,
                        dim: x.len(),
                        joints,
                    }
                } else {
                    GainSets::Shared(&shared)
                };
                let (mut samples, metrics) = cl.simulate_recorded_set(sets)?;
                if let (Some(z), Some(k)) = (cl.device_noise(), cl.sample_steps_of()) {
                    with_measured(&mut samples, &z, k as usize, joints);
                }
                Ok(Recorded {
                    joints,
                    samples,
                    metrics,
                })
            }
        }
    }
}

impl Setup {
    /// The controller's settings beside its gains, as the closed loop runs them (what an
    /// export writes).
    pub fn law_settings(&self) -> LawSettings {
        let (cfg, c) = (self.config(), &self.config().controller);
        match self {
            Setup::Paper(_) => LawSettings {
                limit: c.torque_limit.map(|l| l.to_vec()),
                anti_windup: c.anti_windup == AntiWindup::Conditional,
                sample_period: c.sample_period,
                hold: c.hold,
                dt: cfg.scenario.dt,
                integrator: cfg.scenario.integrator,
            },
            Setup::Chain(u) => {
                let (c, t) = (&u.closed_loop.controller, &u.closed_loop.task);
                LawSettings {
                    limit: c.torque_limit.clone(),
                    anti_windup: c.anti_windup,
                    sample_period: c.sample_period,
                    hold: c.hold,
                    dt: t.dt,
                    integrator: t.integrator,
                }
            }
        }
    }
}

/// Plant `k` of an uncertainty set's `loops`, or the one-line refusal naming `flag`.
fn plant_of<L>(mut loops: Vec<L>, k: usize, flag: &str) -> Result<L> {
    if k >= loops.len() {
        return Err(Error::config(format!(
            "{flag} {k}: the uncertainty set has plants 0..{}",
            loops.len() - 1
        )));
    }
    Ok(loops.swap_remove(k))
}
