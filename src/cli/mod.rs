//! The command line: parse (clap), build the validated setup, call the library, hand the
//! result to [`crate::report`]. One module per subcommand, each with its flags and its `exec`;
//! the flag groups they share are in [`args`].

use clap::{Parser, Subcommand};

use crate::error::Result;

pub mod args;
pub mod bench;
pub mod compare;
pub mod config;
pub mod devices;
pub mod evaluate;
pub mod export;
pub mod merge;
pub mod paper;
pub mod robot;
pub mod robust;
pub mod simulate;
pub mod study;
pub mod tune;

pub use args::BackendArgs;

/// The parsed command line: the global flags and one subcommand.
#[derive(Parser, Debug)]
#[command(
    name = "rise-pso",
    version,
    about = "Tune a robot arm's controller (RISE, PD, sliding modes) by particle swarm optimization: the paper's 3-DOF arm or any serial arm from a URDF"
)]
pub struct Cli {
    /// No progress bars on stderr (they are also hidden when stderr is not a terminal).
    #[arg(long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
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
    /// Write a tune result's gains where they run: a ros2_control parameter file, the robot's
    /// MJCF, or a C header of the sampled law.
    Export(export::ExportArgs),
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
        Command::Export(a) => export::exec(a),
    }
}
