//! The settings every operation takes, as plain structs: what is simulated
//! ([`ScenarioOptions`]), which backend evaluates it ([`BackendOptions`]) and the PSO's
//! overrides ([`PsoOptions`]). The command line's flags and the Python binding's keyword
//! arguments both become these; neither drives the other.

use std::path::PathBuf;

use crate::choice::Choice;
use crate::config::chain::{load_setup, RobotFlags, Setup, Source};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::eval::gpu::{GpuOptions, Precision};
use crate::model::controller::Kind;
use crate::model::scenario::{Integrator, Start};
use crate::model::uncertainty::Aggregate;
use crate::pso::{self, PsoSettings};

/// Which [`Evaluator`](crate::eval::Evaluator) evaluates the closed loops.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// The GPU backend when a real adapter is found, else the CPU.
    Auto,
    /// The f64 reference simulator (or the f32 lanes) on every CPU thread.
    Cpu,
    /// WGSL compute shaders through wgpu.
    Gpu,
}

impl Choice for Backend {
    const ALL: &'static [Self] = &[Backend::Auto, Backend::Cpu, Backend::Gpu];
    fn name(self) -> &'static str {
        match self {
            Backend::Auto => "auto",
            Backend::Cpu => "cpu",
            Backend::Gpu => "gpu",
        }
    }
    fn help(self) -> Option<&'static str> {
        Some(match self {
            Backend::Auto => "The GPU backend when an adapter is found, else cpu",
            Backend::Cpu => "The f64 reference simulator on every CPU thread",
            Backend::Gpu => "WGSL compute shaders through wgpu",
        })
    }
}

/// What is simulated: a configuration file (or the paper's defaults), a URDF robot instead of
/// the paper's arm, and the settings that override the file's scenario, controller and
/// uncertainty set. `None` keeps the file's value.
#[derive(Clone, Debug, Default)]
pub struct ScenarioOptions {
    /// TOML configuration (robot, scenario, controller, pso).
    pub config: Option<PathBuf>,
    /// The configuration's sections as a table instead of a file (the Python binding's
    /// dict).
    pub table: Option<toml::Table>,
    /// A robot from its URDF file instead of the paper's arm (over the config's robot.urdf).
    pub urdf: Option<PathBuf>,
    /// A robot from its MuJoCo MJCF file instead of the paper's arm (over the config's
    /// robot.mjcf).
    pub mjcf: Option<PathBuf>,
    /// The link the URDF robot's chain ends at (over robot.tip).
    pub tip: Option<String>,
    /// One gain per joint for a URDF robot (true: over controller.per_joint).
    pub per_joint: bool,
    /// Initial state.
    pub start: Option<Start>,
    /// The scalar a of α1 = a·I.
    pub alpha1: Option<f64>,
    /// The control law.
    pub controller: Option<Kind>,
    /// Horizon T \[s\].
    pub horizon: Option<f64>,
    /// Integration step and sampling period \[s\].
    pub dt: Option<f64>,
    /// How each step is integrated.
    pub integrator: Option<Integrator>,
    /// An uncertainty file: every gain set is evaluated on its perturbed plants.
    pub uncertainty: Option<PathBuf>,
    /// The fitness over the plants (needs an uncertainty set).
    pub aggregate: Option<Aggregate>,
}

pub use crate::config::needs_uncertainty;

impl ScenarioOptions {
    /// The robot (the paper's arm, or a URDF robot: `urdf`, or robot.urdf in the config),
    /// its plants and controller, with the overrides applied.
    pub fn load_setup(&self) -> Result<Setup> {
        self.load_setup_with(|c| self.over(c))
    }

    /// The same with `over` instead of [`ScenarioOptions::over`] on the sections read as for
    /// the paper's arm (`compare` sets each kind and its box there first).
    pub fn load_setup_with(&self, over: impl FnOnce(Config) -> Result<Config>) -> Result<Setup> {
        let source = match (&self.table, &self.config) {
            (Some(t), _) => Source::Table(t),
            (None, Some(p)) => Source::File(p),
            (None, None) => Source::Defaults,
        };
        load_setup(source, self.robot_flags(), over)
    }

