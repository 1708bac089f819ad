//! `paper`: Tables 2 and 3 and the sensitivity table as text, Table 3 and the histories as
//! CSV, the JSON report, and the files of `paper --out DIR`.

use std::path::Path;

use serde::Serialize;

use super::figures::{self, HistorySeries};
use super::simulate::trajectory_csv;
use super::{f64_check_line, num};
use crate::config::Config;
use crate::error::Result;
use crate::files::write_atomic;
use crate::model::scenario::Start;
use crate::sim::Sample;

/// The paper's best cost in Table 3.
pub const PAPER_BEST_COST: f64 = 0.001139;

/// One row of the regenerated Table 3.
#[derive(Serialize, Clone, Debug)]
pub struct PaperRow {
    /// The initial state.
    pub start: Start,
    /// The scalar a of α1 = a·I.
    pub alpha1: f64,
    /// Best ks found.
    pub ks: f64,
    /// Best β1 found.
    pub beta1: f64,
    /// Best α2 found.
    pub alpha2: f64,
    /// The best MRSE (eq. 10) found, on the backend.
    pub best_cost: f64,
    /// The MRSE of the paper's gains (Table 3) in the same setup.
    pub paper_gains_cost: f64,
    /// With an f32 backend: the best gains' cost on the f64 CPU reference.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub best_cost_f64: Option<f64>,
    /// Best cost so far after each iteration (Fig. 3).
    pub history: Vec<f64>,
}

/// A row of the sensitivity table.
#[derive(Serialize, Clone, Debug)]
pub struct SensitivityRow {
    /// The scalar a of α1 = a·I.
    pub alpha1: f64,
    /// The initial state.
    pub start: Start,
    /// Best ks found.
    pub ks: f64,
    /// Best β1 found.
    pub beta1: f64,
    /// Best α2 found.
    pub alpha2: f64,
    /// The best MRSE (eq. 10) found, on the backend.
    pub best_cost: f64,
    /// The MRSE of the paper's gains (Table 3) in the same setup.
    pub paper_gains_cost: f64,
}

impl From<&PaperRow> for SensitivityRow {
    fn from(r: &PaperRow) -> Self {
        SensitivityRow {
            alpha1: r.alpha1,
            start: r.start,
            ks: r.ks,
            beta1: r.beta1,
            alpha2: r.alpha2,
            best_cost: r.best_cost,
            paper_gains_cost: r.paper_gains_cost,
        }
    }
}

/// `paper --format json`, and paper.json.
#[derive(Serialize)]
pub struct PaperReport<'a> {
    /// Seed of the PSO's random stream, the same for every row.
    pub seed: u64,
    /// The backend as the CLI spells it: `cpu` or `gpu`.
    pub backend: &'a str,
    /// Table 3 regenerated: one row per initial state.
    pub rows: &'a [PaperRow],
    /// The same tuning for every α1 of the sensitivity grid and both initial states (how Table 3
    /// depends on the choices the paper leaves open).
    pub sensitivity: &'a [SensitivityRow],
    /// The evaluator as it describes itself ([`Evaluator::describe`](crate::eval::Evaluator::describe)).
    pub adapter: &'a str,
    /// The crate version that produced it (`CARGO_PKG_VERSION`).
    pub version: &'a str,
    /// The base settings (the rows differ from them in the initial state and α1).
    pub settings: &'a Config,
}

/// Tables 2 and 3: the PSO settings of `cfg`, then the paper's row and `rows`, found with
/// `seed` on `backend`.
pub fn text(cfg: &Config, seed: u64, backend: &str, rows: &[PaperRow]) -> String {
    let p = &cfg.pso;
    let s = &cfg.scenario;
    let mut out = String::new();
    out.push_str("Table 2. PSO settings\n");
    let fmt_v = |v: &[f64]| v.iter().map(|x| num(*x)).collect::<Vec<_>>().join(" ");
    for (k, v) in [
        ("Population size", p.particles.to_string()),
        ("No. of iterations (k)", p.iterations.to_string()),
        ("v_max", num(p.vmax)),
        ("w", num(p.inertia)),
        ("c1", num(p.c1)),
        ("c2", num(p.c2)),
        (
            "Lower bound (ks beta1 alpha2)",
            format!("({})", fmt_v(&p.lower)),
        ),
        (
            "Upper bound (ks beta1 alpha2)",
            format!("({})", fmt_v(&p.upper)),
        ),
    ] {
        out.push_str(&format!("  {k:<31} {v}\n"));
    }
    out.push_str(&format!(
        "\nTable 3. RISE gains found by PSO (seed {seed}, {backend}; alpha1 = {}, T = {} s, dt = {} s)\n",
        num(cfg.controller.alpha1),
        num(s.horizon),
        num(s.dt)
    ));
    out.push_str(&format!(
        "  {:<9} {:<11} {:>9} {:>9} {:>9} {:>12} {:>18}\n",
        "source", "start", "ks", "beta1", "alpha2", "best cost", "paper gains' cost"
    ));
    out.push_str(&format!(
        "  {:<9} {:<11} {:>9} {:>9} {:>9} {:>12} {:>18}\n",
        "paper",
        "zero",
        "25.32",
        "16.7",
        "29.3",
        num(PAPER_BEST_COST),
        "-"
    ));
    for r in rows {
        out.push_str(&format!(
            "  {:<9} {}\n",
            "rise-pso",
            gains_and_costs(
                r.start,
                [r.ks, r.beta1, r.alpha2],
                r.best_cost,
                r.paper_gains_cost
            )
        ));
    }
    for r in rows {
        if let Some(c) = r.best_cost_f64 {
            out.push_str(&format!(
                "  {}: {}",
                r.start.name(),
                f64_check_line(r.best_cost, c)
            ));
        }
    }
    out
}

