//! `compare`: the controllers' table as text, `compare.json`, `compare.csv` (one row per
//! controller and run), the best runs' torque as `tau-KIND.csv`, and the figures of
//! `compare --out DIR`.

use std::path::Path;

use serde::ser::{SerializeMap, Serializer};
use serde::Serialize;

use super::figures::{self, MarkerSeries, TorqueRun, TorqueSeries};
use super::robot::RobotSummary;
use super::{json_line, num};
use crate::config::Config;
use crate::drive::kinds::{KindResult, KindSummary};
use crate::error::Result;
use crate::files::write_atomic;
use crate::model::controller::Kind;
use crate::model::cost::Metrics;
use crate::model::uncertainty::PlantSet;

/// How much of the horizon `fig-torque` shows \[s\]: the transient and enough samples of the
/// steady state that chattering shows as a band and a smooth law as a line.
pub const TORQUE_WINDOW: f64 = 2.0;

/// A gain vector as a JSON object, its names in the kind's order (`{"lambda": …, "k": …}`).
pub struct NamedGains<'a> {
    /// The names, as [`crate::drive::kinds::gain_names`] gives them (or a URDF robot's per-joint
    /// names).
    pub names: &'a [String],
    /// The values, in the same order.
    pub values: &'a [f64],
}

impl Serialize for NamedGains<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.values.len()))?;
        for (n, v) in self.names.iter().zip(self.values) {
            m.serialize_entry(n, v)?;
        }
        m.end()
    }
}

/// One run in `compare.json`.
#[derive(Serialize)]
pub struct RunReport<'a> {
    /// Index of the run, 0..R.
    pub run: usize,
    /// Its PSO seed.
    pub seed: u64,
    /// Its best gains, by name.
    pub gains: NamedGains<'a>,
    /// The fitness the PSO minimized (null: every evaluation diverged).
    #[serde(with = "crate::study::inf_as_null")]
    pub cost: f64,
    /// With an f32 backend: the best gains' fitness on the f64 CPU reference.
    #[serde(
        skip_serializing_if = "Option::is_none",
        with = "crate::study::opt_inf_as_null"
    )]
    pub cost_f64: Option<f64>,
    /// The best fitness after each iteration.
    #[serde(with = "crate::study::inf_as_null_vec")]
    pub history: &'a [f64],
    /// The best gains' metrics on the nominal arm (null: diverged).
    pub metrics: &'a Metrics,
    /// With `--test`: their metrics on each held-out plant.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub test: Option<&'a [Metrics]>,
}

/// One controller in `compare.json`.
#[derive(Serialize)]
pub struct KindReport<'a> {
    /// The controller.
    pub controller: Kind,
    /// The names of its gains.
    pub gain_names: &'a [String],
    /// Its search box.
    pub lower: &'a [f64],
    /// See `lower`.
    pub upper: &'a [f64],
    /// Medians, worsts and divergences over its runs.
    pub summary: &'a KindSummary,
    /// The best run's gains, by name.
    pub best_gains: NamedGains<'a>,
    /// Every run, by index.
    pub runs: Vec<RunReport<'a>>,
    /// Every setting its runs were tuned with.
    pub settings: &'a crate::config::Settings<Config>,
}

impl<'a> KindReport<'a> {
    /// The report of one controller's results.
    pub fn of(k: &'a KindResult) -> Self {
        let best = k.best();
        KindReport {
            controller: k.kind,
            gain_names: &k.gain_names,
            lower: &k.settings.config.pso.lower,
            upper: &k.settings.config.pso.upper,
            summary: &k.summary,
            best_gains: NamedGains {
                names: &k.gain_names,
                values: &best.gains,
            },
            runs: k
                .runs
                .iter()
                .map(|r| RunReport {
                    run: r.run,
                    seed: r.seed,
                    gains: NamedGains {
                        names: &k.gain_names,
                        values: &r.gains,
                    },
                    cost: r.cost,
                    cost_f64: r.cost_f64,
                    history: &r.history,
                    metrics: &r.nominal,
                    test: r.test.as_deref(),
                })
                .collect(),
            settings: &k.settings,
        }
    }
}

