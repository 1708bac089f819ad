//! A configuration whose `[robot]` names a URDF or MJCF file (or a command line with `--urdf`
//! or `--mjcf`): the chain read from it, and the sections that mean the same as for the paper's
//! arm.
//!
//! `[robot]` takes `urdf` or `mjcf` (relative to the config file's folder), `tip`, `gravity`
//! (9.81 for a URDF; an MJCF's `<option gravity>`), `friction` (true: the URDF's `<dynamics
//! damping friction>`, the MJCF's joint damping and frictionloss), `armature` (a number or one
//! per joint; a URDF's 0, an MJCF's joint armature) and `payload` (\[kg\] at the tip's origin;
//! 0). For an MJCF robot `[scenario] dt` defaults to its `<option timestep>`. Lists of the other
//! sections are N long: `[scenario.desired]` amplitude, frequency, phase and offset (absent:
//! [`JointSinusoids::default_for`]), `[scenario.disturbance]` amplitude, frequency and phase
//! (absent: none), `[controller] torque_limit` = `"file"` or `"urdf"` (the default: each joint's
//! limit in the file, a URDF's `<limit effort>` or an MJCF's force ranges, none where it is
//! absent or 0), `[]` (none) or N numbers. Everything else (`[scenario]` horizon, dt, start,
//! divergence_bound; `[controller]` kind, alpha1, anti_windup, sample_period and the boxes;
//! `[pso]`; `[cost]`) is read as for the paper's arm. `[scenario.initial_offset]` and `[scenario.noise]`
//! take lists of N (`JointOffsets`, `JointNoise`), `[uncertainty]` lists of N per plant
//! ([`ChainUncertainty`]).

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::needs_uncertainty;
use super::robot_file::{read_mjcf, robot_file};
pub use super::robot_file::{MjcfExtras, RobotFile};
use super::sections::ChainSections;
use super::Config;
use crate::error::{Error, Result};
use crate::model::chain_task::{
    ChainDesired, ChainTask, JointNoise, JointOffsets, JointSamples, JointSinusoids,
};
use crate::model::controller::AntiWindup;
use crate::model::uncertainty::{Aggregate, ChainUncertainty, Uncertainty};
use crate::model::urdf::{self, UrdfOptions};
use crate::pso::PsoSettings;
use crate::sim::chain::{ChainController, ChainEnsemble, ChainLoop};

/// What a configuration describes: the paper's arm, or a chain robot from its URDF or MJCF
/// file.
#[derive(Debug)]
pub enum Setup {
    /// The paper's planar arm (or a perturbed one).
    Paper(Box<Config>),
    /// A robot from its URDF or MJCF file.
    Chain(Box<ChainConfig>),
}

