//! Nominal against robust tuning on held-out plants: the same seeds tune once on the nominal
//! arm and once on a training uncertainty set; every best gain set (and the paper's) is then
//! evaluated plant by plant on a test set the tuning never saw.

use serde::Serialize;

use crate::error::Result;
use crate::eval::Evaluator;
use crate::model::controller::Gains;
use crate::pso::never;
use crate::pso::PsoSettings;
use crate::study::{run_waves, Waves};

/// One tuned (or given) gain set on the test plants.
#[derive(Clone, Debug, Serialize)]
pub struct TestedGains {
    /// The PSO seed, or None for gains not tuned here.
    pub seed: Option<u64>,
    /// The gains: (ks, β1, α2), or (ks, β1, α2, α1) when α1 is tuned (a URDF robot's
    /// per-joint gains: each gain per joint, gain by gain).
    pub gains: Vec<f64>,
    /// The fitness the tuning minimized (None for gains not tuned here; null if +∞).
    pub tuned_cost: Option<f64>,
    /// MRSE on the nominal plant.
    #[serde(with = "crate::study::inf_as_null")]
    pub nominal_mrse: f64,
    /// MRSE on each test plant (+∞ = diverged).
    #[serde(with = "crate::study::inf_as_null_vec")]
    pub test: Vec<f64>,
}

/// What one way of choosing gains gives on the test plants.
#[derive(Clone, Debug, Serialize)]
pub struct Method {
    /// `nominal-tuned`, the training set's name, or the reference's (e.g. `paper`).
    pub name: String,
    /// One entry per seed (one for a reference gain set).
    pub runs: Vec<TestedGains>,
    /// Medians and counts over `runs`.
    pub summary: MethodSummary,
}

/// Medians over the runs of each run's figure on the test set, and pooled counts.
#[derive(Clone, Debug, Serialize)]
pub struct MethodSummary {
    /// Median of the runs' MRSE on the nominal plant.
    #[serde(with = "crate::study::inf_as_null")]
    pub nominal_mrse: f64,
    /// Median of the runs' mean MRSE over the test plants (+∞ for a run with a diverged plant).
    #[serde(with = "crate::study::inf_as_null")]
    pub test_mean: f64,
    /// Median of the runs' 90th-percentile MRSE over the test plants (nearest rank).
    #[serde(with = "crate::study::inf_as_null")]
    pub test_p90: f64,
    /// Median of the runs' worst MRSE over the test plants.
    #[serde(with = "crate::study::inf_as_null")]
    pub test_worst: f64,
    /// (run, plant) pairs that diverged, of `test_pairs`.
    pub test_diverged: usize,
    /// (run, plant) pairs evaluated on the test set.
    pub test_pairs: usize,
}

/// The median of `v` (+∞ counts as the largest); NaN-free inputs.
pub(crate) fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::INFINITY;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The q-quantile by nearest rank (+∞ for diverged entries sorts last).
fn quantile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let k = ((q * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1;
    s[k]
}

fn summarize(runs: &[TestedGains]) -> MethodSummary {
    let per_run = |f: &dyn Fn(&TestedGains) -> f64| {
        let mut v: Vec<f64> = runs.iter().map(f).collect();
        median(&mut v)
    };
    let mean = |t: &[f64]| {
        if t.iter().any(|x| !x.is_finite()) {
            f64::INFINITY
        } else {
            t.iter().sum::<f64>() / t.len() as f64
        }
    };
    MethodSummary {
        nominal_mrse: per_run(&|r| r.nominal_mrse),
        test_mean: per_run(&|r| mean(&r.test)),
        test_p90: per_run(&|r| quantile(&r.test, 0.9)),
        test_worst: per_run(&|r| quantile(&r.test, 1.0)),
        test_diverged: runs
            .iter()
            .map(|r| r.test.iter().filter(|x| x.is_infinite()).count())
            .sum(),
        test_pairs: runs.iter().map(|r| r.test.len()).sum(),
    }
}

/// The evaluators of a comparison: the nominal plant, the training set, the test set.
pub struct Evaluators<'a> {
    /// The nominal arm alone: tunes the nominal method and gives every gain set's nominal MRSE.
    pub nominal: &'a mut dyn Evaluator,
    /// The training uncertainty set the robust method tunes on (its aggregate is the fitness).
    pub train: &'a mut dyn Evaluator,
    /// The held-out plants every gain set is evaluated on, plant by plant.
    pub test: &'a mut dyn Evaluator,
}

