//! `tune`: the best gains, cost and history, as text or JSON; one shape for every robot.

use serde::Serialize;

use super::evaluate::metrics_line;
use super::{f64_check_line, num, GainMap};
use crate::config::Config;
use crate::model::controller::Kind;
use crate::model::cost::Metrics;
use crate::model::scenario::Start;
use crate::pso::StopReason;

pub use super::robot::RobotSummary;

/// `tune --format json`, the paper's arm or a URDF robot alike.
#[derive(Serialize)]
pub struct TuneReport {
    /// Seed of the PSO's random stream.
    pub seed: u64,
    /// The backend as the CLI spells it: `cpu` or `gpu`.
    pub backend: &'static str,
    /// The backend's precision: `f64` or `f32`.
    pub precision: &'static str,
    /// The device that evaluated ([`Evaluator::device`](crate::eval::Evaluator::device)).
    pub device: String,
    /// The robot tuned.
    pub robot: RobotSummary,
    /// The controller's kind.
    pub controller: Kind,
    /// The initial state.
    pub start: Start,
    /// The scalar a of α1 = a·I: the controller's, or the tuned one.
    pub alpha1: f64,
    /// The best gains by name, in the law's order (`ks`, `beta1`, `alpha2` (, `alpha1`); per
    /// joint `ks_1`, ..., `alpha2_N`; another law's names from `model::controller`).
    pub gains: GainMap,
    /// Their fitness (MRSE, eq. 10, or the `[cost]`, or the aggregate over an uncertainty
    /// set) on the backend; null (+∞) when every evaluation diverged.
    pub best_cost: f64,
    /// With an f32 backend: the best gains' cost on the f64 CPU reference.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub best_cost_f64: Option<f64>,
    /// What the fitness is over an uncertainty set, e.g. `worst MRSE over 16 plants` (absent:
    /// the nominal plant's MRSE or cost).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fitness: Option<String>,
    /// The best gains' metrics (`model::cost`) on the nominal plant, or with an uncertainty
    /// set on its plant 0 (the nominal plant with `include_nominal`); null when every
    /// evaluation diverged.
    pub metrics: Option<Metrics>,
    /// With an uncertainty set: the best gains' metrics on each of its plants (absent when
    /// every evaluation diverged).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub metrics_per_plant: Option<Vec<Metrics>>,
    /// Gain sets evaluated: particles × iterations run.
    pub evaluations: usize,
    /// Why the run stopped.
    pub stop: StopReason,
    /// Best cost so far after each iteration (Fig. 3).
    pub history: Vec<f64>,
    /// Why the runs diverged, when the first iteration's all did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub warning: Option<String>,
    /// The crate version that produced it (`CARGO_PKG_VERSION`).
    pub version: &'static str,
    /// Every setting, after the flags (a URDF robot's: the sections read as for the paper's
    /// arm; the robot itself is `robot`).
    pub settings: crate::config::Settings<Config>,
    /// α1 as the text says it: its value, `tuned in [LO, HI]`, or `unused (...)`.
    #[serde(skip)]
    pub alpha1_label: String,
}

impl TuneReport {
    /// The fitness's name in the text: `MRSE`, `cost`, or `fitness`.
    fn fitness_text(&self) -> String {
        match &self.fitness {
            Some(f) => f.clone(),
            None if self.settings.config.cost.is_mrse() => "MRSE".to_string(),
            None => "cost".to_string(),
        }
    }

    /// As text; `describe` is the evaluator as it describes itself.
    pub fn text(&self, describe: &str) -> String {
        let named: Vec<String> = self
            .gains
            .0
            .iter()
            .map(|(n, v)| format!("{n} = {}", num(*v)))
            .collect();
        let mut s = format!(
            "robot '{}' ({} joints, {}), backend {describe}, seed {}, start {}, controller {}, alpha1 {}\nbest gains: {}\nbest cost ({}): {}\n",
            self.robot.name,
            self.robot.joints.len(),
            self.robot.source(),
            self.seed,
            self.start,
            self.controller,
            self.alpha1_label,
            named.join(", "),
            self.fitness_text(),
            num(self.best_cost)
        );
        if let Some(c) = self.best_cost_f64 {
            s.push_str(&f64_check_line(self.best_cost, c));
        }
        if let Some(m) = &self.metrics {
            let on = if self.metrics_per_plant.is_some() {
                " on the nominal plant"
            } else {
                ""
            };
            s.push_str(&format!("best gains{on}: {}\n", metrics_line(m)));
        }
        if let Some(w) = &self.warning {
            s.push_str(&format!("warning: {w}\n"));
        }
        s.push_str("history (best cost after each iteration):\n");
        for (k, h) in self.history.iter().enumerate() {
            s.push_str(&format!("{:>6} {}\n", k + 1, num(*h)));
        }
        s
    }
}