/// `compare --format json`, and `compare.json`: nothing in it depends on when it ran.
#[derive(Serialize)]
pub struct CompareReport<'a> {
    /// The crate version that produced it (`CARGO_PKG_VERSION`).
    pub version: &'a str,
    /// The backend as the CLI spells it: `cpu` or `gpu`.
    pub backend: &'a str,
    /// The backend's precision: `f64` or `f32`.
    pub precision: &'a str,
    /// The device that evaluated ([`Evaluator::device`](crate::eval::Evaluator::device)).
    pub adapter: String,
    /// Runs per controller.
    pub runs: usize,
    /// The first seed: the runs use S..S+R-1, every controller the same.
    pub seed: u64,
    /// The plants the PSO's fitness is taken over (1: the nominal arm).
    pub train_plants: usize,
    /// The controllers, in the order compared.
    pub controllers: Vec<Kind>,
    /// The held-out plants, with `--test`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub test_set: Option<&'a PlantSet>,
    /// Each controller's box, runs and summary.
    pub kinds: Vec<KindReport<'a>>,
    /// The robot: a URDF robot as read, or the paper's arm.
    pub robot: &'a RobotSummary,
}

/// A number with four significant digits: fixed from 0.01 to 1e5, else in e-notation; `inf`.
fn sig4(x: f64) -> String {
    if !x.is_finite() {
        return "inf".to_string();
    }
    let a = x.abs();
    if a == 0.0 {
        return "0".to_string();
    }
    if (1e-2..1e5).contains(&a) {
        let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
        return format!("{x:.decimals$}");
    }
    format!("{x:.3e}")
}

/// An MRSE as text: four significant digits in e-notation, `inf`.
fn e4(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.4e}")
    } else {
        "inf".to_string()
    }
}

/// The setup in one line: the backend, the task, the real arm's features, what the PSO
/// minimized over, the seeds and the PSO's size.
fn setup_line(rep: &CompareReport, describe: &str) -> String {
    let s = &rep.kinds[0].settings.config;
    let mut t = format!(
        "compare: {describe}; start {}, horizon {} s, dt {} s",
        s.scenario.start,
        num(s.scenario.horizon),
        num(s.scenario.dt)
    );
    let c = &s.controller;
    match c.sample_period {
        Some(ts) => t.push_str(&format!(", controller sampled every {} s", num(ts))),
        None => t.push_str(", continuous control"),
    }
    if let Some(l) = c.torque_limit {
        let l: Vec<String> = l.iter().map(|v| num(*v)).collect();
        t.push_str(&format!(", torque limit [{}] N m", l.join(", ")));
    }
    if s.scenario.noise.is_some() {
        t.push_str(", sensor noise");
    }
    if !s.cost.is_mrse() {
        t.push_str(&format!(
            ", cost = {} mrse + {} rms_tau + {} tv_tau",
            num(s.cost.mrse),
            num(s.cost.rms_tau),
            num(s.cost.tv_tau)
        ));
    }
    match &s.uncertainty {
        Some(u) => t.push_str(&format!(
            "; tuned on {} plants ({})",
            rep.train_plants, u.aggregate
        )),
        None => t.push_str("; tuned on the nominal arm"),
    }
    t.push_str(&format!(
        "; seeds {}..{}, {} particles x {} iterations\n",
        rep.seed,
        rep.seed + rep.runs as u64 - 1,
        s.pso.particles,
        s.pso.iterations
    ));
    t
}

