//! `study` and `merge`: a study's record, its summary as text or JSON, a sweep's table, and
//! the files of `--out DIR`.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use super::figures::{self, HistorySeries};
use super::robot::RobotSummary;
use super::{json_line, num};
use crate::config::Config;
use crate::error::Result;
use crate::files::write_atomic;
use crate::model::cost::Metrics;
use crate::study::{RunResult, Summary};

/// `DIR/study.json`: what produced a study's runs.
#[derive(Serialize)]
pub struct StudyRecord<'a> {
    /// The crate version that produced it (`CARGO_PKG_VERSION`).
    pub version: &'a str,
    /// The fingerprint of every setting that shapes the result; a resume checks it.
    pub fingerprint: &'a str,
    /// R, the number of runs.
    pub runs: usize,
    /// S, the first seed: the runs use S..S+R-1.
    pub seed: u64,
    /// The backend as the CLI spells it: `cpu` or `gpu`.
    pub backend: &'a str,
    /// The backend's precision: `f64` or `f32`.
    pub precision: &'a str,
    /// The device that evaluated ([`Evaluator::device`](crate::eval::Evaluator::device)).
    pub adapter: String,
    /// `I/N` for a shard of the study (absent for the whole study).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shard: Option<String>,
    /// Every setting, after the flags.
    pub settings: crate::config::Settings<Config>,
    /// The robot: a URDF robot as read, or the paper's arm.
    pub robot: &'a RobotSummary,
    /// The gains' names when the kind's alone do not say them (per-joint gains).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gain_names: Option<&'a [String]>,
}

/// One grid point of `study --sweep --format json`.
#[derive(Serialize)]
pub struct SweepPoint<'a> {
    /// The swept keys and their values at this point.
    pub point: BTreeMap<&'a str, &'a str>,
    /// The summary of the point's runs.
    pub summary: &'a Summary,
}

/// A cost in the summaries, `inf` for a diverged one.
fn opt(x: Option<f64>) -> String {
    x.map_or("inf".to_string(), |v| format!("{v:.6e}"))
}

