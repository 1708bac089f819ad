//! `tune`: the best gains, cost and history, as text or JSON.

use std::collections::BTreeMap;

use serde::Serialize;

use super::evaluate::metrics_line;
use super::{alpha1_label, f64_check_line, num};
use crate::config::Config;
use crate::eval::Ensemble;
use crate::model::controller::Gains;
use crate::model::controller::Kind;
use crate::model::cost::Metrics;
use crate::model::scenario::Start;
use crate::pso::{PsoResult, StopReason};

/// `tune --format json`.
#[derive(Serialize)]
pub struct TuneReport<'a> {
    /// Seed of the PSO's random stream.
    pub seed: u64,
    /// The backend as the CLI spells it: `cpu` or `gpu`.
    pub backend: &'a str,
    /// The initial state.
    pub start: Start,
    /// The scalar a of α1 = a·I: the controller's, or the tuned one.
    pub alpha1: f64,
    /// The controller's kind, when it is not the paper's RISE.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller: Option<Kind>,
    /// Best ks found (RISE).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ks: Option<f64>,
    /// Best β1 found (RISE).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub beta1: Option<f64>,
    /// Best α2 found (RISE).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub alpha2: Option<f64>,
    /// Another controller's best gains, by name (`model::controller`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gains: Option<BTreeMap<&'static str, f64>>,
    /// The best fitness (MRSE, eq. 10, or the ensemble's aggregate) on the backend.
    pub best_cost: f64,
    /// With an f32 backend: the best gains' cost on the f64 CPU reference.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub best_cost_f64: Option<f64>,
    /// The best gains' metrics on each plant (`model::cost`; absent when every evaluation
    /// diverged).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub metrics: Option<&'a [Metrics]>,
    /// Gain sets evaluated: particles × iterations run.
    pub evaluations: usize,
    /// Why the run stopped.
    pub stop: StopReason,
    /// Best cost so far after each iteration (Fig. 3).
    pub history: &'a [f64],
    /// The backend's precision: `f64` or `f32`.
    pub precision: &'a str,
    /// The device that evaluated ([`Evaluator::device`](crate::eval::Evaluator::device)).
    pub adapter: String,
    /// The crate version that produced it (`CARGO_PKG_VERSION`).
    pub version: &'a str,
    /// Every setting, after the flags.
    pub settings: &'a Config,
}

/// What is known of the best gains beyond their cost: their cost on the f64 reference (with
/// an f32 backend) and their metrics on each plant.
#[derive(Clone, Copy)]
pub struct BestChecks<'a> {
    /// With an f32 backend: the best gains' cost on the f64 CPU reference.
    pub best_cost_f64: Option<f64>,
    /// The best gains' metrics on each plant.
    pub metrics: Option<&'a [Metrics]>,
}

