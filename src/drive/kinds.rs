//! Controllers against each other on one arm and task: every kind (RISE, SMC-sat, SMC, PD) is
//! tuned by the same PSO with the same seeds, each in its own box; every run's best gains are
//! then evaluated on the nominal arm (their metrics: tracking and chattering) and, when given,
//! plant by plant on held-out plants.
//!
//! A kind's runs are one study ([`run_waves`]): all its seeds in one batch per iteration, each
//! run equal to a lone `tune --controller KIND --seed S+i`, bit for bit.

use serde::Serialize;

use crate::config::{Config, Settings};
use crate::drive::nominal_robust::median;
use crate::error::{Error, Result};
use crate::eval::Evaluator;
use crate::model::controller::Kind;
use crate::model::cost::Metrics;
use crate::pso::PsoSettings;
use crate::study::{run_waves, Waves};

/// The order `compare` tunes in when no list is given: RISE first, then its rivals from the
/// smoothest to the plainest. The position servo (MuJoCo's actuator law) is compared when
/// named (`--controllers ...,position`): the paper's comparison is of these four.
pub const DEFAULT_KINDS: [Kind; 4] = [Kind::Rise, Kind::SmcSat, Kind::Smc, Kind::Pd];

/// A comma-separated list of controller kinds, each once (`rise,smc-sat,smc,pd`); the error is
/// one line naming the bad entry.
pub fn parse_kinds(s: &str) -> Result<Vec<Kind>> {
    let mut kinds: Vec<Kind> = Vec::new();
    for part in s.split(',').map(str::trim) {
        if part.is_empty() {
            return Err(Error::config(format!(
                "--controllers '{s}' has an empty entry (expected e.g. rise,smc-sat,smc,pd)"
            )));
        }
        let k: Kind = part
            .parse()
            .map_err(|m: String| Error::config(format!("--controllers: {m}")))?;
        if kinds.contains(&k) {
            return Err(Error::config(format!(
                "--controllers: '{k}' is given twice (in '{s}')"
            )));
        }
        kinds.push(k);
    }
    Ok(kinds)
}

/// One tuned run of a kind, evaluated.
#[derive(Clone, Debug, PartialEq)]
pub struct KindRun {
    /// Index of the run, 0..R.
    pub run: usize,
    /// The PSO's seed: S + `run`.
    pub seed: u64,
    /// The best gains, in the kind's order (RISE: ks, β1, α2 and, when tuned, α1).
    pub gains: Vec<f64>,
    /// The fitness the PSO minimized (+∞: every evaluation diverged).
    pub cost: f64,
    /// With an f32 backend: the best gains' fitness on the f64 CPU reference.
    pub cost_f64: Option<f64>,
    /// The best fitness after each iteration.
    pub history: Vec<f64>,
    /// The best gains' metrics on the nominal arm (every one +∞ when they diverge there).
    pub nominal: Metrics,
    /// With held-out plants: the best gains' metrics on each of them.
    pub test: Option<Vec<Metrics>>,
}

impl KindRun {
    /// Whether the best gains diverge on the nominal arm.
    pub fn diverged(&self) -> bool {
        !self.nominal.finite()
    }
}

/// One kind of a comparison: its settings (its box in `settings.pso`), its runs and their
/// summary.
#[derive(Clone, Debug)]
pub struct KindResult {
    /// The controller.
    pub kind: Kind,
    /// Every setting its runs were tuned with (a chain's training set too).
    pub settings: Settings<Config>,
    /// The runs, by index.
    pub runs: Vec<KindRun>,
    /// Their summary.
    pub summary: KindSummary,
    /// The names of a run's gains, in order ([`gain_names`], or a URDF robot's per-joint
    /// `ks_1..ks_N, ...`).
    pub gain_names: Vec<String>,
}

impl KindResult {
    /// The run [`KindSummary::best_run`] names.
    pub fn best(&self) -> &KindRun {
        &self.runs[self.summary.best_run]
    }
}

/// What a kind's runs give on the held-out plants.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct HeldOut {
    /// Held-out plants M.
    pub plants: usize,
    /// (run, plant) pairs: R × M.
    pub pairs: usize,
    /// (run, plant) pairs whose MRSE is +∞.
    pub diverged: usize,
    /// The median over the runs of each run's mean MRSE over the plants (+∞ for a run with a
    /// diverged plant).
    #[serde(with = "crate::study::inf_as_null")]
    pub mrse_median: f64,
    /// The largest MRSE of any (run, plant) pair.
    #[serde(with = "crate::study::inf_as_null")]
    pub mrse_worst: f64,
}