/// Where a configuration comes from.
#[derive(Clone, Copy, Debug, Default)]
pub enum Source<'a> {
    /// None: the paper's defaults.
    #[default]
    Defaults,
    /// A TOML file (relative paths in it are taken from its folder).
    File(&'a Path),
    /// Its sections as a table (the Python binding's dict; relative paths are taken from the
    /// current directory).
    Table(&'a toml::Table),
}

/// A chain robot's configuration.
#[derive(Clone, Debug)]
pub struct ChainConfig {
    /// The file read.
    pub robot: RobotFile,
    /// An MJCF's actuators, timestep and integrator (None for a URDF).
    pub mjcf: Option<MjcfExtras>,
    /// The closed loop: chain, task, controller, cost.
    pub closed_loop: ChainLoop,
    /// The uncertainty set (lists of one value per joint), if any.
    pub uncertainty: Option<ChainUncertainty>,
    /// The sections read as for the paper's arm, with the flags applied (`pso`, the
    /// controller's kind and boxes, the scenario's scalars, the cost).
    pub base: Config,
    /// The chain's own keys as the configuration gave them (for `settings`).
    pub sections: ChainSections,
}

impl ChainConfig {
    /// The plants a gain set is evaluated on: the nominal closed loop, or the uncertainty
    /// set's M.
    pub fn ensemble(&self) -> Result<ChainEnsemble> {
        match &self.uncertainty {
            None => Ok(ChainEnsemble::nominal(self.closed_loop.clone())),
            Some(u) => ChainEnsemble::new(&self.closed_loop, u),
        }
    }

    /// The names of a gain set of `dim` values, in order: the controller's (shared by the
    /// joints; RISE's alpha1 as a fourth), or with per-joint gains each of them per joint,
    /// `ks_1..ks_N, beta1_1..beta1_N, ...`.
    pub fn gain_names(&self, dim: usize) -> Vec<String> {
        let kind = self.closed_loop.controller.kind;
        let mut names: Vec<String> = kind.gain_names().iter().map(|n| n.to_string()).collect();
        let n = self.closed_loop.joints();
        let per_gain = if self.closed_loop.controller.per_joint {
            dim / n
        } else {
            dim
        };
        if per_gain > names.len() {
            names.push("alpha1".to_string());
        }
        names.truncate(per_gain);
        if !self.closed_loop.controller.per_joint {
            return names;
        }
        names
            .iter()
            .flat_map(|g| (1..=n).map(move |j| format!("{g}_{j}")))
            .collect()
    }

    /// With per-joint gains, the PSO's box for every joint: one bound per gain (the
    /// controller's box, or `--lower`/`--upper` of as many values) repeated for each joint, or
    /// k·N bounds as given; the box is then checked. Shared gains leave it as it is.
    pub fn joint_box(&self, pso: &mut PsoSettings) -> Result<()> {
        if !self.closed_loop.controller.per_joint {
            return Ok(());
        }
        let n = self.closed_loop.joints();
        let kind = self.closed_loop.controller.kind;
        let one_per_gain = |len: usize| len == kind.dim() || (kind.is_rise() && len == 4);
        for b in [&mut pso.lower, &mut pso.upper] {
            if one_per_gain(b.len()) {
                *b = b.iter().flat_map(|&v| std::iter::repeat_n(v, n)).collect();
            }
        }
        pso.validate(pso.dim())
    }
}

/// `[robot]` of a chain robot.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RobotSection {
    pub(super) urdf: Option<PathBuf>,
    pub(super) mjcf: Option<PathBuf>,
    tip: Option<String>,
    gravity: Option<f64>,
    #[serde(default = "yes")]
    friction: bool,
    #[serde(default)]
    armature: Numbers,
    #[serde(default)]
    payload: f64,
}

fn yes() -> bool {
    true
}

/// A number or a list of numbers.
#[derive(Deserialize, Default)]
#[serde(untagged)]
enum Numbers {
    #[default]
    Absent,
    One(f64),
    Many(Vec<f64>),
}

/// `[scenario.desired]` or `[scenario.disturbance]` of a URDF robot: lists of N, each optional.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PartialJoints {
    file: Option<PathBuf>,
    amplitude: Option<Vec<f64>>,
    frequency: Option<Vec<f64>>,
    phase: Option<Vec<f64>>,
    offset: Option<Vec<f64>>,
}

/// `[controller] torque_limit` of a URDF robot.
#[derive(Deserialize)]
#[serde(untagged)]
enum TorqueLimit {
    Named(String),
    List(Vec<f64>),
}

fn section<'a>(t: &'a mut toml::Table, key: &str) -> Option<&'a mut toml::Table> {
    t.get_mut(key).and_then(|v| v.as_table_mut())
}

fn parse_value<T: for<'de> Deserialize<'de>>(v: toml::Value, what: &str) -> Result<T> {
    v.try_into::<T>()
        .map_err(|e| Error::config(format!("{what}: {}", e.message().trim().replace('\n', " "))))
}

/// What the command line (or Python) says about the robot and its plants over the
/// configuration: `--urdf` or `--mjcf`, `--tip`, `--per-joint`, `--uncertainty` and
/// `--aggregate`.
#[derive(Clone, Copy, Debug, Default)]
pub struct RobotFlags<'a> {
    /// A URDF file (over robot.urdf or robot.mjcf).
    pub urdf: Option<&'a Path>,
    /// An MJCF file (over robot.urdf or robot.mjcf).
    pub mjcf: Option<&'a Path>,
    /// The chain's tip link (over robot.tip).
    pub tip: Option<&'a str>,
    /// One gain per joint (true: over controller.per_joint).
    pub per_joint: bool,
    /// An uncertainty file (over `[uncertainty]`), read for the robot's model.
    pub uncertainty: Option<&'a Path>,
    /// The fitness over the plants (needs an uncertainty set).
    pub aggregate: Option<Aggregate>,
}

