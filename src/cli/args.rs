//! The flag groups several commands share (scenario, backend, PSO, output format), each turned
//! into the operations' plain options ([`crate::ops::options`]) by its `options()`.

use std::path::PathBuf;

use clap::{Args, ValueEnum};

use clap::builder::PossibleValue;

use crate::choice::Choice;
use crate::error::Result;
use crate::eval::gpu::{GpuOptions, Precision};
use crate::model::controller::Kind;
use crate::model::scenario::{Integrator, Start};
use crate::model::uncertainty::Aggregate;
use crate::ops::options::{BackendOptions, Notify, PsoOptions, ScenarioOptions};
use crate::ops::Setup;
use crate::pso;

pub use crate::ops::options::Backend;

// The library's named settings as clap's flag values, with their help.
macro_rules! value_enum_of_choice {
    ($($t:ty),*) => {$(
        impl ValueEnum for $t {
            fn value_variants<'a>() -> &'a [Self] {
                <$t as Choice>::ALL
            }
            fn to_possible_value(&self) -> Option<PossibleValue> {
                let v = PossibleValue::new(Choice::name(*self));
                Some(match Choice::help(*self) {
                    Some(h) => v.help(h),
                    None => v,
                })
            }
        }
    )*};
}
value_enum_of_choice!(Backend, Precision, pso::Topology, pso::Boundary);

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

/// The setup `o` names (the paper's arm or a URDF robot), with its reader's warnings on
/// stderr.
pub fn load_setup(o: &ScenarioOptions) -> Result<Setup> {
    let setup = o.load_setup()?;
    warn(setup.warnings());
    Ok(setup)
}

/// Each warning on stderr, one line each.
pub fn warn(warnings: &[String]) {
    for w in warnings {
        note(&format!("warning: {w}"));
    }
}

/// What an operation tells while it runs ([`Notify`]), on stderr after the tool's name.
pub fn note(line: &str) {
    eprintln!("rise-pso: {line}");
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
    #[arg(long, value_name = "FILE", conflicts_with = "mjcf")]
    pub urdf: Option<PathBuf>,
    /// A robot from its MuJoCo MJCF file instead of the paper's arm (over the config's
    /// robot.mjcf).
    #[arg(long, value_name = "FILE")]
    pub mjcf: Option<PathBuf>,
    /// The link (URDF) or body (MJCF) the robot's chain ends at (over robot.tip; optional
    /// when the moving joints form one chain).
    #[arg(long, value_name = "LINK")]
    pub tip: Option<String>,
    /// A URDF robot's gains one per joint, gain by gain (ks_1..ks_N, beta1_1..beta1_N,
    /// alpha2_1..alpha2_N for RISE), each in the box of its gain (over controller.per_joint).
    #[arg(long)]
    pub per_joint: bool,
    /// Initial state: zero (q = q̇ = 0, the paper's) or trajectory (on q_d).
    #[arg(long)]
    pub start: Option<Start>,
    /// The scalar a of α1 = a·I.
    #[arg(long, allow_negative_numbers = true)]
    pub alpha1: Option<f64>,
    /// The control law: rise (the paper's), pd, smc, smc-sat (sliding mode with a boundary
    /// layer) or position (MuJoCo's position actuator, kp e1 - kv qdot); its gains and search
    /// box as docs/controllers.md says.
    #[arg(long, value_name = "KIND")]
    pub controller: Option<Kind>,
    /// Horizon T [s].
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    pub horizon: Option<f64>,
    /// Integration step and sampling period [s].
    #[arg(long, allow_negative_numbers = true)]
    pub dt: Option<f64>,
    /// How each step is integrated: rk4 (the law at every stage), or MuJoCo's euler or
    /// implicitfast (the law once per step); default rk4, an MJCF robot's its file's.
    #[arg(long, value_name = "NAME")]
    pub integrator: Option<Integrator>,
    /// Evaluate every gain set on the perturbed plants of this TOML file (the keys of the
    /// config's [uncertainty] section) instead of the nominal arm alone.
    #[arg(long, value_name = "FILE")]
    pub uncertainty: Option<PathBuf>,
    /// The fitness over the plants: mean, worst or mean+Kstd (e.g. mean+2std).
    #[arg(long, value_name = "RULE")]
    pub aggregate: Option<Aggregate>,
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
    /// adapter with SHADER_F64. On the CPU, f64 is the reference (`paper`'s table) and f32 runs
    /// on 16 AVX-512 lanes (8 with AVX2): the paper's arm in the shader's deviation form, a URDF
    /// robot in the f64 reference's own loop; for large tunes and studies on a machine without a
    /// GPU (tune and study also give the f64 cost of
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

impl ScenarioArgs {
    /// The flags as the operations' options.
    pub fn options(&self) -> ScenarioOptions {
        ScenarioOptions {
            config: self.config.clone(),
            table: None,
            urdf: self.urdf.clone(),
            mjcf: self.mjcf.clone(),
            tip: self.tip.clone(),
            per_joint: self.per_joint,
            start: self.start,
            alpha1: self.alpha1,
            controller: self.controller,
            horizon: self.horizon,
            dt: self.dt,
            integrator: self.integrator,
            uncertainty: self.uncertainty.clone(),
            aggregate: self.aggregate,
        }
    }
}

impl BackendArgs {
    /// The flags as the operations' options.
    pub fn options(&self) -> BackendOptions {
        BackendOptions {
            backend: self.backend,
            threads: self.threads,
            precision: self.precision,
            adapter: self.adapter.clone(),
            workgroup_size: self.workgroup_size,
            loops_per_invocation: self.loops_per_invocation,
            notify: Notify(note),
        }
    }
}

impl PsoArgs {
    /// The flags as the operations' options.
    pub fn options(&self) -> PsoOptions {
        PsoOptions {
            particles: self.particles,
            iterations: self.iterations,
            lower: self.lower.clone(),
            upper: self.upper.clone(),
            vmax: self.vmax,
            seed: self.seed,
            topology: self.topology,
            neighbors: self.neighbors,
            inertia_end: self.inertia_end,
            boundary: self.boundary,
            stall_iterations: self.stall_iterations,
            stall_tolerance: self.stall_tolerance,
            verify_best: self.verify_best,
            tune_alpha1: self.tune_alpha1,
            alpha1_bounds: self.alpha1_bounds.clone(),
        }
    }
}
