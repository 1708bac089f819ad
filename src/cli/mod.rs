//! The command line: parse (clap), build the validated setup, call the library, hand the
//! result to [`crate::report`]. One module per subcommand, each with its flags and its `exec`;
//! the flag groups they share are in [`args`].

use std::cell::RefCell;
use std::sync::Arc;

use clap::{Parser, Subcommand};

use crate::error::Result;
use crate::eval::cpu::CpuEvaluator;
use crate::eval::gpu::{list_adapters, GpuContext, GpuEvaluator, GpuOptions, Precision};
use crate::eval::{Ensemble, Evaluator};

pub mod args;
pub mod bench;
pub mod compare;
pub mod config;
pub mod devices;
pub mod evaluate;
pub mod merge;
pub mod paper;
pub mod robot;
pub mod robust;
pub mod simulate;
pub mod study;
pub mod tune;

pub use args::{Backend, BackendArgs};

/// The parsed command line: the global flags and one subcommand.
#[derive(Parser, Debug)]
#[command(
    name = "rise-pso",
    version,
    about = "Tune a RISE controller for a 3-DOF planar arm by particle swarm optimization"
)]
pub struct Cli {
    /// No progress bars on stderr (they are also hidden when stderr is not a terminal).
    #[arg(long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

/// A progress bar on stderr, or a hidden one with --quiet or when stderr is not a terminal.
fn progress(quiet: bool, len: u64, what: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if quiet || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{msg} [{bar:40}] {pos}/{len} {elapsed_precise} (eta {eta})",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(what.to_string());
    bar
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Print the MRSE (eq. 10) of gain sets as CSV: ks,beta1,alpha2,mrse.
    Evaluate(evaluate::EvaluateArgs),
    /// Simulate one gain set and write its trajectory as CSV.
    Simulate(simulate::SimulateArgs),
    /// Run one PSO and print the best gains, cost and history.
    Tune(tune::TuneArgs),
    /// Regenerate the paper's Tables 2 and 3 for both initial states.
    Paper(paper::PaperArgs),
    /// Print the default configuration (the paper's settings) as TOML.
    Config(config::ConfigArgs),
    /// List the GPU adapters wgpu finds, best first.
    Devices(devices::DevicesArgs),
    /// Measure a backend's throughput in particle-steps per second.
    Bench(bench::BenchArgs),
    /// Run many independent PSOs (seeds S, S+1, ...), their swarms evaluated in one batch.
    Study(study::StudyArgs),
    /// Combine the runs.jsonl of study shards into one summary.
    Merge(merge::MergeArgs),
    /// Tune on the nominal arm and on an uncertainty set (--uncertainty) with the same seeds,
    /// then evaluate both, plant by plant, on held-out plants (--test).
    Robust(robust::RobustArgs),
    /// Show what is read from a URDF file (--urdf): the chain, its masses and limits, and
    /// with --states its dynamics M(q), h(q, q̇) and q̈.
    Robot(robot::RobotArgs),
    /// Tune RISE, SMC-sat, SMC and PD alike (same seeds, PSO, arm and task, each in its own
    /// box) and compare their tracking and chattering.
    Compare(compare::CompareArgs),
}

/// Runs the command line; returns the process exit code.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                let _ = e.print();
                return if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                    2
                } else {
                    0
                };
            }
            // One line: clap's first line names the flag and the problem.
            let text = e.render().to_string();
            let line = text
                .lines()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("error: bad arguments");
            eprintln!("rise-pso: {}", line.trim_start_matches("error: "));
            return 2;
        }
    };
    match run(cli) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("rise-pso: {e}");
            e.exit_code()
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    let q = cli.quiet;
    match cli.command {
        Command::Evaluate(a) => evaluate::exec(a),
        Command::Simulate(a) => simulate::exec(a),
        Command::Tune(a) => tune::exec(a, q),
        Command::Paper(a) => paper::exec(a, q),
        Command::Config(a) => config::exec(a),
        Command::Devices(a) => devices::exec(a),
        Command::Bench(a) => bench::exec(a),
        Command::Study(a) => study::exec(a, q),
        Command::Merge(a) => merge::exec(a),
        Command::Robust(a) => robust::exec(a, q),
        Command::Compare(a) => compare::exec(a, q),
        Command::Robot(a) => robot::exec(a),
    }
}

/// One evaluator of the backend `b` asks for (see [`Backends::make`]).
pub fn make_evaluator(b: &BackendArgs, cl: Ensemble) -> Result<Box<dyn Evaluator>> {
    Backends::new(b).make(cl)
}