fn finite_opt(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// A study's summary as text: one row per run, the statistics, the per-iteration quantiles.
pub fn summary_text(s: &Summary) -> String {
    if let Some(names) = &s.gain_names {
        return summary_text_of(s, names);
    }
    if let Some(kind) = s.controller {
        let names: Vec<String> = kind.gain_names().iter().map(|n| n.to_string()).collect();
        return summary_text_of(s, &names);
    }
    // With an f32 backend, each run's best gains on the f64 reference too.
    let checked = s.results.iter().any(|r| r.best_cost_f64.is_some());
    let mut t = format!(
        "{:>6} {:>8} {:>10} {:>10} {:>10} {:>14} {:>8}{}\n",
        "run",
        "seed",
        "ks",
        "beta1",
        "alpha2",
        "best cost",
        "1% iter",
        if checked { "  f64 reference" } else { "" }
    );
    for (r, k) in s.results.iter().zip(&s.iterations_to_1pct) {
        let f64_cost = r
            .best_cost_f64
            .map_or(String::new(), |c| format!(" {:>14}", opt(finite_opt(c))));
        t.push_str(&format!(
            "{:>6} {:>8} {:>10.4} {:>10.4} {:>10.4} {:>14} {:>8}{f64_cost}\n",
            r.run,
            r.seed,
            r.best[0],
            r.best[1],
            r.best[2],
            opt(finite_opt(r.best_cost)),
            k
        ));
    }
    t.push_str(&summary_tail(s));
    t
}

/// [`summary_text`] of another controller than RISE, or of per-joint gains: the gains under
/// their names.
fn summary_text_of(s: &Summary, names: &[String]) -> String {
    let checked = s.results.iter().any(|r| r.best_cost_f64.is_some());
    let mut t = format!("{:>6} {:>8}", "run", "seed");
    for n in names {
        t.push_str(&format!(" {n:>10}"));
    }
    t.push_str(&format!(
        " {:>14} {:>8}{}\n",
        "best cost",
        "1% iter",
        if checked { "  f64 reference" } else { "" }
    ));
    for (r, k) in s.results.iter().zip(&s.iterations_to_1pct) {
        t.push_str(&format!("{:>6} {:>8}", r.run, r.seed));
        for v in &r.best {
            t.push_str(&format!(" {v:>10.4}"));
        }
        let f64_cost = r
            .best_cost_f64
            .map_or(String::new(), |c| format!(" {:>14}", opt(finite_opt(c))));
        t.push_str(&format!(
            " {:>14} {:>8}{f64_cost}\n",
            opt(finite_opt(r.best_cost)),
            k
        ));
    }
    t.push_str(&summary_tail(s));
    t
}

/// The statistics, the best run's metrics and the per-iteration quantiles.
fn summary_tail(s: &Summary) -> String {
    let mut t = String::new();
    t.push_str(&format!(
        "\n{} runs ({} diverged): best {}, median {}, mean {}, worst {}, std {}\n",
        s.runs,
        s.diverged,
        opt(s.best),
        opt(s.median),
        opt(s.mean),
        opt(s.worst),
        opt(s.std)
    ));
    if let Some((r, m)) = best_metrics(s) {
        let plant = if r.metrics.as_ref().is_some_and(|m| m.len() > 1) {
            " on plant 0"
        } else {
            ""
        };
        t.push_str(&format!(
            "best run {}{plant}: {}\n",
            r.run,
            super::evaluate::metrics_line(m)
        ));
    }
    if let (Some(of), Some(missing)) = (s.of, &s.missing) {
        t.push_str(&format!(
            "partial: {} of the study's {of} runs; missing {}\n",
            s.runs,
            crate::study::index_list(missing)
        ));
    }
    t.push_str("iteration  median      q10         q90\n");
    for k in 0..s.median_history.len() {
        t.push_str(&format!(
            "{:>9}  {}  {}  {}\n",
            k + 1,
            opt(s.median_history[k]),
            opt(s.q10_history[k]),
            opt(s.q90_history[k])
        ));
    }
    t
}

/// The name of a grid point's directory: `KEY=V_KEY=V…`.
pub fn point_dir_name(labels: &[(String, String)]) -> String {
    labels
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect::<Vec<_>>()
        .join("_")
}

/// A sweep's summaries, one JSON object per grid point.
pub fn sweep_json(summaries: &[(&[(String, String)], Summary)]) -> Result<String> {
    let pts: Vec<SweepPoint> = summaries
        .iter()
        .map(|(l, s)| SweepPoint {
            point: l.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect(),
            summary: s,
        })
        .collect();
    json_line(&pts)
}

/// A sweep's summaries as text, one row per grid point.
pub fn sweep_text(summaries: &[(&[(String, String)], Summary)]) -> String {
    let mut t = format!(
        "{:<32} {:>6} {:>14} {:>14} {:>14} {:>14} {:>9}\n",
        "point", "runs", "best", "median", "worst", "std", "diverged"
    );
    for (l, s) in summaries {
        let name = l
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(" ");
        t.push_str(&format!(
            "{:<32} {:>6} {:>14} {:>14} {:>14} {:>14} {:>9}\n",
            name,
            s.runs,
            opt(s.best),
            opt(s.median),
            opt(s.worst),
            opt(s.std),
            s.diverged
        ));
    }
    t
}

/// The run with the lowest final cost and its metrics on plant 0, if any run did not diverge.
fn best_metrics(s: &Summary) -> Option<(&RunResult, &Metrics)> {
    s.results
        .iter()
        .filter(|r| r.best_cost.is_finite())
        .min_by(|a, b| a.best_cost.total_cmp(&b.best_cost))
        .and_then(|r| r.metrics.as_ref().and_then(|m| m.first()).map(|m| (r, m)))
}

/// A sweep's trade-off: per grid point, the metrics of its best run's gains (named `names`) on
/// plant 0, as `tradeoff.csv` and `fig-tradeoff` (MRSE against tv_tau, the chattering index).
pub fn write_tradeoff(
    dir: &Path,
    names: &[String],
    summaries: &[(&[(String, String)], Summary)],
) -> Result<()> {
    let mut csv = format!("point,run,{},cost,", names.join(","));
    csv.push_str(&Metrics::NAMES.join(","));
    csv.push('\n');
    let mut points = Vec::new();
    for (l, s) in summaries {
        let name = point_dir_name(l);
        let Some((r, m)) = best_metrics(s) else {
            let gaps = ",".repeat(names.len());
            csv.push_str(&format!("{name},,{gaps},inf,inf,inf,inf,inf,inf\n"));
            continue;
        };
        let gains: Vec<String> = (0..names.len())
            .map(|i| r.best.get(i).map_or(String::new(), |x| num(*x)))
            .collect();
        csv.push_str(&format!(
            "{name},{},{},{},{}\n",
            r.run,
            gains.join(","),
            num(r.best_cost),
            m.values().map(num).join(",")
        ));
        points.push(figures::TradeoffPoint {
            label: l
                .iter()
                .map(|(k, v)| format!("{k}={v}"))
                .collect::<Vec<_>>()
                .join(" "),
            mrse: m.mrse,
            tv_tau: m.tv_tau,
        });
    }
    write_atomic(&dir.join("tradeoff.csv"), csv.as_bytes())?;
    figures::fig_tradeoff(
        &dir.join("fig-tradeoff"),
        "Tracking against chattering: each sweep point's best gains",
        &points,
    )
}

/// summary.json, the per-iteration CSV and Fig. 3 with the 10–90 % band.
pub fn write_outputs(dir: &Path, s: &Summary) -> Result<()> {
    write_atomic(&dir.join("summary.json"), json_line(s)?.as_bytes())?;
    let fill =
        |v: &[Option<f64>]| -> Vec<f64> { v.iter().map(|x| x.unwrap_or(f64::INFINITY)).collect() };
    let (median, q10, q90) = (
        fill(&s.median_history),
        fill(&s.q10_history),
        fill(&s.q90_history),
    );
    let mut csv = String::from("iteration,median,q10,q90\n");
    for k in 0..median.len() {
        csv.push_str(&format!(
            "{},{},{},{}\n",
            k + 1,
            num(median[k]),
            num(q10[k]),
            num(q90[k])
        ));
    }
    write_atomic(&dir.join("study-history.csv"), csv.as_bytes())?;
    figures::fig3_history(
        &dir.join("fig3-study"),
        &format!(
            "Fig. 3 over {} runs: median best cost and 10–90 % band",
            s.runs
        ),
        &[HistorySeries {
            label: "median",
            values: &median,
            band: Some((&q10, &q90)),
        }],
    )
}