/// The comparison as text: the setup, one row per controller (its runs' best gains on the
/// nominal arm: medians over the runs, the worst MRSE, the divergences), with `--test` one row
/// per controller on the held-out plants, and each controller's best run's gains.
pub fn text(rep: &CompareReport, describe: &str) -> String {
    let mut t = rep.robot.headline();
    t.push_str(&setup_line(rep, describe));
    t.push_str(&format!(
        "each run's best gains on the nominal arm: medians over the {} runs (mrse worst: the largest)\n",
        rep.runs
    ));
    t.push_str(&format!(
        "{:<10} {:>12} {:>12} {:>15} {:>14} {:>15} {:>12} {:>9}\n",
        "controller",
        "mrse median",
        "mrse worst",
        "tv_tau [N m/s]",
        "rms_tau [N m]",
        "peak_tau [N m]",
        "max_e [rad]",
        "diverged"
    ));
    for k in &rep.kinds {
        let s = k.summary;
        t.push_str(&format!(
            "{:<10} {:>12} {:>12} {:>15} {:>14} {:>15} {:>12} {:>9}\n",
            k.controller.name(),
            e4(s.mrse_median),
            e4(s.mrse_worst),
            sig4(s.tv_tau_median),
            sig4(s.rms_tau_median),
            sig4(s.peak_tau_median),
            sig4(s.max_e_median),
            format!("{}/{}", s.diverged, s.runs)
        ));
    }
    if let Some(h0) = rep.kinds[0].summary.test.as_ref() {
        t.push_str(&format!(
            "on {} held-out plants: each run's mean MRSE over the plants (median over the runs), the worst (run, plant) pair\n",
            h0.plants
        ));
        t.push_str(&format!(
            "{:<10} {:>14} {:>12} {:>15}\n",
            "controller", "mean (median)", "worst", "diverged pairs"
        ));
        for k in &rep.kinds {
            if let Some(h) = &k.summary.test {
                t.push_str(&format!(
                    "{:<10} {:>14} {:>12} {:>15}\n",
                    k.controller.name(),
                    e4(h.mrse_median),
                    e4(h.mrse_worst),
                    format!("{}/{}", h.diverged, h.pairs)
                ));
            }
        }
    }
    t.push_str("best run of each controller (lowest tuned cost):\n");
    for k in &rep.kinds {
        let s = k.summary;
        let b = &k.runs[s.best_run];
        let g: Vec<String> = b
            .gains
            .names
            .iter()
            .zip(b.gains.values)
            .map(|(n, v)| format!("{n} = {v:.4}"))
            .collect();
        t.push_str(&format!(
            "{:<10} run {} (seed {}), cost {}: {}\n",
            k.controller.name(),
            b.run,
            b.seed,
            e4(b.cost),
            g.join(", ")
        ));
    }
    t
}

/// `compare.csv`: one row per controller and run: its seed, its gains (one column per gain
/// name of the controllers compared, empty where a controller has no such gain), the tuned
/// cost, the metrics on the nominal arm, and with `--test` the mean and worst held-out MRSE
/// and the diverged held-out plants.
pub fn csv(rep: &CompareReport) -> String {
    let mut columns: Vec<&str> = Vec::new();
    for k in &rep.kinds {
        for n in k.gain_names {
            if !columns.contains(&n.as_str()) {
                columns.push(n);
            }
        }
    }
    let tested = rep.test_set.is_some();
    let mut t = format!(
        "controller,run,seed,{},cost,{}",
        columns.join(","),
        Metrics::NAMES.join(",")
    );
    if tested {
        t.push_str(",test_mrse_mean,test_mrse_worst,test_diverged");
    }
    t.push('\n');
    for k in &rep.kinds {
        for r in &k.runs {
            let gains: Vec<String> = columns
                .iter()
                .map(|c| {
                    r.gains
                        .names
                        .iter()
                        .position(|n| n == c)
                        .map_or(String::new(), |i| num(r.gains.values[i]))
                })
                .collect();
            let metrics: Vec<String> = r.metrics.values().iter().map(|v| num(*v)).collect();
            t.push_str(&format!(
                "{},{},{},{},{},{}",
                k.controller.name(),
                r.run,
                r.seed,
                gains.join(","),
                num(r.cost),
                metrics.join(",")
            ));
            if let Some(test) = r.test {
                let diverged = test.iter().filter(|m| !m.finite()).count();
                let (mean, worst) = if diverged > 0 {
                    (f64::INFINITY, f64::INFINITY)
                } else {
                    (
                        test.iter().map(|m| m.mrse).sum::<f64>() / test.len() as f64,
                        test.iter().map(|m| m.mrse).fold(0.0, f64::max),
                    )
                };
                t.push_str(&format!(",{},{},{diverged}", num(mean), num(worst)));
            }
            t.push('\n');
        }
    }
    t
}