/// A kind's runs in a few numbers: medians over the runs (a diverged run's +∞ counts as the
/// largest), the worst MRSE, the divergences.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct KindSummary {
    /// R.
    pub runs: usize,
    /// Runs whose best gains diverge on the nominal arm.
    pub diverged: usize,
    /// The run with the lowest tuned cost (the first of equals): the one whose gains and
    /// torque `compare` shows.
    pub best_run: usize,
    /// Its tuned cost.
    #[serde(with = "crate::study::inf_as_null")]
    pub cost_best: f64,
    /// The median tuned cost.
    #[serde(with = "crate::study::inf_as_null")]
    pub cost_median: f64,
    /// The median nominal MRSE.
    #[serde(with = "crate::study::inf_as_null")]
    pub mrse_median: f64,
    /// The largest nominal MRSE over the runs.
    #[serde(with = "crate::study::inf_as_null")]
    pub mrse_worst: f64,
    /// The median chattering index [N m/s].
    #[serde(with = "crate::study::inf_as_null")]
    pub tv_tau_median: f64,
    /// The median RMS torque [N m].
    #[serde(with = "crate::study::inf_as_null")]
    pub rms_tau_median: f64,
    /// The median peak torque [N m].
    #[serde(with = "crate::study::inf_as_null")]
    pub peak_tau_median: f64,
    /// The median largest tracking error \[rad\].
    #[serde(with = "crate::study::inf_as_null")]
    pub max_e_median: f64,
    /// On the held-out plants, when given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub test: Option<HeldOut>,
}

/// The median over `runs` of `f`.
fn median_of(runs: &[KindRun], f: impl Fn(&KindRun) -> f64) -> f64 {
    let mut v: Vec<f64> = runs.iter().map(f).collect();
    median(&mut v)
}

/// The largest of `v` (+∞ when one is); −∞ when `v` is empty.
fn worst(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(f64::NEG_INFINITY, f64::max)
}

/// The summary of a kind's runs (at least one).
pub fn summarize(runs: &[KindRun]) -> Result<KindSummary> {
    let Some(first) = runs.first() else {
        return Err(Error::input("no runs to summarize"));
    };
    let best = runs.iter().fold(first, |b, r| {
        if r.cost.total_cmp(&b.cost).is_lt() {
            r
        } else {
            b
        }
    });
    let test = runs[0].test.as_ref().map(|t0| {
        let plants = t0.len();
        let all = || runs.iter().flat_map(|r| r.test.iter().flatten());
        let mean = |t: &[Metrics]| {
            if t.iter().any(|m| !m.finite()) {
                f64::INFINITY
            } else {
                t.iter().map(|m| m.mrse).sum::<f64>() / t.len() as f64
            }
        };
        HeldOut {
            plants,
            pairs: all().count(),
            diverged: all().filter(|m| !m.finite()).count(),
            mrse_median: median_of(runs, |r| r.test.as_deref().map_or(f64::INFINITY, mean)),
            mrse_worst: worst(all().map(|m| m.mrse)),
        }
    });
    Ok(KindSummary {
        runs: runs.len(),
        diverged: runs.iter().filter(|r| r.diverged()).count(),
        best_run: best.run,
        cost_best: best.cost,
        cost_median: median_of(runs, |r| r.cost),
        mrse_median: median_of(runs, |r| r.nominal.mrse),
        mrse_worst: worst(runs.iter().map(|r| r.nominal.mrse)),
        tv_tau_median: median_of(runs, |r| r.nominal.tv_tau),
        rms_tau_median: median_of(runs, |r| r.nominal.rms_tau),
        peak_tau_median: median_of(runs, |r| r.nominal.peak_tau),
        max_e_median: median_of(runs, |r| r.nominal.max_e),
        test,
    })
}

/// The evaluators of one kind: the fitness it is tuned on, the nominal arm, the held-out
/// plants.
pub struct KindEvaluators<'a> {
    /// What the PSO minimizes: the nominal arm, or an uncertainty set's aggregate.
    pub tune: &'a mut dyn Evaluator,
    /// The nominal arm alone; None when `tune` is the nominal arm already.
    pub nominal: Option<&'a mut dyn Evaluator>,
    /// The held-out plants, when given.
    pub test: Option<&'a mut dyn Evaluator>,
}

