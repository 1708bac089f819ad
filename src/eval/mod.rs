//! The seam between the optimizer and the backends: one batched call per swarm.
//!
//! An [`Evaluator`] turns a slice of [`Gains`] into one fitness each (the MRSE of eq. 10, or
//! an aggregate over an [`Ensemble`] of plants). [`cpu::CpuEvaluator`] is the f64 reference;
//! [`gpu::GpuEvaluator`] runs the same closed loop as WGSL compute shaders. [`crate::pso`]
//! drives one, and so can any other optimizer (`examples/own_optimizer.rs`).

pub mod chain;
pub mod cpu;
pub mod gpu;
pub mod plants;

pub use plants::Plants;

use crate::error::Result;
use crate::model::controller::{check_shared_dim, positions_to_gains, Gains};
use crate::model::cost::Metrics;
pub use crate::sim::batch::{Ensemble, Precision};
/// Evaluates the fitness (MRSE, eq. 10, or the `[cost]`'s weighted sum) of many gain sets at
/// once.
///
/// One entry per gain set, in input order; a diverged run is `f64::INFINITY`, never NaN. On an
/// ensemble of M plants the fitness is the ensemble's aggregate of the M costs. An evaluator can
/// move to another thread (the Python binding runs it with the GIL released).
pub trait Evaluator: Send {
    /// A short description of the backend, e.g. `cpu (2 threads)`.
    fn describe(&self) -> String;
    /// The backend's name as the CLI spells it (`cpu`, `gpu`).
    fn backend(&self) -> &'static str;
    /// The device that evaluates: the GPU adapter's name, or the CPU.
    fn device(&self) -> String;
    /// `f64` or `f32`.
    fn precision(&self) -> &'static str;
    /// Closed loops one GPU invocation steps side by side; None on the CPU.
    fn loops_per_invocation(&self) -> Option<u32> {
        None
    }
    /// The paper arm's plants each gain set is evaluated on; None for a robot of another
    /// model (a URDF chain).
    fn ensemble(&self) -> Option<&Ensemble> {
        None
    }
    /// How many plants each gain set is evaluated on (the entries per gain set of
    /// [`Evaluator::evaluate_each`]).
    fn plants(&self) -> usize {
        self.ensemble().map_or(1, Ensemble::plants)
    }
    /// With an f32 backend, the f64 CPU reference on the same plants (same aggregate), on
    /// `threads` threads; None when this one computes in f64 already. f32 costs differ from
    /// f64 by up to about 1 % near the optimum, and a swarm keeps its luckiest evaluation
    /// (docs/accuracy.md, "What f32 means for a PSO"), so tuned gains are also given, or
    /// checked, as the reference computes them.
    fn f64_reference(&self, _threads: Option<usize>) -> Result<Option<Box<dyn Evaluator>>> {
        Ok(None)
    }
    /// Allocates what a batch of `n` gain sets needs, so that a timed call measures the
    /// evaluation alone.
    fn prepare(&mut self, _n: usize) -> Result<()> {
        Ok(())
    }
    /// The MRSE of every gain set on every plant, gain-major: entry g·M + m is gain set g on
    /// plant m.
    fn evaluate_each(&mut self, gains: &[Gains]) -> Result<Vec<f64>>;
    /// The metrics (`model::cost`) of every gain set on every plant, gain-major like
    /// [`Evaluator::evaluate_each`], computed where the fitness is (on the device for the GPU).
    fn evaluate_metrics(&mut self, gains: &[Gains]) -> Result<Vec<Metrics>>;
    /// Checks that an optimizer's positions of `dim` numbers are gain sets of this evaluator:
    /// by default 2 to 4 (a [`Gains`]; the other layouts are a URDF robot's per-joint gains).
    fn check_dim(&self, dim: usize) -> Result<()> {
        check_shared_dim(dim)
    }
    /// The fitness of positions as an optimizer holds them, rows of `dim` numbers one after
    /// another (see [`Evaluator::check_dim`]); by default each row is a [`Gains`].
    fn evaluate_positions(&mut self, x: &[f64], dim: usize) -> Result<Vec<f64>> {
        self.evaluate(&positions_to_gains(x, dim))
    }
    /// The cost of positions on every plant, gain-major, as [`Evaluator::evaluate_each`].
    fn evaluate_positions_each(&mut self, x: &[f64], dim: usize) -> Result<Vec<f64>> {
        self.evaluate_each(&positions_to_gains(x, dim))
    }
    /// The metrics of positions on every plant, as [`Evaluator::evaluate_metrics`].
    fn evaluate_positions_metrics(&mut self, x: &[f64], dim: usize) -> Result<Vec<Metrics>> {
        self.evaluate_metrics(&positions_to_gains(x, dim))
    }
    /// The fitness of every gain set.
    fn evaluate(&mut self, gains: &[Gains]) -> Result<Vec<f64>> {
        let each = self.evaluate_each(gains)?;
        Ok(match self.ensemble() {
            Some(e) => e.aggregate_each(&each),
            None => each,
        })
    }
}
