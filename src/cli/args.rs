//! The flag groups several commands share (scenario, backend, PSO, output format) and what
//! turns them into a configuration.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use crate::config::urdf::{load_setup, Setup};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::eval::gpu::{GpuOptions, Precision};
use crate::model::controller::Kind;
use crate::model::scenario::Start;
use crate::model::uncertainty::{Aggregate, Uncertainty};
use crate::pso::{self, PsoSettings};

/// `--backend`: which [`Evaluator`](crate::eval::Evaluator) evaluates the closed loops.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Backend {
    /// The GPU backend when an adapter is found, else cpu.
    Auto,
    /// The f64 reference simulator on every CPU thread.
    Cpu,
    /// WGSL compute shaders through wgpu.
    Gpu,
}

/// `--format`: how a command prints its result.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Format {
    // `help = None`: clap would show these doc comments in `--help`, which lists the values
    // bare (tests/identical_outputs.sh compares it).
    /// Human-readable text.
    #[value(help = None::<&str>)]
    Text,
    /// JSON on one line.
    #[value(help = None::<&str>)]
    Json,
}

/// What is simulated: `--config` and the flags that override the file's scenario,
/// controller and uncertainty set.
// The fields' doc comments are also their --help, verbatim: `[s]` stays unescaped there.
#[allow(rustdoc::broken_intra_doc_links)]
#[derive(Args, Debug)]
pub struct ScenarioArgs {
    /// TOML configuration (robot, scenario, controller, pso); flags override it.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// A robot from its URDF file instead of the paper's arm (over the config's robot.urdf).
    #[arg(long, value_name = "FILE")]
    pub urdf: Option<PathBuf>,
    /// The link the URDF robot's chain ends at (over robot.tip; optional when the moving
    /// joints form one chain).
    #[arg(long, value_name = "LINK")]
    pub tip: Option<String>,
    /// Initial state: zero (q = q̇ = 0, the paper's) or trajectory (on q_d).
    #[arg(long)]
    pub start: Option<Start>,
    /// The scalar a of α1 = a·I.
    #[arg(long, allow_negative_numbers = true)]
    pub alpha1: Option<f64>,
    /// The control law: rise (the paper's), pd, smc or smc-sat (sliding mode with a boundary
    /// layer); its gains and search box as the README's "Controllers" says.
    #[arg(long, value_name = "KIND")]
    pub controller: Option<Kind>,
    /// Horizon T [s].
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    pub horizon: Option<f64>,
    /// RK4 step and sampling period [s].
    #[arg(long, allow_negative_numbers = true)]
    pub dt: Option<f64>,
    /// Evaluate every gain set on the perturbed plants of this TOML file (the keys of the
    /// config's [uncertainty] section) instead of the nominal arm alone.
    #[arg(long, value_name = "FILE")]
    pub uncertainty: Option<PathBuf>,
    /// The fitness over the plants: mean, worst or mean+Kstd (e.g. mean+2std).
    #[arg(long, value_name = "RULE")]
    pub aggregate: Option<Aggregate>,
}

impl BackendArgs {
    /// The precision a GPU evaluator runs: f32 unless --precision says otherwise.
    pub fn gpu_precision(&self) -> Precision {
        self.precision.unwrap_or(Precision::F32)
    }
    /// The precision a CPU evaluator runs: f64 (the reference) unless --precision says
    /// otherwise.
    pub fn cpu_precision(&self) -> Precision {
        self.precision.unwrap_or(Precision::F64)
    }
}

/// Which backend evaluates, on which device, and how the GPU kernel is shaped.
#[derive(Args, Debug, Clone)]
pub struct BackendArgs {
    /// Which backend evaluates the closed loops.
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    pub backend: Backend,
    /// CPU threads (default: every hardware thread).
    #[arg(long, allow_negative_numbers = true)]
    pub threads: Option<usize>,
    /// Arithmetic precision [default: f32 on a GPU, f64 on the CPU]. On the GPU, f64 needs an
    /// adapter with SHADER_F64. On the CPU, f64 is the reference (`paper`'s table) and f32 the
    /// shader's deviation form compiled natively on 16 AVX-512 lanes (8 with AVX2), for large
    /// tunes and studies on a machine without a GPU (tune and study also give the f64 cost of
    /// their best gains; see --verify-best).
    #[arg(long, value_enum)]
    pub precision: Option<Precision>,
    /// Use the GPU adapter whose name contains NAME (see `rise-pso devices`).
    #[arg(long, value_name = "NAME")]
    pub adapter: Option<String>,
    /// Invocations per workgroup of the GPU kernel.
    #[arg(long, default_value_t = GpuOptions::default().workgroup_size, allow_negative_numbers = true)]
    pub workgroup_size: u32,
    /// Closed loops each GPU invocation steps side by side, 1 or 4 (default: 4 on a software
    /// adapter such as lavapipe, 1 on a GPU).
    #[arg(long, allow_negative_numbers = true)]
    pub loops_per_invocation: Option<u32>,
}