/// `tune`'s text: the setup (`backend` as the evaluator describes itself), the best gains `g`
/// and cost of `r` (a fitness over `ensemble`), the f64 reference's cost of `g` when there is
/// one, and the history.
pub fn text(
    cfg: &Config,
    seed: u64,
    backend: &str,
    ensemble: &Ensemble,
    g: &Gains,
    r: &PsoResult,
    best: &BestChecks,
) -> String {
    let BestChecks {
        best_cost_f64,
        metrics,
    } = *best;
    let what = if cfg.cost.is_mrse() { "MRSE" } else { "cost" };
    let cost = if cfg.uncertainty.is_some() {
        format!(
            "{} {what} over {} plants",
            ensemble.aggregate,
            ensemble.plants()
        )
    } else {
        what.to_string()
    };
    let kind = cfg.controller.kind;
    let mut s = if kind.is_rise() {
        format!(
            "backend {}, seed {}, start {}, alpha1 {}\nbest gains: ks = {}, beta1 = {}, alpha2 = {}{}\nbest cost ({cost}): {}\n",
            backend, seed, cfg.scenario.start, alpha1_label(cfg),
            num(g.ks), num(g.beta1), num(g.alpha2),
            g.alpha1.map_or(String::new(), |a1| format!(", alpha1 = {}", num(a1))),
            num(r.best_cost)
        )
    } else {
        let named: Vec<String> = kind
            .gain_names()
            .iter()
            .zip(kind.values(g))
            .map(|(n, v)| format!("{n} = {}", num(v)))
            .collect();
        format!(
            "backend {}, seed {}, start {}, controller {kind}\nbest gains: {}\nbest cost ({cost}): {}\n",
            backend,
            seed,
            cfg.scenario.start,
            named.join(", "),
            num(r.best_cost)
        )
    };
    if let Some(c) = best_cost_f64 {
        s.push_str(&f64_check_line(r.best_cost, c));
    }
    // The real arm's metrics (the paper's loop keeps its report as it was).
    if let Some(m) = metrics.filter(|_| !ensemble.first().is_paper_loop()) {
        let plant = if m.len() > 1 { " on plant 0" } else { "" };
        s.push_str(&format!("best gains{plant}: {}\n", metrics_line(&m[0])));
    }
    s.push_str("history (best cost after each iteration):\n");
    for (k, h) in r.history.iter().enumerate() {
        s.push_str(&format!("{:>6} {}\n", k + 1, num(*h)));
    }
    s
}

pub use super::robot::RobotSummary;

/// `tune --format json` of a URDF robot.
#[derive(Serialize)]
pub struct UrdfTuneReport {
    /// Seed of the PSO's random stream.
    pub seed: u64,
    /// `cpu`.
    pub backend: &'static str,
    /// `f64`.
    pub precision: &'static str,
    /// The CPU.
    pub device: String,
    /// The robot as read.
    pub robot: RobotSummary,
    /// The controller's kind.
    pub controller: Kind,
    /// The scalar a of α1 = a·I: the controller's, or the tuned one.
    pub alpha1: f64,
    /// The best gains, by name (per-joint gains: `ks_1`, ..., `alpha2_N`).
    pub gains: BTreeMap<String, f64>,
    /// The gains' names in the controller's order (the text's).
    #[serde(skip)]
    pub gain_order: Vec<String>,
    /// Their fitness; +∞ when every evaluation diverged.
    pub best_cost: f64,
    /// The best gains' cost on the f64 CPU reference, after an f32 backend's tuning.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub best_cost_f64: Option<f64>,
    /// What the fitness is over an uncertainty set, e.g. `worst MRSE over 16 plants` (absent:
    /// the nominal plant's MRSE or cost).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fitness: Option<String>,
    /// Their metrics (None when every evaluation diverged), on the first plant.
    pub metrics: Option<Metrics>,
    /// Gain sets evaluated.
    pub evaluations: usize,
    /// Why the run stopped.
    pub stop: StopReason,
    /// Best cost after each iteration.
    pub history: Vec<f64>,
    /// Why the runs diverged, when the first iteration's all did.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub warning: Option<String>,
    /// rise-pso's version.
    pub version: &'static str,
}

impl UrdfTuneReport {
    /// As text.
    pub fn text(&self, describe: &str) -> String {
        let named: Vec<String> = self
            .gain_order
            .iter()
            .map(|n| {
                format!(
                    "{n} = {}",
                    self.gains.get(n).map_or("?".to_string(), |v| num(*v))
                )
            })
            .collect();
        let mut s = format!(
            "robot '{}' ({} joints, {}), backend {describe}, seed {}, controller {}\nbest gains: {}\nbest cost{}: {}\n",
            self.robot.name,
            self.robot.joints.len(),
            self.robot.urdf,
            self.seed,
            self.controller,
            named.join(", "),
            self.fitness.as_ref().map_or(String::new(), |f| format!(" ({f})")),
            num(self.best_cost)
        );
        if let Some(m) = &self.metrics {
            let on = if self.fitness.is_some() {
                " on plant 0"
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
