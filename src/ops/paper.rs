//! `paper`: the paper's Tables 2 and 3 regenerated, for both initial states, and their
//! sensitivity to α1.

use std::path::Path;

use super::options::BackendOptions;
use super::{progress, Backends};
use crate::config::Config;
use crate::error::Result;
use crate::eval::cpu::f64_reference_costs;
use crate::eval::Ensemble;
use crate::model::controller::Gains;
use crate::model::scenario::Start;
use crate::pso::PsoResult;
use crate::report::paper::{PaperReport, PaperRow, SensitivityRow};
use crate::report::{self, json_line, num};
use crate::sim::simulate_recorded;

/// What `paper` takes.
#[derive(Clone, Debug)]
pub struct PaperOptions {
    /// Seed of the PSO's random stream.
    pub seed: u64,
    /// Which backend evaluates.
    pub backend: BackendOptions,
}

/// The α1 values of the sensitivity table (the paper's other open choice, the start, is the
/// table's other axis).
pub const SENSITIVITY_ALPHA1: [f64; 4] = [1.0, 2.0, 5.0, 10.0];

/// One PSO with the paper's settings in `cfg`, and the cost of the paper's gains there.
fn paper_row(
    cfg: &Config,
    seed: u64,
    backends: &Backends,
    stop: &dyn Fn() -> Result<()>,
    quiet: bool,
) -> Result<(PaperRow, String, &'static str)> {
    let b = backends.args;
    let mut ev = backends.make(&Ensemble::nominal(cfg.closed_loop()?))?;
    let start = cfg.scenario.start;
    let label = format!(
        "paper, start {start}, alpha1 {}",
        num(cfg.controller.alpha1)
    );
    let bar = progress(quiet, cfg.pso.iterations as u64, &label);
    let r: PsoResult =
        crate::drive::swarm::tune_until(&cfg.pso, seed, ev.as_mut(), None, stop, |k, _| {
            bar.set_position(k as u64)
        })?;
    bar.finish_and_clear();
    let paper_gains_cost = ev.evaluate(&[Gains::PAPER])?[0];
    let g = Gains::from_slice(&r.best);
    let best_cost_f64 =
        f64_reference_costs(ev.as_ref(), std::slice::from_ref(&g), b.threads)?.map(|c| c[0]);
    let row = PaperRow {
        start,
        alpha1: cfg.controller.alpha1,
        ks: g.ks,
        beta1: g.beta1,
        alpha2: g.alpha2,
        best_cost: r.best_cost,
        paper_gains_cost,
        best_cost_f64,
        history: r.history,
    };
    Ok((row, ev.describe(), ev.backend()))
}

/// The paper's settings with `--alpha1` over them, validated.
pub fn base_config(alpha1: Option<f64>) -> Result<Config> {
    let mut base = Config::default();
    if let Some(v) = alpha1 {
        base.controller.alpha1 = v;
    }
    base.closed_loop()?;
    Ok(base)
}

/// What `paper` computed, before it is printed and written.
pub struct Paper {
    /// The paper's settings (with `--alpha1`).
    pub base: Config,
    /// The PSO's seed.
    pub seed: u64,
    /// Table 3: one row per start.
    pub rows: Vec<PaperRow>,
    /// Every α1 of [`SENSITIVITY_ALPHA1`] × start.
    pub sensitivity: Vec<SensitivityRow>,
    /// The evaluator's backend (`cpu`, `gpu`).
    pub backend: &'static str,
    /// The evaluator as it describes itself.
    pub described: String,
}

/// Runs `paper` on `base` (see [`base_config`]) with `a.seed` and `a.backend`; `stop` is asked
/// before every PSO iteration. Progress bars unless `quiet`.
pub fn run(
    a: &PaperOptions,
    base: Config,
    stop: &dyn Fn() -> Result<()>,
    quiet: bool,
) -> Result<Paper> {
    let with = |alpha1: f64, start: Start| {
        let mut c = base.clone();
        c.controller.alpha1 = alpha1;
        c.scenario.start = start;
        c
    };
    let backends = Backends::new(&a.backend);
    let mut rows = Vec::new();
    let mut backend_name = "";
    let mut described = String::new();
    for start in Start::ALL {
        let (row, d, b) = paper_row(
            &with(base.controller.alpha1, start),
            a.seed,
            &backends,
            stop,
            quiet,
        )?;
        (described, backend_name) = (d, b);
        rows.push(row);
    }
    // How Table 3 depends on the choices the paper leaves open: alpha1 and the start.
    let mut sensitivity = Vec::new();
    for alpha1 in SENSITIVITY_ALPHA1 {
        for start in Start::ALL {
            let row = match rows.iter().find(|r| r.alpha1 == alpha1 && r.start == start) {
                Some(r) => r.clone(),
                None => paper_row(&with(alpha1, start), a.seed, &backends, stop, quiet)?.0,
            };
            sensitivity.push(SensitivityRow::from(&row));
        }
    }
    Ok(Paper {
        base,
        seed: a.seed,
        rows,
        sensitivity,
        backend: backend_name,
        described,
    })
}

impl Paper {
    /// What `paper --format json` prints (and `--out` writes as paper.json).
    pub fn json(&self) -> Result<String> {
        json_line(&PaperReport {
            seed: self.seed,
            backend: self.backend,
            rows: &self.rows,
            sensitivity: &self.sensitivity,
            adapter: &self.described,
            version: env!("CARGO_PKG_VERSION"),
            settings: &self.base,
        })
    }

    /// What `paper` prints (and `--out` writes as table.txt).
    pub fn text(&self) -> String {
        let mut text = report::paper::text(&self.base, self.seed, &self.described, &self.rows);
        text.push_str(&report::paper::sensitivity_text(&self.sensitivity));
        text
    }

    /// `--out DIR`'s files, DIR made already ([`crate::files::prepare_dir`]).
    pub fn write(&self, dir: &Path) -> Result<()> {
        // Figs. 4 and 5: each row's gains simulated again, recorded.
        report::paper::write_outputs(dir, &self.rows, &self.json()?, &self.text(), |r| {
            let mut cfg = self.base.clone();
            cfg.scenario.start = r.start;
            let cl = cfg.closed_loop()?;
            let g = Gains::new(r.ks, r.beta1, r.alpha2);
            Ok(simulate_recorded(&cl, &g).0)
        })
    }
}