    /// The robot flags over the configuration.
    pub fn robot_flags(&self) -> RobotFlags<'_> {
        RobotFlags {
            urdf: self.urdf.as_deref(),
            mjcf: self.mjcf.as_deref(),
            tip: self.tip.as_deref(),
            per_joint: self.per_joint,
            uncertainty: self.uncertainty.as_deref(),
            aggregate: self.aggregate,
        }
    }

    /// The overrides of the scenario and controller over the configuration `c` (the `config`
    /// path aside), for the sections the paper's arm and a URDF robot share; the uncertainty
    /// set is the robot's ([`RobotFlags`]).
    pub fn over(&self, mut c: Config) -> Result<Config> {
        if let Some(v) = self.start {
            c.scenario.start = v;
        }
        if let Some(v) = self.alpha1 {
            c.controller.alpha1 = v;
        }
        if let Some(k) = self.controller {
            c.controller.kind = k;
        }
        if let Some(v) = self.horizon {
            c.scenario.horizon = v;
        }
        if let Some(v) = self.dt {
            c.scenario.dt = v;
        }
        if let Some(v) = self.integrator {
            c.scenario.integrator = v;
        }
        c.resolve_controller_box()?;
        Ok(c)
    }
}

/// Which backend evaluates, on which device, and how the GPU kernel is shaped.
#[derive(Clone, Debug)]
pub struct BackendOptions {
    /// Which backend evaluates the closed loops.
    pub backend: Backend,
    /// CPU threads (None: every hardware thread).
    pub threads: Option<usize>,
    /// Arithmetic precision (None: f32 on a GPU, f64 on the CPU).
    pub precision: Option<Precision>,
    /// The GPU adapter whose name contains this.
    pub adapter: Option<String>,
    /// Invocations per workgroup of the GPU kernel.
    pub workgroup_size: u32,
    /// Closed loops each GPU invocation steps side by side (None: the adapter's default).
    pub loops_per_invocation: Option<u32>,
    /// Where the operation's notes go while it runs.
    pub notify: Notify,
}

/// How an operation tells its caller something while it runs (the backend `auto` chose, a
/// warning about the setup): a line without the tool's name, which the front end shows as it
/// likes (the CLI on stderr, after `rise-pso: `). The default drops it.
#[derive(Clone, Copy)]
pub struct Notify(pub fn(&str));

impl Notify {
    /// Tells the caller `line`.
    pub fn say(&self, line: &str) {
        (self.0)(line)
    }

    /// A warning line (`warning: ...`).
    pub fn warn(&self, w: &str) {
        self.say(&format!("warning: {w}"))
    }
}

impl Default for Notify {
    fn default() -> Self {
        Notify(|_| {})
    }
}

impl std::fmt::Debug for Notify {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Notify")
    }
}

impl Default for BackendOptions {
    fn default() -> Self {
        BackendOptions {
            notify: Notify::default(),
            backend: Backend::Auto,
            threads: None,
            precision: None,
            adapter: None,
            workgroup_size: GpuOptions::default().workgroup_size,
            loops_per_invocation: None,
        }
    }
}

impl BackendOptions {
    /// The precision a GPU evaluator runs: f32 unless `precision` says otherwise.
    pub fn gpu_precision(&self) -> Precision {
        self.precision.unwrap_or(Precision::F32)
    }
    /// The precision a CPU evaluator runs: f64 (the reference) unless `precision` says
    /// otherwise.
    pub fn cpu_precision(&self) -> Precision {
        self.precision.unwrap_or(Precision::F64)
    }
}

/// The PSO's overrides of the config's `[pso]` section (Table 2), and the seed.
#[derive(Clone, Debug)]
pub struct PsoOptions {
    /// Swarm size.
    pub particles: Option<usize>,
    /// Iterations (the first evaluates the initial swarm).
    pub iterations: Option<usize>,
    /// Lower bounds of the gains.
    pub lower: Option<Vec<f64>>,
    /// Upper bounds of the gains.
    pub upper: Option<Vec<f64>>,
    /// Velocity bound.
    pub vmax: Option<f64>,
    /// Seed of the PSO's random stream.
    pub seed: u64,
    /// gbest (the paper's) or ring (lbest).
    pub topology: Option<pso::Topology>,
    /// Neighbours on each side in the ring topology.
    pub neighbors: Option<usize>,
    /// Let the inertia weight fall linearly to this by the last iteration.
    pub inertia_end: Option<f64>,
    /// What a coordinate leaving the box does.
    pub boundary: Option<pso::Boundary>,
    /// Stop once the best cost has not improved for this many iterations.
    pub stall_iterations: Option<usize>,
    /// Relative improvement below which an iteration counts as stalled.
    pub stall_tolerance: Option<f64>,
    /// With an f32 backend: check would-be bests on the f64 CPU reference first.
    pub verify_best: bool,
    /// Tune alpha1 as a fourth gain, within `alpha1_bounds`.
    pub tune_alpha1: bool,
    /// Bounds of alpha1 when it is tuned: two values LO, HI.
    pub alpha1_bounds: Vec<f64>,
}