impl RobotFlags<'_> {
    /// The paper arm's configuration with the uncertainty file and the aggregate over it.
    pub fn with_uncertainty(&self, mut c: Config) -> Result<Config> {
        if let Some(path) = self.uncertainty {
            c.uncertainty = Some(Uncertainty::load(path)?);
        }
        if let Some(a) = self.aggregate {
            match &mut c.uncertainty {
                Some(u) => u.aggregate = a,
                None => return Err(needs_uncertainty("--aggregate")),
            }
        }
        Ok(c)
    }

    /// A URDF robot's configuration with the uncertainty file (over its `[uncertainty]`) and
    /// the aggregate over either; the file's errors name the file.
    fn with_chain_uncertainty(&self, mut u: ChainConfig) -> Result<ChainConfig> {
        if let Some(path) = self.uncertainty {
            u.uncertainty = Some(ChainUncertainty::load(path)?);
        }
        if let Some(a) = self.aggregate {
            match &mut u.uncertainty {
                Some(x) => x.aggregate = a,
                None => return Err(needs_uncertainty("--aggregate")),
            }
        }
        Ok(u)
    }

    /// Refuses the flags that only mean something for a URDF robot.
    fn refuse_for_the_paper_arm(&self) -> Result<()> {
        if self.tip.is_some() {
            return Err(Error::config(
                "--tip needs a URDF or MJCF robot (--urdf FILE, --mjcf FILE, robot.urdf or robot.mjcf)",
            ));
        }
        if self.per_joint {
            return Err(Error::config(
                "--per-joint needs a URDF or MJCF robot (--urdf FILE, --mjcf FILE, robot.urdf or robot.mjcf); the paper's arm shares its gains",
            ));
        }
        Ok(())
    }
}

/// The setup of `source` with `flags` (the command line's `--urdf`, `--tip`, `--per-joint`,
/// `--uncertainty`, `--aggregate`) over it; `over` applies the other flags to the sections
/// read as for the paper's arm. A file is read once; its errors name it (a table's: "config
/// dict").
pub fn load_setup(
    source: Source,
    flags: RobotFlags,
    over: impl FnOnce(Config) -> Result<Config>,
) -> Result<Setup> {
    let (text, dir) = match source {
        Source::File(p) => (
            std::fs::read_to_string(p).map_err(|e| Error::io("cannot read config", p, e))?,
            p.parent().unwrap_or(Path::new("")).to_path_buf(),
        ),
        _ => (String::new(), PathBuf::new()),
    };
    let named = |e: Error| match (source, e) {
        (Source::File(p), Error::Config(m)) => Error::config(format!("{}: {m}", p.display())),
        (Source::Table(_), Error::Config(m)) => Error::config(format!("config dict: {m}")),
        (_, e) => e,
    };
    let mut table: toml::Table = match source {
        Source::Table(t) => t.clone(),
        // The paper's parser gives the error with its line.
        _ => match toml::from_str(&text) {
            Ok(t) => t,
            Err(_) => {
                let e = paper_config(source, &text, &dir).err();
                return Err(named(
                    e.unwrap_or_else(|| Error::config("the configuration is not TOML")),
                ));
            }
        },
    };
    let in_file = section(&mut table, "robot")
        .is_some_and(|r| r.contains_key("urdf") || r.contains_key("mjcf"));
    if flags.urdf.is_none() && flags.mjcf.is_none() && !in_file {
        flags.refuse_for_the_paper_arm()?;
        let c = paper_config(source, &text, &dir).map_err(named)?;
        return Ok(Setup::Paper(Box::new(flags.with_uncertainty(over(c)?)?)));
    }
    let u = load_chain(table, &dir, flags, over).map_err(named)?;
    Ok(Setup::Chain(Box::new(flags.with_chain_uncertainty(u)?)))
}

/// The paper arm's configuration from `source` (`text`: a file's text, read in `dir`).
fn paper_config(source: Source, text: &str, dir: &Path) -> Result<Config> {
    match source {
        Source::Defaults => Ok(Config::default()),
        Source::File(_) => crate::model::trajectory::with_base_dir(dir, || Config::parse(text))
            .map_err(Error::config),
        Source::Table(t) => toml::Value::Table(t.clone())
            .try_into::<Config>()
            .map_err(|e| Error::config(e.message().trim().replace('\n', " "))),
    }
}

/// `[controller] per_joint` (absent: false).
fn per_joint_of(v: Option<toml::Value>) -> Result<bool> {
    match v {
        None => Ok(false),
        Some(toml::Value::Boolean(b)) => Ok(b),
        Some(v) => Err(Error::config(format!(
            "controller.per_joint = {v}: give true or false"
        ))),
    }
}