/// The evaluator of a URDF robot: the f64 CPU reference. `--backend gpu` and `--precision
/// f32` are refused (no silent fallback); `auto` is the CPU, the one backend this model has.
pub fn chain_evaluator(
    b: &BackendArgs,
    cl: crate::sim::chain::ChainLoop,
) -> Result<crate::eval::chain::ChainEvaluator> {
    if b.backend == Backend::Gpu {
        return Err(crate::Error::config(
            "--backend gpu: a URDF robot runs on the CPU reference only, for now (use --backend cpu)",
        ));
    }
    if b.precision == Some(Precision::F32) {
        return Err(crate::Error::config(
            "--precision f32: a URDF robot runs in f64 only, for now",
        ));
    }
    crate::eval::chain::ChainEvaluator::new(cl, b.threads)
}

/// The evaluators of one command (paper's two rows, robust's three plant sets, a sweep's
/// points): on the GPU all on one context, so the device is opened and the shader compiled
/// once; `--backend auto` decides once and says so once.
pub struct Backends<'a> {
    args: &'a BackendArgs,
    gpu: RefCell<Option<Arc<GpuContext>>>,
    /// What `auto` chose, after the first evaluator.
    chosen: RefCell<Option<Backend>>,
}

impl<'a> Backends<'a> {
    /// No evaluator made yet: the GPU context is opened, and `auto` decided, by the first
    /// [`Backends::make`].
    pub fn new(args: &'a BackendArgs) -> Backends<'a> {
        Backends {
            args,
            gpu: RefCell::new(None),
            chosen: RefCell::new(None),
        }
    }

    fn gpu(&self, cl: Ensemble) -> Result<GpuEvaluator> {
        let b = self.args;
        let shared = self.gpu.borrow().clone();
        let ctx = match shared {
            Some(ctx) => ctx,
            None => {
                let ctx = Arc::new(GpuContext::new(
                    b.adapter.as_deref(),
                    b.gpu_precision() == Precision::F64,
                )?);
                *self.gpu.borrow_mut() = Some(ctx.clone());
                ctx
            }
        };
        GpuEvaluator::on(
            ctx,
            cl,
            GpuOptions {
                precision: b.gpu_precision(),
                adapter: b.adapter.clone(),
                workgroup_size: b.workgroup_size,
                loops_per_invocation: b.loops_per_invocation,
                ..GpuOptions::default()
            },
        )
    }

    /// Builds the evaluator the `--backend` asks for, saying on stderr which one `auto` chose.
    ///
    /// `auto` takes a real GPU (discrete, integrated or virtual) when one is found; a software
    /// adapter (lavapipe, llvmpipe) is no faster than the CPU backend, so `auto` then uses
    /// `cpu`, in f64 unless `--precision f32` is given.
    pub fn make(&self, cl: Ensemble) -> Result<Box<dyn Evaluator>> {
        let b = self.args;
        let chosen = *self.chosen.borrow();
        match chosen.unwrap_or(b.backend) {
            Backend::Cpu => Ok(Box::new(CpuEvaluator::with_precision(
                cl,
                b.threads,
                b.cpu_precision(),
            )?)),
            Backend::Gpu => Ok(Box::new(self.gpu(cl)?)),
            Backend::Auto => {
                let found = list_adapters();
                let real = found.iter().any(|a| a.device_type != "Cpu")
                    && (b.gpu_precision() == Precision::F32
                        || found.iter().any(|a| a.f64 && a.device_type != "Cpu"));
                if real || b.adapter.is_some() {
                    match self.gpu(cl.clone()) {
                        Ok(e) => {
                            eprintln!("rise-pso: backend auto -> {}", e.describe());
                            *self.chosen.borrow_mut() = Some(Backend::Gpu);
                            return Ok(Box::new(e));
                        }
                        Err(err) => eprintln!("rise-pso: backend auto: {err}; using cpu"),
                    }
                }
                let e = CpuEvaluator::with_precision(cl, b.threads, b.cpu_precision())?;
                let why = if found.is_empty() {
                    "no GPU adapter found".to_string()
                } else if real {
                    "the GPU failed".to_string()
                } else {
                    format!(
                        "only software adapters found ({}); --backend gpu uses them",
                        found[0].name
                    )
                };
                eprintln!("rise-pso: backend auto -> {} ({why})", e.describe());
                *self.chosen.borrow_mut() = Some(Backend::Cpu);
                Ok(Box::new(e))
            }
        }
    }
}