impl Default for PsoOptions {
    fn default() -> Self {
        PsoOptions {
            particles: None,
            iterations: None,
            lower: None,
            upper: None,
            vmax: None,
            seed: 7,
            topology: None,
            neighbors: None,
            inertia_end: None,
            boundary: None,
            stall_iterations: None,
            stall_tolerance: None,
            verify_best: false,
            tune_alpha1: false,
            alpha1_bounds: vec![0.1, 30.0],
        }
    }
}

impl PsoOptions {
    /// The overrides over the config's PSO settings; refuses malformed `alpha1_bounds`.
    pub fn apply(&self, p: &mut PsoSettings) -> Result<()> {
        if self.alpha1_bounds.len() != 2 {
            return Err(Error::config("--alpha1-bounds takes two values LO,HI"));
        }
        if let Some(v) = self.particles {
            p.particles = v;
        }
        if let Some(v) = self.iterations {
            p.iterations = v;
        }
        if let Some(v) = &self.lower {
            p.lower = v.clone();
        }
        if let Some(v) = &self.upper {
            p.upper = v.clone();
        }
        if let Some(v) = self.vmax {
            p.vmax = v;
        }
        if let Some(v) = self.topology {
            p.topology = v;
        }
        if let Some(v) = self.neighbors {
            p.neighbors = v;
        }
        if let Some(v) = self.inertia_end {
            p.inertia_end = Some(v);
        }
        if let Some(v) = self.boundary {
            p.boundary = v;
        }
        if let Some(v) = self.stall_iterations {
            p.stall_iterations = Some(v);
        }
        if let Some(v) = self.stall_tolerance {
            p.stall_tolerance = v;
        }
        if self.verify_best {
            p.verify_best = true;
        }
        // alpha1 as a fourth dimension, unless the bounds already have four values.
        if self.tune_alpha1 && p.lower.len() == 3 && p.upper.len() == 3 {
            p.lower.push(self.alpha1_bounds[0]);
            p.upper.push(self.alpha1_bounds[1]);
        }
        Ok(())
    }

    /// 4 with `tune_alpha1`, else 3: the dimension RISE's bounds must have.
    pub fn dim(&self) -> usize {
        if self.tune_alpha1 {
            4
        } else {
            3
        }
    }

    /// The dimension the bounds must have for the controller `kind`: RISE's
    /// [`PsoOptions::dim`], another kind's gain count (`tune_alpha1` is RISE's alone).
    pub fn dim_for(&self, kind: Kind) -> Result<usize> {
        match kind {
            Kind::Rise => Ok(self.dim()),
            _ if self.tune_alpha1 => Err(Error::config(format!(
                "--tune-alpha1 tunes RISE's alpha1; {kind} has no alpha1 (its gains: {})",
                kind.gain_names().join(", ")
            ))),
            _ => Ok(kind.dim()),
        }
    }

    /// The overrides over `cfg.pso`, validated for `cfg`'s controller.
    pub fn apply_checked(&self, cfg: &mut Config) -> Result<()> {
        self.apply(&mut cfg.pso)?;
        cfg.pso.validate(self.dim_for(cfg.controller.kind)?)
    }
}

/// Largest study accepted.
pub const MAX_RUNS: usize = 10_000_000;

/// Runs seeds S..S+R-1: R in 1..=MAX_RUNS and S + R - 1 within a u64.
pub fn check_runs(runs: usize, seed: u64) -> Result<()> {
    if runs == 0 || runs > MAX_RUNS {
        return Err(Error::config(format!(
            "--runs must be in 1..={MAX_RUNS}, got {runs}"
        )));
    }
    if seed.checked_add(runs as u64 - 1).is_none() {
        return Err(Error::config("seed + runs - 1 overflows a u64"));
    }
    Ok(())
}
