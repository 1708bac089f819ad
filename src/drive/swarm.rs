//! Tuning: the PSO ([`crate::pso`], a pure optimizer over positions and costs) driven by an
//! [`Evaluator`]: positions become gain sets, one batched call per iteration.

use crate::error::Result;
use crate::eval::Evaluator;
use crate::model::controller::check_shared_dim;
use crate::pso::{minimize_until, never, PsoResult, PsoSettings, Verify};

pub use crate::model::controller::positions_to_gains;

/// The search is over (ks, beta1, alpha2), or over (ks, beta1, alpha2, alpha1); another
/// controller's gains are two to four (`model::controller`).
pub fn check_gain_dim(settings: &PsoSettings) -> Result<usize> {
    let d = settings.dim();
    check_shared_dim(d)?;
    Ok(d)
}

/// Tunes the gains (three, or four with alpha1) with an evaluator: one batched call per iteration.
/// With `verifier` (and `settings.verify_best`), positions that would become the best are
/// re-evaluated by it first (see [`crate::pso::minimize_verified`]).
pub fn tune(
    settings: &PsoSettings,
    seed: u64,
    evaluator: &mut dyn Evaluator,
    verifier: Option<&mut dyn Evaluator>,
    on_iteration: impl FnMut(usize, f64),
) -> Result<PsoResult> {
    tune_until(settings, seed, evaluator, verifier, &never, on_iteration)
}

/// [`tune`] with a stop check asked before every iteration (see [`crate::pso::minimize_until`]).
pub fn tune_until(
    settings: &PsoSettings,
    seed: u64,
    evaluator: &mut dyn Evaluator,
    verifier: Option<&mut dyn Evaluator>,
    stop: &dyn Fn() -> Result<()>,
    on_iteration: impl FnMut(usize, f64),
) -> Result<PsoResult> {
    let dim = settings.dim();
    evaluator.check_dim(dim)?;
    let mut check = verifier
        .filter(|_| settings.verify_best)
        .map(|v| move |x: &[f64]| v.evaluate_positions(x, dim));
    minimize_until(
        settings,
        seed,
        |x| evaluator.evaluate_positions(x, dim),
        check.as_mut().map(|c| c as Verify),
        stop,
        on_iteration,
    )
}