fn load_chain(
    mut table: toml::Table,
    dir: &Path,
    flags: RobotFlags,
    over: impl FnOnce(Config) -> Result<Config>,
) -> Result<ChainConfig> {
    let tip_flag = flags.tip;
    let robot_value = table
        .remove("robot")
        .unwrap_or(toml::Value::Table(toml::Table::new()));
    let what = match robot_value.get("mjcf").is_some() || flags.mjcf.is_some() {
        true => "[robot] of an MJCF robot (mjcf, tip, gravity, friction, armature, payload)",
        false => "[robot] of a URDF robot (urdf, tip, gravity, friction, armature, payload)",
    };
    let mut sections = ChainSections::given(&robot_value, &table, dir);
    let robot: RobotSection = parse_value(robot_value, what)?;
    let file = robot_file(
        (flags.urdf, flags.mjcf),
        (robot.urdf.as_ref(), robot.mjcf.as_ref()),
        dir,
    )?;
    let (mut desired, mut disturbance) = (None, None);
    let (mut initial_offset, mut noise) = (None, None);
    if let Some(s) = section(&mut table, "scenario") {
        desired = s.remove("desired");
        disturbance = s.remove("disturbance");
        if let Some(v) = s.remove("initial_offset") {
            initial_offset = Some(parse_value::<JointOffsets>(
                v,
                "scenario.initial_offset (q and qdot, one value per joint)",
            )?);
        }
        if let Some(v) = s.remove("noise") {
            noise = Some(parse_value::<JointNoise>(
                v,
                "scenario.noise (q and qdot: one standard deviation per joint; seed)",
            )?);
        }
    }
    let limit = section(&mut table, "controller").and_then(|c| c.remove("torque_limit"));
    // Checked against the chain's own limits (ChainLoop::new), not the base's, which has none.
    let anti_windup = section(&mut table, "controller").and_then(|c| c.remove("anti_windup"));
    let per_joint =
        per_joint_of(section(&mut table, "controller").and_then(|c| c.remove("per_joint")))?
            || flags.per_joint;
    let uncertainty = match table.remove("uncertainty") {
        Some(v) => Some(parse_value::<ChainUncertainty>(
            v,
            "[uncertainty] (lists of one value per joint)",
        )?),
        None => None,
    };
    let options = UrdfOptions {
        tip: tip_flag.map(str::to_string).or(robot.tip),
        gravity: robot.gravity.unwrap_or(9.81),
        friction: robot.friction,
        armature: match robot.armature {
            Numbers::Absent => Vec::new(),
            Numbers::One(a) => vec![a],
            Numbers::Many(v) => v,
        },
        payload: robot.payload,
    };
    let read = match &file {
        RobotFile::Mjcf(p) => Some(read_mjcf(p, &options, robot.gravity, &mut table)?),
        RobotFile::Urdf(_) => None,
    };
    let base: Config = parse_value(toml::Value::Table(table), "configuration")?;
    let mut base = over(base)?;
    if let Some(v) = anti_windup {
        base.controller.anti_windup =
            parse_value(v, "controller.anti_windup (\"none\" or \"conditional\")")?;
    }
    let (model, mjcf) = match read {
        Some(r) => (
            r.model,
            Some(MjcfExtras {
                actuators: r.actuators,
                timestep: r.timestep,
                integrator: r.integrator,
            }),
        ),
        None => (urdf::load(file.path(), &options)?, None),
    };
    let n = model.joints();
    sections.resolved(&file, &model.tip, per_joint);
    let q_d = desired_of(desired, &model, dir)?;
    let tau_d = disturbance_of(disturbance, n)?;
    let torque_limit = torque_limit_of(limit, &model)?;
    let controller = ChainController {
        kind: base.controller.kind,
        alpha1: base.controller.alpha1,
        torque_limit,
        anti_windup: base.controller.anti_windup == AntiWindup::Conditional,
        sample_period: base.controller.sample_period,
        hold: base.controller.hold,
        per_joint,
    };
    let task = ChainTask {
        horizon: base.scenario.horizon,
        dt: base.scenario.dt,
        start: base.scenario.start,
        desired: q_d,
        disturbance: tau_d,
        initial_offset: initial_offset.unwrap_or_default(),
        noise,
        divergence_bound: base.scenario.divergence_bound,
        integrator: base.scenario.integrator,
    };
    let closed_loop = ChainLoop::new(model, task, controller, base.cost)?;
    Ok(ChainConfig {
        robot: file,
        mjcf,
        closed_loop,
        uncertainty,
        base,
        sections,
    })
}