/// The PSO flags, over the config's `[pso]` section (Table 2), and the seed.
#[derive(Args, Debug, Clone)]
pub struct PsoArgs {
    /// Swarm size.
    #[arg(long, allow_negative_numbers = true)]
    pub particles: Option<usize>,
    /// Iterations (the first evaluates the initial swarm).
    #[arg(long, allow_negative_numbers = true)]
    pub iterations: Option<usize>,
    /// Lower bounds of (ks, beta1, alpha2).
    #[arg(long, value_delimiter = ',', num_args = 1.., allow_negative_numbers = true, value_name = "L1,L2,L3")]
    pub lower: Option<Vec<f64>>,
    /// Upper bounds of (ks, beta1, alpha2).
    #[arg(long, value_delimiter = ',', num_args = 1.., allow_negative_numbers = true, value_name = "U1,U2,U3")]
    pub upper: Option<Vec<f64>>,
    /// Velocity bound.
    #[arg(long, allow_negative_numbers = true)]
    pub vmax: Option<f64>,
    /// Seed of the PSO's random stream.
    #[arg(long, default_value_t = 7, allow_negative_numbers = true)]
    pub seed: u64,
    /// gbest (the paper's) or ring (lbest).
    #[arg(long, value_enum)]
    pub topology: Option<pso::Topology>,
    /// Neighbours on each side in the ring topology.
    #[arg(long, allow_negative_numbers = true)]
    pub neighbors: Option<usize>,
    /// Let the inertia weight fall linearly to this by the last iteration.
    #[arg(long, allow_negative_numbers = true)]
    pub inertia_end: Option<f64>,
    /// What a coordinate leaving the box does.
    #[arg(long, value_enum)]
    pub boundary: Option<pso::Boundary>,
    /// Stop once the best cost has not improved for this many iterations.
    #[arg(long, allow_negative_numbers = true)]
    pub stall_iterations: Option<usize>,
    /// Relative improvement below which an iteration counts as stalled.
    #[arg(long, allow_negative_numbers = true)]
    pub stall_tolerance: Option<f64>,
    /// With an f32 backend: re-evaluate every gain set that would become a swarm's best on the
    /// f64 CPU reference first, so the best cost and the history are the reference's
    #[arg(long)]
    pub verify_best: bool,
    /// Tune alpha1 as a fourth gain, within --alpha1-bounds.
    #[arg(long)]
    pub tune_alpha1: bool,
    /// Bounds of alpha1 when it is tuned.
    #[arg(long, value_delimiter = ',', num_args = 1.., allow_negative_numbers = true, value_name = "LO,HI", default_values_t = [0.1, 30.0])]
    pub alpha1_bounds: Vec<f64>,
}

/// The error of a flag that only means something with an uncertainty set.
pub fn needs_uncertainty(flag: &str) -> Error {
    Error::config(format!(
        "{flag} needs an uncertainty set (--uncertainty FILE or [uncertainty] in the config)"
    ))
}

impl ScenarioArgs {
    /// The configuration: the --config file (or the paper's defaults) with the flags over it.
    pub fn load_config(&self) -> Result<Config> {
        match self.load_setup()? {
            Setup::Paper(c) => Ok(*c),
            Setup::Urdf(_) => Err(Error::config(
                "this command does not take a URDF robot yet (evaluate, simulate, tune, bench and robot do)",
            )),
        }
    }

    /// The paper's arm or a URDF robot (--urdf, or robot.urdf in the config), the flags
    /// applied.
    pub fn load_setup(&self) -> Result<Setup> {
        load_setup(
            self.config.as_deref(),
            self.urdf.as_deref(),
            self.tip.as_deref(),
            |c| self.over(c),
        )
    }

    /// The flags over the configuration `c` (the `config` path aside): what `load_config`
    /// applies to the file, for a configuration from elsewhere (the Python binding's dict).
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
        if let Some(path) = &self.uncertainty {
            c.uncertainty = Some(Uncertainty::load(path)?);
        }
        if let Some(a) = self.aggregate {
            match &mut c.uncertainty {
                Some(u) => u.aggregate = a,
                None => return Err(needs_uncertainty("--aggregate")),
            }
        }
        c.resolve_controller_box()?;
        Ok(c)
    }
}

impl PsoArgs {
    /// The flags over the config's PSO settings; refuses malformed --alpha1-bounds.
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

    /// 4 with --tune-alpha1, else 3: the dimension the bounds must have.
    pub fn dim(&self) -> usize {
        if self.tune_alpha1 {
            4
        } else {
            3
        }
    }

    /// The dimension the bounds must have for the controller `kind`: RISE's [`PsoArgs::dim`],
    /// another kind's gain count (`--tune-alpha1` is RISE's alone).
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
