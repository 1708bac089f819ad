//! `rise-pso robot`: what rise-pso reads from a URDF or MJCF file (chain, masses, limits, the torque
//! limits and task it would run), and with `--states` the dynamics it computes there:
//! M(q) + diag(a), h(q, q̇) and q̈, to check against another library.

use std::path::PathBuf;

use clap::Args;
use serde::Deserialize;

use super::args::{Format, ScenarioArgs};
use crate::error::{Error, Result};
use crate::report::robot::{RobotReport, RobotSummary, StateDynamics};
use crate::report::{json_line, print_stdout};

/// The flags of `rise-pso robot`.
#[derive(Args, Debug)]
pub struct RobotArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// JSON file {"states": [{"q": [...], "qdot": [...], "tau": [...]}, ...]}: print the
    /// dynamics at each state.
    #[arg(long, value_name = "FILE")]
    states: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct States {
    states: Vec<State>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct State {
    q: Vec<f64>,
    qdot: Vec<f64>,
    tau: Vec<f64>,
}

/// Prints the robot, and its dynamics at the states of `--states`.
pub fn exec(a: RobotArgs) -> Result<()> {
    let setup = super::args::load_setup(&a.scenario.options())?;
    let u = setup.chain("robot")?;
    let cl = &u.closed_loop;
    let states = match &a.states {
        None => Vec::new(),
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| Error::io("cannot read the states", path, e))?;
            let s: States = serde_json::from_str(&text)
                .map_err(|e| Error::input(format!("{}: {e}", path.display())))?;
            s.states
                .into_iter()
                .map(|s| {
                    let at = cl.dynamics_at(&s.q, &s.qdot, &s.tau)?;
                    Ok(StateDynamics {
                        q: s.q,
                        qdot: s.qdot,
                        tau: s.tau,
                        at,
                    })
                })
                .collect::<Result<Vec<_>>>()
                .map_err(|e| Error::input(format!("{}: {e}", path.display())))?
        }
    };
    let report = RobotReport {
        n: cl.joints(),
        joints: cl.model.joint_names(),
        robot: RobotSummary::of(u),
        states,
        warning: cl
            .controller
            .kind
            .is_rise()
            .then(|| cl.stiffness_warning(Some(u.base.pso.upper[0])))
            .flatten(),
    };
    match a.format {
        Format::Json => print_stdout(&json_line(&report)?),
        Format::Text => {
            let mut s = report.robot.text();
            for st in &report.states {
                s.push_str(&format!(
                    "q {:?}\n  qddot {:?}\n  bias {:?}\n",
                    st.q, st.at.qddot, st.at.bias
                ));
            }
            if let Some(w) = &report.warning {
                s.push_str(&format!("warning: {w}\n"));
            }
            print_stdout(&s)
        }
    }
}