/// `[scenario.desired]` of a chain of `model`'s joints: sinusoids (the defaults of
/// [`JointSinusoids::default_for`] where a list is absent) or a file of samples (relative to
/// `dir`).
fn desired_of(
    desired: Option<toml::Value>,
    model: &crate::model::chain::ChainModel,
    dir: &Path,
) -> Result<ChainDesired> {
    let n = model.joints();
    let mut q_d = ChainDesired::Sinusoids(JointSinusoids::default_for(model));
    if let Some(v) = desired {
        let p: PartialJoints = parse_value(
            v,
            "scenario.desired (lists of one value per joint, or file = \"t,q1..qN.csv\")",
        )?;
        q_d = match (p.file, q_d) {
            (Some(file), _) => {
                if p.amplitude.is_some()
                    || p.frequency.is_some()
                    || p.phase.is_some()
                    || p.offset.is_some()
                {
                    return Err(Error::config(
                        "scenario.desired: a file, or amplitude/frequency/phase/offset, not both",
                    ));
                }
                let file = if file.is_relative() {
                    dir.join(file)
                } else {
                    file
                };
                ChainDesired::Samples(JointSamples::read(&file, n)?)
            }
            (None, ChainDesired::Sinusoids(d)) => ChainDesired::Sinusoids(JointSinusoids {
                amplitude: p.amplitude.unwrap_or(d.amplitude),
                frequency: p.frequency.unwrap_or(d.frequency),
                phase: p.phase.unwrap_or(d.phase),
                offset: p.offset.unwrap_or(d.offset),
            }),
            (None, samples) => samples,
        };
    }
    Ok(q_d)
}

/// `[scenario.disturbance]` of a chain of `n` joints: sinusoids, or none.
fn disturbance_of(disturbance: Option<toml::Value>, n: usize) -> Result<Option<JointSinusoids>> {
    Ok(match disturbance {
        None => None,
        Some(v) => {
            let p: PartialJoints =
                parse_value(v, "scenario.disturbance (lists of one value per joint)")?;
            if p.offset.is_some() {
                return Err(Error::config("scenario.disturbance has no offset"));
            }
            if p.file.is_some() {
                return Err(Error::config(
                    "scenario.disturbance has no file (amplitude, frequency and phase lists)",
                ));
            }
            Some(JointSinusoids {
                amplitude: p.amplitude.unwrap_or(vec![0.0; n]),
                frequency: p.frequency.unwrap_or(vec![1.0; n]),
                phase: p.phase.unwrap_or(vec![0.0; n]),
                offset: vec![0.0; n],
            })
        }
    })
}

/// `[controller] torque_limit` of `model`: its `<limit effort>`s (the default, or "urdf"),
/// none (`[]`) or one limit per joint.
fn torque_limit_of(
    limit: Option<toml::Value>,
    model: &crate::model::chain::ChainModel,
) -> Result<Option<Vec<f64>>> {
    Ok(match limit {
        None => effort_limits(model)?,
        Some(v) => match parse_value::<TorqueLimit>(
            v,
            "controller.torque_limit (\"urdf\", [] or one limit per joint)",
        )? {
            TorqueLimit::Named(s) if s == "urdf" || s == "file" => effort_limits(model)?,
            TorqueLimit::Named(s) => {
                return Err(Error::config(format!(
                    "controller.torque_limit = \"{s}\": give \"urdf\", [] or one limit per joint"
                )))
            }
            TorqueLimit::List(l) if l.is_empty() => None,
            TorqueLimit::List(l) => Some(l),
        },
    })
}

/// Each joint's `<limit effort>`, ∞ where the URDF gives none or 0 (which URDF files write
/// for "not given"); None if no joint has a limit.
fn effort_limits(model: &crate::model::chain::ChainModel) -> Result<Option<Vec<f64>>> {
    let l: Vec<f64> = model
        .bodies
        .iter()
        .map(|b| match b.effort {
            Some(e) if e > 0.0 => e,
            _ => f64::INFINITY,
        })
        .collect();
    Ok(l.iter().any(|x| x.is_finite()).then_some(l))
}
