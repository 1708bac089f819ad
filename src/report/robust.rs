//! `robust`: the comparison as text or JSON, and the files of `robust --out DIR`.

use std::path::Path;

use serde::Serialize;

use super::figures::{self, CdfSeries};
use super::{alpha1_label, json_line, num};
use crate::config::Config;
use crate::drive::nominal_robust::{Method, TestedGains};
use crate::error::Result;
use crate::files::write_atomic;
use crate::model::uncertainty::PlantSet;
use crate::report::robot::RobotSummary;

/// `robust --format json`, and robust.json.
#[derive(Serialize)]
pub struct RobustReport<'a> {
    /// The crate version that produced it (`CARGO_PKG_VERSION`).
    pub version: &'a str,
    /// The robot: a URDF robot as read, or the paper's arm.
    pub robot: &'a RobotSummary,
    /// The backend as the CLI spells it: `cpu` or `gpu`.
    pub backend: &'a str,
    /// The backend's precision: `f64` or `f32`.
    pub precision: &'a str,
    /// The device that evaluated ([`Evaluator::device`](crate::eval::Evaluator::device)).
    pub adapter: String,
    /// The PSO seeds, each tuned both ways.
    pub seeds: Vec<u64>,
    /// Plants in the training set.
    pub train_plants: usize,
    /// Plants in the held-out test set.
    pub test_plants: usize,
    /// The training set's fitness over its plants, e.g. `mean` or `mean+2std`.
    pub aggregate: String,
    /// Every setting, the training set included.
    pub settings: &'a crate::config::Settings<Config>,
    /// The held-out plants.
    pub test_set: &'a PlantSet,
    /// Nominal-tuned, robust-tuned and (when given) the reference gains, on the test set.
    pub methods: &'a [Method],
    /// The names of a gain set's values (heldout.csv's columns).
    #[serde(skip)]
    pub gain_names: Vec<String>,
}

/// The setup, one row per method (medians over its runs), and the seed-by-seed count of the
/// second method's wins.
pub fn text(rep: &RobustReport) -> String {
    let opt = |x: f64| {
        if x.is_finite() {
            format!("{x:.4e}")
        } else {
            "inf".to_string()
        }
    };
    let s = &rep.settings.config;
    let mut t = rep.robot.headline();
    t.push_str(&format!(
        "backend {} ({}), start {}, alpha1 {}, horizon {} s; seeds {}..{}; training: {} plants, fitness {}; held out: {} plants\n",
        rep.backend, rep.adapter, s.scenario.start, alpha1_label(s),
        num(s.scenario.horizon),
        rep.seeds[0], rep.seeds[rep.seeds.len() - 1], rep.train_plants, rep.aggregate, rep.test_plants
    ));
    t.push_str("medians over the runs of each run's figure on the held-out plants:\n");
    t.push_str(&format!(
        "{:<28} {:>5} {:>12} {:>12} {:>12} {:>12} {:>10}\n",
        "method", "runs", "nominal", "mean", "p90", "worst", "diverged"
    ));
    for m in rep.methods {
        let u = &m.summary;
        t.push_str(&format!(
            "{:<28} {:>5} {:>12} {:>12} {:>12} {:>12} {:>10}\n",
            m.name,
            m.runs.len(),
            opt(u.nominal_mrse),
            opt(u.test_mean),
            opt(u.test_p90),
            opt(u.test_worst),
            format!("{}/{}", u.test_diverged, u.test_pairs)
        ));
    }
    // Seed by seed: which tuning has the smaller worst held-out MRSE.
    if rep.methods.len() >= 2 {
        let (a, b) = (&rep.methods[0], &rep.methods[1]);
        let worst = |r: &TestedGains| r.test.iter().copied().fold(0.0, f64::max);
        let wins = a
            .runs
            .iter()
            .zip(&b.runs)
            .filter(|(x, y)| worst(y) < worst(x))
            .count();
        t.push_str(&format!(
            "same seed, smaller worst held-out MRSE: {} in {wins} of {} seeds\n",
            b.name,
            a.runs.len()
        ));
    }
    t
}

/// heldout.csv: one row per method, run and held-out plant; the gains named `names`.
pub fn heldout_csv(methods: &[Method], names: &[String]) -> String {
    let dim = names.len();
    let mut csv = format!("method,seed,{},plant,mrse\n", names.join(","));
    for m in methods {
        for r in &m.runs {
            let seed = r.seed.map_or(String::new(), |s| s.to_string());
            let g: Vec<String> = r.gains.iter().take(dim).map(|x| num(*x)).collect();
            for (k, c) in r.test.iter().enumerate() {
                csv.push_str(&format!(
                    "{},{seed},{},{k},{}\n",
                    m.name,
                    g.join(","),
                    num(*c)
                ));
            }
        }
    }
    csv
}

/// `robust --out DIR`: heldout.csv, robust.json, robust.txt (`text`) and the figure
/// heldout-cdf.{svg,png}.
pub fn write_outputs(dir: &Path, rep: &RobustReport, text: &str) -> Result<()> {
    let cfg = &rep.settings.config;
    let methods = rep.methods;
    let csv = heldout_csv(methods, &rep.gain_names);
    write_atomic(&dir.join("heldout.csv"), csv.as_bytes())?;
    write_atomic(&dir.join("robust.json"), json_line(rep)?.as_bytes())?;
    write_atomic(&dir.join("robust.txt"), text.as_bytes())?;
    let pooled: Vec<Vec<f64>> = methods
        .iter()
        .map(|m| m.runs.iter().flat_map(|r| r.test.iter().copied()).collect())
        .collect();
    let series: Vec<CdfSeries> = methods
        .iter()
        .zip(&pooled)
        .map(|(m, v)| CdfSeries {
            label: m.name.clone(),
            values: v,
        })
        .collect();
    figures::fig_heldout_cdf(
        &dir.join("heldout-cdf"),
        &format!(
            "{} held-out plants, start {}: nominal- vs robust-tuned gains, {} seeds",
            rep.test_plants,
            cfg.scenario.start,
            rep.seeds.len()
        ),
        &series,
    )
}
