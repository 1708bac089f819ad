//! The CPU backend for a robot read from its URDF: the f64 reference loop with the chain's
//! articulated-body dynamics ([`crate::sim::chain`]), in groups of gain sets over a thread pool.

use crate::error::{Error, Result};
use crate::eval::cpu::{cpu_name, plant_major, thread_count};
use crate::eval::Evaluator;
use crate::eval::Precision;
use crate::model::controller::{check_shared_dim, positions_to_gains, Gains};
use crate::model::cost::Metrics;
use crate::model::real::{Lanes, Lanes32, LANES, LANES32};
use crate::sim::chain::{ChainEnsemble, ChainLoop};
use crate::sim::group::GainSets;
use crate::sim::{Outputs, BLOCKS};

/// Checks that positions of `dim` numbers are gain sets of `cl`: shared (2 to 4) or, with
/// per-joint gains, k·N.
pub(crate) fn check_dim(cl: &ChainLoop, dim: usize) -> Result<()> {
    if !cl.controller.per_joint {
        return check_shared_dim(dim);
    }
    let (kind, n) = (cl.controller.kind, cl.joints());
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

/// Positions as the chain's gain sets: shared (a [`Gains`] per row, `shared`) or, with
/// per-joint gains, rows of k·N values.
pub(crate) fn sets<'a>(
    cl: &ChainLoop,
    x: &'a [f64],
    dim: usize,
    shared: &'a [Gains],
) -> GainSets<'a> {
    if cl.controller.per_joint {
        GainSets::PerJoint {
            rows: x,
            dim,
            joints: cl.joints(),
        }
    } else {
        GainSets::Shared(shared)
    }
}

/// Shared gain sets of positions (none with per-joint gains, whose rows are read in place).
pub(crate) fn positions_if_shared(cl: &ChainLoop, x: &[f64], dim: usize) -> Vec<Gains> {
    if cl.controller.per_joint {
        Vec::new()
    } else {
        positions_to_gains(x, dim)
    }
}

/// A URDF robot's closed loops on every CPU thread, in f64, on each plant of its ensemble;
/// the same bits at any thread count.
pub struct ChainEvaluator {
    plants: ChainEnsemble,
    /// f64 (the reference, on [`Lanes`]) or f32 (on [`Lanes32`]).
    precision: Precision,
    /// Plant 0 (the controller and gain layout every plant shares).
    cl: ChainLoop,
    pool: rayon::ThreadPool,
}

impl ChainEvaluator {
    /// The nominal plant alone; `threads = None` uses every hardware thread.
    pub fn new(cl: ChainLoop, threads: Option<usize>) -> Result<ChainEvaluator> {
        ChainEvaluator::with_plants(ChainEnsemble::nominal(cl), threads)
    }

    /// Every gain set on every plant of `plants`.
    pub fn with_plants(plants: ChainEnsemble, threads: Option<usize>) -> Result<ChainEvaluator> {
        ChainEvaluator::with_precision(plants, threads, Precision::F64)
    }

    /// Every gain set on every plant of `plants`, in `precision`: f64 is the reference, f32
    /// the same loop and articulated-body algorithm on 16 f32 lanes.
    pub fn with_precision(
        plants: ChainEnsemble,
        threads: Option<usize>,
        precision: Precision,
    ) -> Result<ChainEvaluator> {
        let n = thread_count(threads)?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map_err(|e| Error::config(format!("cannot start {n} threads: {e}")))?;
        let cl = plants.first().clone();
        Ok(ChainEvaluator {
            plants,
            precision,
            cl,
            pool,
        })
    }

    /// The (first plant's) closed loop it evaluates.
    pub fn closed_loop(&self) -> &ChainLoop {
        &self.cl
    }

    /// Its plants.
    pub fn ensemble(&self) -> &ChainEnsemble {
        &self.plants
    }

    /// Every gain set on every plant, gain-major (entry g·M + m).
    fn each<T: Copy + Send + Sync>(
        &self,
        gains: GainSets,
        fill: T,
        outputs: impl Fn(&mut [T]) -> Outputs + Sync,
    ) -> Result<Vec<T>> {
        let (p, m) = (gains.len(), self.plants.plants());
        let threads = self.pool.current_num_threads();
        let width = match self.precision {
            Precision::F64 => LANES,
            Precision::F32 => LANES32,
        };
        let chunk = p
            .div_ceil(threads)
            .next_multiple_of(width)
            .clamp(width, BLOCKS * width);
        let precision = self.precision;
        let run = |plant: usize, at: usize, o: &mut [T]| {
            let sets = gains.range(at, at + o.len());
            let cl = &self.plants.loops[plant];
            match precision {
                Precision::F64 => cl.simulate_group_as::<Lanes>(sets, outputs(o)),
                Precision::F32 => cl.simulate_group_as::<Lanes32>(sets, outputs(o)),
            }
        };
        plant_major(&self.pool, p, m, chunk, fill, run)
    }
}

impl Evaluator for ChainEvaluator {
    fn describe(&self) -> String {
        let m = self.plants.plants();
        let plants = if m > 1 {
            format!(", {m} plants")
        } else {
            String::new()
        };
        format!(
            "cpu ({}, {} threads), {} joints of '{}'{plants}",
            self.precision.name(),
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
        self.precision.name()
    }
    fn plants(&self) -> usize {
        self.plants.plants()
    }
    fn f64_reference(&self, threads: Option<usize>) -> Result<Option<Box<dyn Evaluator>>> {
        match self.precision {
            Precision::F32 => Ok(Some(Box::new(ChainEvaluator::with_plants(
                self.plants.clone(),
                threads,
            )?))),
            Precision::F64 => Ok(None),
        }
    }
    fn check_dim(&self, dim: usize) -> Result<()> {
        check_dim(&self.cl, dim)
    }
    fn evaluate_positions(&mut self, x: &[f64], dim: usize) -> Result<Vec<f64>> {
        let each = self.evaluate_positions_each(x, dim)?;
        Ok(self.plants.aggregate_each(&each))
    }
    fn evaluate_positions_each(&mut self, x: &[f64], dim: usize) -> Result<Vec<f64>> {
        self.check_dim(dim)?;
        let shared = positions_if_shared(&self.cl, x, dim);
        let sets = sets(&self.cl, x, dim, &shared);
        self.each(sets, f64::INFINITY, |f| Outputs {
            fitness: Some(f),
            metrics: None,
        })
    }
    fn evaluate(&mut self, gains: &[Gains]) -> Result<Vec<f64>> {
        let each = self.evaluate_each(gains)?;
        Ok(self.plants.aggregate_each(&each))
    }
    fn evaluate_positions_metrics(&mut self, x: &[f64], dim: usize) -> Result<Vec<Metrics>> {
        self.check_dim(dim)?;
        let shared = positions_if_shared(&self.cl, x, dim);
        let sets = sets(&self.cl, x, dim, &shared);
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