/// Tunes one kind with the seeds `seeds` (run i: seed `seeds[i]`), all in one batch per
/// iteration, and evaluates every run's best gains on the nominal arm and the held-out plants,
/// one batched call each. `settings` carry the kind's box; `threads` are the f64 reference's
/// (with an f32 backend); `stop` is asked before every iteration ([`Waves::stop`]).
pub fn tune_kind(
    settings: &PsoSettings,
    seeds: &[u64],
    ev: KindEvaluators,
    threads: Option<usize>,
    stop: &dyn Fn() -> Result<()>,
) -> Result<Vec<KindRun>> {
    let dim = settings.dim();
    ev.tune.check_dim(dim)?;
    let runs: Vec<(usize, u64)> = seeds.iter().copied().enumerate().collect();
    let waves = Waves {
        per_batch: runs.len().max(1),
        fingerprint: "",
        threads,
        stop,
    };
    let mut tuned = Vec::with_capacity(runs.len());
    run_waves(settings, &runs, &waves, &mut *ev.tune, |r| {
        tuned.push(r.clone());
        Ok(())
    })?;
    let bests: Vec<f64> = tuned.iter().flat_map(|r| r.best.iter().copied()).collect();
    let nominal = match ev.nominal {
        Some(e) => e.evaluate_positions_metrics(&bests, dim)?,
        None => ev.tune.evaluate_positions_metrics(&bests, dim)?,
    };
    let test = match ev.test {
        Some(e) => {
            let m = e.plants();
            let all = e.evaluate_positions_metrics(&bests, dim)?;
            Some(all.chunks_exact(m).map(<[Metrics]>::to_vec).collect())
        }
        None => None,
    };
    Ok(tuned
        .into_iter()
        .enumerate()
        .map(|(i, r)| KindRun {
            run: r.run,
            seed: r.seed,
            gains: r.best,
            cost: r.best_cost,
            cost_f64: r.best_cost_f64,
            history: r.history,
            nominal: nominal[i],
            test: test.as_ref().map(|t: &Vec<Vec<Metrics>>| t[i].clone()),
        })
        .collect())
}

/// The names of a kind's gains for a gain vector of `n` values (RISE with α1 tuned: four).
pub fn gain_names(kind: Kind, n: usize) -> Vec<&'static str> {
    let mut names = kind.gain_names().to_vec();
    if kind.is_rise() && n == 4 {
        names.push("alpha1");
    }
    names
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(i: usize, cost: f64, mrse: f64, test: Option<Vec<f64>>) -> KindRun {
        let m = |x: f64| Metrics {
            mrse: x,
            rms_tau: if x.is_finite() { 10.0 * x } else { x },
            peak_tau: x,
            tv_tau: x,
            max_e: x,
        };
        KindRun {
            run: i,
            seed: i as u64,
            gains: vec![1.0, 2.0],
            cost,
            cost_f64: None,
            history: vec![cost],
            nominal: m(mrse),
            test: test.map(|t| t.into_iter().map(m).collect()),
        }
    }

    #[test]
    fn kinds_parse_once_each() {
        assert_eq!(parse_kinds("smc, pd").unwrap(), vec![Kind::Smc, Kind::Pd]);
        assert_eq!(parse_kinds("rise,smc-sat,smc,pd").unwrap(), DEFAULT_KINDS);
        for bad in ["", "rise,", "rise,,pd", "rise,ris", "pd,rise,pd"] {
            let e = parse_kinds(bad).unwrap_err().to_string();
            assert!(!e.contains('\n') && e.contains("--controllers"), "{e}");
        }
    }

    #[test]
    fn summary_medians_worsts_and_divergences() {
        let s = summarize(&[
            run(0, 3.0, 0.3, Some(vec![1.0, 3.0])),
            run(1, 1.0, f64::INFINITY, Some(vec![2.0, f64::INFINITY])),
            run(2, 1.0, 0.1, Some(vec![1.0, 1.0])),
        ])
        .unwrap();
        // The first of the equal lowest costs.
        assert_eq!((s.best_run, s.cost_best), (1, 1.0));
        assert_eq!(s.diverged, 1);
        assert_eq!(s.mrse_median, 0.3);
        assert_eq!(s.mrse_worst, f64::INFINITY);
        assert_eq!(s.rms_tau_median, 3.0);
        let t = s.test.unwrap();
        // Per-run means 2, inf, 1: median 2; the worst pair diverged.
        assert_eq!((t.plants, t.pairs, t.diverged), (2, 6, 1));
        assert_eq!(t.mrse_median, 2.0);
        assert_eq!(t.mrse_worst, f64::INFINITY);
        let s = summarize(&[run(0, 2.0, 0.25, None), run(1, 1.0, 0.75, None)]).unwrap();
        assert_eq!((s.mrse_median, s.mrse_worst, s.best_run), (0.5, 0.75, 1));
        assert!(s.test.is_none());
        assert!(summarize(&[]).is_err());
    }

    #[test]
    fn rise_names_alpha1_when_tuned() {
        assert_eq!(
            gain_names(Kind::Rise, 4),
            ["ks", "beta1", "alpha2", "alpha1"]
        );
        assert_eq!(gain_names(Kind::SmcSat, 4), ["lambda", "k", "eta", "phi"]);
        assert_eq!(gain_names(Kind::Pd, 2), ["kp", "kd"]);
    }
}
