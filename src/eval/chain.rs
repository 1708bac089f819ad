//! The CPU backend for a robot read from its URDF: the f64 reference loop with the chain's
//! articulated-body dynamics ([`crate::sim::chain`]), in groups of gain sets over a thread pool.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::eval::cpu::{cpu_name, thread_count};
use crate::eval::Evaluator;
use crate::model::controller::{check_shared_dim, positions_to_gains, Gains};
use crate::model::cost::Metrics;
use crate::model::real::LANES;
use crate::sim::chain::ChainLoop;
use crate::sim::group::GainSets;
use crate::sim::{Outputs, GROUP};

/// Shared gain sets of positions (none with per-joint gains, whose rows are read in place).
fn positions_if_shared(cl: &ChainLoop, x: &[f64], dim: usize) -> Vec<Gains> {
    if cl.controller.per_joint {
        Vec::new()
    } else {
        positions_to_gains(x, dim)
    }
}

/// A URDF robot's closed loop on every CPU thread, in f64; the same bits at any thread count.
pub struct ChainEvaluator {
    cl: ChainLoop,
    pool: rayon::ThreadPool,
}

impl ChainEvaluator {
    /// `threads = None` uses every hardware thread.
    pub fn new(cl: ChainLoop, threads: Option<usize>) -> Result<ChainEvaluator> {
        let n = thread_count(threads)?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| Error::config(format!("cannot start {n} threads: {e}")))?;
        Ok(ChainEvaluator { cl, pool })
    }

    /// The closed loop it evaluates.
    pub fn closed_loop(&self) -> &ChainLoop {
        &self.cl
    }

    fn each<T: Copy + Send + Sync>(
        &self,
        gains: GainSets,
        fill: T,
        outputs: impl Fn(&mut [T]) -> Outputs + Sync,
    ) -> Result<Vec<T>> {
        let p = gains.len();
        let mut out = vec![fill; p];
        if p == 0 {
            return Ok(out);
        }
        let threads = self.pool.current_num_threads();
        let chunk = p
            .div_ceil(threads)
            .next_multiple_of(LANES)
            .clamp(LANES, GROUP);
        self.pool.install(|| {
            out.par_chunks_mut(chunk)
                .enumerate()
                .try_for_each(|(k, o)| {
                    let sets = gains.range(k * chunk, k * chunk + o.len());
                    self.cl.simulate_group_into(sets, outputs(o))
                })
        })?;
        Ok(out)
    }

    /// Positions as the chain's gain sets: shared (a [`Gains`] per row) or, with per-joint
    /// gains, rows of k·N values.
    fn sets<'a>(&self, x: &'a [f64], dim: usize, shared: &'a [Gains]) -> GainSets<'a> {
        if self.cl.controller.per_joint {
            GainSets::PerJoint {
                rows: x,
                dim,
                joints: self.cl.joints(),
            }
        } else {
            GainSets::Shared(shared)
        }
    }
}

impl Evaluator for ChainEvaluator {
    fn describe(&self) -> String {
        format!(
            "cpu (f64, {} threads), {} joints of '{}'",
            self.pool.current_num_threads(),
            self.cl.joints(),
            self.cl.model.name
        )
    }
    fn backend(&self) -> &'static str {
        "cpu"
    }
    fn device(&self) -> String {
        format!(
            "{} ({} threads)",
            cpu_name(),
            self.pool.current_num_threads()
        )
    }
    fn precision(&self) -> &'static str {
        "f64"
    }
    fn check_dim(&self, dim: usize) -> Result<()> {
        if !self.cl.controller.per_joint {
            return check_shared_dim(dim);
        }
        let (kind, n) = (self.cl.controller.kind, self.cl.joints());
        if dim.is_multiple_of(n) && (dim / n == kind.dim() || (kind.is_rise() && dim / n == 4)) {
            return Ok(());
        }
        Err(Error::config(format!(
            "per-joint gains of {kind} on {n} joints are {} values ({} of each of {}), got {dim}",
            kind.dim() * n,
            n,
            kind.gain_names().join(", ")
        )))
    }
    fn evaluate_positions(&mut self, x: &[f64], dim: usize) -> Result<Vec<f64>> {
        self.check_dim(dim)?;
        let shared = positions_if_shared(&self.cl, x, dim);
        let sets = self.sets(x, dim, &shared);
        self.each(sets, f64::INFINITY, |f| Outputs {
            fitness: Some(f),
            metrics: None,
        })
    }
    fn evaluate_positions_metrics(&mut self, x: &[f64], dim: usize) -> Result<Vec<Metrics>> {
        self.check_dim(dim)?;
        let shared = positions_if_shared(&self.cl, x, dim);
        let sets = self.sets(x, dim, &shared);
        self.each(sets, Metrics::DIVERGED, |m| Outputs {
            fitness: None,
            metrics: Some(m),
        })
    }
    fn evaluate_each(&mut self, gains: &[Gains]) -> Result<Vec<f64>> {
        self.each(GainSets::Shared(gains), f64::INFINITY, |f| Outputs {
            fitness: Some(f),
            metrics: None,
        })
    }
    fn evaluate_metrics(&mut self, gains: &[Gains]) -> Result<Vec<Metrics>> {
        self.each(GainSets::Shared(gains), Metrics::DIVERGED, |m| Outputs {
            fitness: None,
            metrics: Some(m),
        })
    }
}