/// Tunes with `seeds` on the nominal plant and on the training set, and evaluates the
/// results and `reference` (e.g. the paper's gains) on the nominal plant and the test set.
pub fn compare(
    settings: &PsoSettings,
    seeds: &[u64],
    reference: Option<(&str, Gains)>,
    ev: Evaluators,
    train_name: &str,
) -> Result<Vec<Method>> {
    let dim = settings.dim();
    ev.nominal.check_dim(dim)?;
    let runs: Vec<(usize, u64)> = seeds.iter().copied().enumerate().collect();
    let mut methods = Vec::new();
    let tune = |evaluator: &mut dyn Evaluator| -> Result<Vec<(u64, Vec<f64>, f64)>> {
        let mut out = Vec::new();
        let waves = Waves {
            per_batch: runs.len(),
            fingerprint: "",
            threads: None,
            stop: &never,
        };
        run_waves(settings, &runs, &waves, evaluator, |r| {
            out.push((r.seed, r.best.clone(), r.best_cost));
            Ok(())
        })?;
        Ok(out)
    };
    let nominal_runs = tune(&mut *ev.nominal)?;
    let train_runs = tune(&mut *ev.train)?;
    let mut tested =
        |name: &str, runs: Vec<(Option<u64>, Vec<f64>, Option<f64>)>| -> Result<Method> {
            let positions: Vec<f64> = runs.iter().flat_map(|r| r.1.iter().copied()).collect();
            let nominal = ev.nominal.evaluate_positions(&positions, dim)?;
            let test = ev.test.evaluate_positions_each(&positions, dim)?;
            let m = ev.test.plants();
            let runs: Vec<TestedGains> = runs
                .into_iter()
                .enumerate()
                .map(|(i, (seed, g, cost))| TestedGains {
                    seed,
                    gains: g,
                    tuned_cost: cost,
                    nominal_mrse: nominal[i],
                    test: test[i * m..(i + 1) * m].to_vec(),
                })
                .collect();
            let summary = summarize(&runs);
            Ok(Method {
                name: name.to_string(),
                runs,
                summary,
            })
        };
    let wrap = |v: Vec<(u64, Vec<f64>, f64)>| {
        v.into_iter()
            .map(|(s, g, c)| (Some(s), g, Some(c)))
            .collect::<Vec<_>>()
    };
    methods.push(tested("nominal-tuned", wrap(nominal_runs))?);
    methods.push(tested(train_name, wrap(train_runs))?);
    if let Some((name, g)) = reference {
        let mut x = vec![g.ks, g.beta1, g.alpha2];
        if dim == 4 {
            x.push(g.alpha1.unwrap_or(f64::NAN));
        }
        if x.iter().all(|v| v.is_finite()) {
            methods.push(tested(name, vec![(None, x, None)])?);
        }
    }
    Ok(methods)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_and_medians() {
        let v = [4.0, 1.0, 3.0, 2.0, f64::INFINITY];
        assert_eq!(quantile(&v, 1.0), f64::INFINITY);
        assert_eq!(quantile(&v, 0.8), 4.0);
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert_eq!(median(&mut [3.0, 1.0, 2.0, 10.0]), 2.5);
        let t = |test: Vec<f64>| TestedGains {
            seed: None,
            gains: vec![],
            tuned_cost: None,
            nominal_mrse: 1.0,
            test,
        };
        let s = summarize(&[
            t(vec![1.0, 3.0]),
            t(vec![2.0, f64::INFINITY]),
            t(vec![1.0, 1.0]),
        ]);
        // Per-run means 2, inf, 1: median 2. Worsts 3, inf, 1: median 3.
        assert_eq!(s.test_mean, 2.0);
        assert_eq!(s.test_worst, 3.0);
        assert_eq!((s.test_diverged, s.test_pairs), (1, 6));
    }
}
