//! `rise-pso simulate`: one gain set's recorded closed loop, as CSV.

use std::path::PathBuf;

use clap::Args;

use super::args::ScenarioArgs;
use crate::config::urdf::{Setup, UrdfConfig};
use crate::error::{Error, Result};
use crate::eval::chain::ChainEvaluator;
use crate::eval::Evaluator;
use crate::files::{prepare_dir, write_atomic};
use crate::model::controller::GainValues;
use crate::ops::options::needs_uncertainty;
use crate::ops::simulate::closed_loop;
use crate::report::evaluate::metrics_line;
use crate::report::simulate::{chain_trajectory_csv, trajectory_csv};
use crate::report::{num, print_stdout};
use crate::sim::group::GainSets;
use crate::sim::simulate_recorded;

/// The flags of `rise-pso simulate`.
#[derive(Args, Debug)]
pub struct SimulateArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// The gain set KS,BETA1,ALPHA2 (another controller's: its gains, see --controller; with
    /// --per-joint, each gain once per joint, gain by gain).
    #[arg(long, value_name = "KS,B1,A2", allow_hyphen_values = true)]
    gains: GainValues,
    /// Write DIR/trajectory.csv instead of printing it.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Simulate plant K (0-based) of the uncertainty set instead of the nominal arm.
    #[arg(long, value_name = "K", allow_negative_numbers = true)]
    plant: Option<usize>,
}

/// `simulate` of a URDF robot: the columns of [`crate::report::simulate::trajectory_header`].
fn exec_urdf(a: &SimulateArgs, u: &UrdfConfig) -> Result<()> {
    let plants;
    let cl = match (a.plant, &u.uncertainty) {
        (None, _) => &u.closed_loop,
        (Some(_), None) => return Err(needs_uncertainty("--plant")),
        (Some(k), Some(_)) => {
            plants = u.ensemble()?;
            plants.loops.get(k).ok_or_else(|| {
                Error::config(format!(
                    "--plant {k}: the uncertainty set has plants 0..{}",
                    plants.plants() - 1
                ))
            })?
        }
    };
    let out_dir = a.out.as_deref().map(prepare_dir).transpose()?;
    let (samples, metrics) = if cl.controller.per_joint {
        let ev = ChainEvaluator::new(cl.clone(), Some(1))?;
        let dim = a.gains.0.len();
        ev.check_dim(dim)?;
        cl.simulate_recorded_set(GainSets::PerJoint {
            rows: &a.gains.0,
            dim,
            joints: cl.joints(),
        })?
    } else {
        cl.simulate_recorded(&a.gains.of(cl.controller.kind)?)?
    };
    let csv = chain_trajectory_csv(cl.joints(), &samples);
    eprintln!("rise-pso: mrse = {}", num(metrics.mrse));
    eprintln!("rise-pso: {}", metrics_line(&metrics));
    match out_dir {
        Some(dir) => write_atomic(&dir.join("trajectory.csv"), csv.as_bytes()),
        None => print_stdout(&csv),
    }
}

/// Simulates one gain set ([`crate::sim::simulate_recorded`]) and prints or writes its
/// trajectory as CSV.
pub fn exec(a: SimulateArgs) -> Result<()> {
    let cfg = match super::args::load_setup(&a.scenario.options())? {
        Setup::Paper(c) => *c,
        Setup::Urdf(u) => return exec_urdf(&a, &u),
    };
    let cl = closed_loop(&cfg, a.plant)?;
    let out_dir = a.out.as_deref().map(prepare_dir).transpose()?;
    let gains = a.gains.of(cfg.controller.kind)?;
    let (samples, metrics) = simulate_recorded(&cl, &gains);
    let csv = trajectory_csv(&samples);
    eprintln!("rise-pso: mrse = {}", num(metrics.mrse));
    eprintln!("rise-pso: {}", metrics_line(&metrics));
    match out_dir {
        Some(dir) => write_atomic(&dir.join("trajectory.csv"), csv.as_bytes()),
        None => print_stdout(&csv),
    }
}