/// A recorded run's torque as CSV: t, τ1, .., τN per sample.
pub fn tau_csv(run: &TorqueRun) -> String {
    let head: Vec<String> = (1..=run.joints()).map(|j| format!("tau_{j}")).collect();
    let mut t = format!("t,{}\n", head.join(","));
    for (time, tau) in run.t.iter().zip(&run.tau) {
        let v: Vec<String> = tau.iter().map(|x| num(*x)).collect();
        t.push_str(&format!("{},{}\n", num(*time), v.join(",")));
    }
    t
}

/// `compare --out DIR`: compare.json, compare.csv, compare.txt (`text`), `tau-KIND.csv` of each
/// controller's best run (`trajectories`, in the order of `rep.kinds`), fig-torque.{svg,png}
/// (their τ(t) over the first [`TORQUE_WINDOW`] s) and fig-mrse-tv.{svg,png} (every run's
/// MRSE against its chattering index).
pub fn write_outputs(
    dir: &Path,
    rep: &CompareReport,
    text: &str,
    trajectories: &[TorqueRun],
) -> Result<()> {
    write_atomic(&dir.join("compare.json"), json_line(rep)?.as_bytes())?;
    write_atomic(&dir.join("compare.csv"), csv(rep).as_bytes())?;
    write_atomic(&dir.join("compare.txt"), text.as_bytes())?;
    for (k, samples) in rep.kinds.iter().zip(trajectories) {
        write_atomic(
            &dir.join(format!("tau-{}.csv", k.controller.name())),
            tau_csv(samples).as_bytes(),
        )?;
    }
    let s = &rep.kinds[0].settings.config;
    let arm = arm_label(s);
    let window = TORQUE_WINDOW.min(s.scenario.horizon);
    let series: Vec<TorqueSeries> = rep
        .kinds
        .iter()
        .zip(trajectories)
        .map(|(k, run)| TorqueSeries {
            label: k.controller.name().to_string(),
            run,
        })
        .collect();
    figures::fig_torque(
        &dir.join("fig-torque"),
        &format!(
            "τ(t) of each controller's best gains, first {} s ({arm}, start {})",
            num(window),
            s.scenario.start
        ),
        &series,
        window,
    )?;
    let markers: Vec<MarkerSeries> = rep
        .kinds
        .iter()
        .map(|k| MarkerSeries {
            label: k.controller.name().to_string(),
            points: k
                .runs
                .iter()
                .map(|r| (r.metrics.tv_tau, r.metrics.mrse))
                .collect(),
        })
        .collect();
    figures::fig_mrse_tv(
        &dir.join("fig-mrse-tv"),
        &format!(
            "MRSE against tv_tau of each run's best gains ({arm}, start {})",
            s.scenario.start
        ),
        &markers,
    )
}

/// The arm in a few words for a figure's title.
fn arm_label(s: &Config) -> String {
    let c = &s.controller;
    let mut parts = Vec::new();
    match c.sample_period {
        Some(ts) => parts.push(format!("sampled every {} ms", num(ts * 1e3))),
        None => parts.push("continuous".to_string()),
    }
    if let Some(l) = c.torque_limit {
        parts.push(format!("{} N m", num(l[0])));
    }
    if s.scenario.noise.is_some() {
        parts.push("noise".to_string());
    }
    parts.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn four_significant_digits() {
        assert_eq!(sig4(345.234), "345.2");
        assert_eq!(sig4(0.012346), "0.01235");
        assert_eq!(sig4(12345.6), "12346");
        assert_eq!(sig4(123456.0), "1.235e5");
        assert_eq!(sig4(1e-3), "1.000e-3");
        assert_eq!(sig4(f64::INFINITY), "inf");
        assert_eq!(sig4(0.0), "0");
    }

    #[test]
    fn named_gains_keep_the_kinds_order() {
        use crate::drive::kinds::gain_names;
        let v = [30.0, 25.0, 29.5, 0.001];
        let names: Vec<String> = gain_names(Kind::SmcSat, v.len())
            .iter()
            .map(|n| n.to_string())
            .collect();
        let j = serde_json::to_string(&NamedGains {
            names: &names,
            values: &v,
        })
        .unwrap();
        assert_eq!(j, r#"{"lambda":30.0,"k":25.0,"eta":29.5,"phi":0.001}"#);
    }
}
