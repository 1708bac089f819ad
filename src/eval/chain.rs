//! The CPU backend for a robot read from its URDF: the f64 reference loop with the chain's
//! articulated-body dynamics ([`crate::sim::chain`]), in groups of gain sets over a thread pool.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::eval::cpu::{cpu_name, thread_count};
use crate::eval::Evaluator;
use crate::model::controller::Gains;
use crate::model::cost::Metrics;
use crate::model::real::LANES;
use crate::sim::chain::ChainLoop;
use crate::sim::{Outputs, GROUP};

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
        gains: &[Gains],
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
                .zip(gains.par_chunks(chunk))
                .try_for_each(|(o, g)| self.cl.simulate_group_into(g, outputs(o)))
        })?;
        Ok(out)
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
    fn evaluate_each(&mut self, gains: &[Gains]) -> Result<Vec<f64>> {
        self.each(gains, f64::INFINITY, |f| Outputs {
            fitness: Some(f),
            metrics: None,
        })
    }
    fn evaluate_metrics(&mut self, gains: &[Gains]) -> Result<Vec<Metrics>> {
        self.each(gains, Metrics::DIVERGED, |m| Outputs {
            fitness: None,
            metrics: Some(m),
        })
    }
}