/// The sensitivity table, which follows Table 3 in the text.
pub fn sensitivity_text(rows: &[SensitivityRow]) -> String {
    let mut out = String::from(
        "\nSensitivity of Table 3 to the choices the paper leaves open (same seed and PSO settings)\n",
    );
    out.push_str(&format!(
        "  {:>6} {:<11} {:>9} {:>9} {:>9} {:>12} {:>18}\n",
        "alpha1", "start", "ks", "beta1", "alpha2", "best cost", "paper gains' cost"
    ));
    for r in rows {
        out.push_str(&format!(
            "  {:>6} {}\n",
            num(r.alpha1),
            gains_and_costs(
                r.start,
                [r.ks, r.beta1, r.alpha2],
                r.best_cost,
                r.paper_gains_cost
            )
        ));
    }
    out
}

/// The columns start, ks, beta1, alpha2, best cost, paper gains' cost of a table row.
fn gains_and_costs(start: Start, g: [f64; 3], best: f64, paper: f64) -> String {
    format!(
        "{:<11} {:>9.4} {:>9.4} {:>9.4} {:>12.6e} {:>18.6e}",
        start.name(),
        g[0],
        g[1],
        g[2],
        best,
        paper
    )
}

/// table3.csv.
pub fn table3_csv(rows: &[PaperRow]) -> String {
    let mut s = String::from("start,alpha1,ks,beta1,alpha2,best_cost,paper_gains_cost\n");
    for r in rows {
        s.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            r.start,
            num(r.alpha1),
            num(r.ks),
            num(r.beta1),
            num(r.alpha2),
            num(r.best_cost),
            num(r.paper_gains_cost)
        ));
    }
    s
}

/// history.csv: the best cost after each iteration, one column per row.
pub fn history_csv(rows: &[PaperRow]) -> String {
    let mut s = String::from("iteration");
    for r in rows {
        s.push_str(&format!(",{}", r.start));
    }
    s.push('\n');
    let n = rows.iter().map(|r| r.history.len()).max().unwrap_or(0);
    for k in 0..n {
        s.push_str(&(k + 1).to_string());
        for r in rows {
            s.push(',');
            if let Some(h) = r.history.get(k) {
                s.push_str(&num(*h));
            }
        }
        s.push('\n');
    }
    s
}

/// `paper --out DIR`: paper.json (`json`), table3.csv, history.csv, table.txt (`text`), then
/// Figs. 3–5 of the paper for `rows`, each with the CSV behind it; `trajectory` records the
/// closed loop of a row's gains.
pub fn write_outputs(
    dir: &Path,
    rows: &[PaperRow],
    json: &str,
    text: &str,
    mut trajectory: impl FnMut(&PaperRow) -> Result<Vec<Sample>>,
) -> Result<()> {
    write_atomic(&dir.join("paper.json"), json.as_bytes())?;
    write_atomic(&dir.join("table3.csv"), table3_csv(rows).as_bytes())?;
    write_atomic(&dir.join("history.csv"), history_csv(rows).as_bytes())?;
    write_atomic(&dir.join("table.txt"), text.as_bytes())?;
    let series: Vec<HistorySeries> = rows
        .iter()
        .map(|r| HistorySeries {
            label: r.start.name(),
            values: &r.history,
            band: None,
        })
        .collect();
    figures::fig3_history(
        &dir.join("fig3-history"),
        "Fig. 3: best cost per iteration (PSO, both initial states)",
        &series,
    )?;
    for r in rows {
        let samples = trajectory(r)?;
        let name = r.start.name();
        write_atomic(
            &dir.join(format!("trajectory-{name}.csv")),
            trajectory_csv(&samples).as_bytes(),
        )?;
        let gains = format!(
            "ks = {:.3}, β1 = {:.3}, α2 = {:.3}",
            r.ks, r.beta1, r.alpha2
        );
        figures::fig4_tracking(
            &dir.join(format!("fig4-tracking-{name}")),
            &format!("Fig. 4: tracking and torques, start {name} ({gains})"),
            &samples,
        )?;
        figures::fig5_errors(
            &dir.join(format!("fig5-errors-{name}")),
            &format!("Fig. 5: tracking errors, start {name} ({gains})"),
            &samples,
        )?;
    }
    Ok(())
}
