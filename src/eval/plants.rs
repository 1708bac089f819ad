//! [`Plants`]: what a backend is built from, whatever the robot's dynamics.

use std::sync::Arc;

use super::chain::ChainEvaluator;
use super::cpu::CpuEvaluator;
use super::gpu::{ChainGpuEvaluator, GpuContext, GpuEvaluator, GpuOptions};
use super::{Ensemble, Evaluator, Precision};
use crate::error::Result;
use crate::sim::chain::ChainEnsemble;
use crate::sim::{integrator_elsewhere, setpoint_elsewhere};

/// What a backend is built from: the plants of one robot, whatever its dynamics (the paper's
/// closed-form arm, an [`Ensemble`]; a chain read from a file, a [`ChainEnsemble`]). The
/// operations build every evaluator through this, so they never ask which robot it is.
pub trait Plants {
    /// How many plants each gain set is evaluated on.
    fn count(&self) -> usize;
    /// Their CPU evaluator on `threads` threads (None: every hardware thread), in
    /// `precision`.
    fn cpu(&self, threads: Option<usize>, precision: Precision) -> Result<Box<dyn Evaluator>>;
    /// Their GPU evaluator on the context `ctx`.
    fn gpu(&self, ctx: Arc<GpuContext>, options: GpuOptions) -> Result<Box<dyn Evaluator>>;
}

impl Plants for Ensemble {
    fn count(&self) -> usize {
        self.plants()
    }
    fn cpu(&self, threads: Option<usize>, precision: Precision) -> Result<Box<dyn Evaluator>> {
        if precision == Precision::F32 && self.first().setpoint_steps().is_some() {
            return Err(setpoint_elsewhere("the paper arm's f32 kernel"));
        }
        let integrator = self.first().scenario.integrator;
        if precision == Precision::F32 && !integrator.is_rk4() {
            return Err(integrator_elsewhere(
                integrator,
                "the paper arm's f32 kernel",
            ));
        }
        let ev = CpuEvaluator::with_precision(self.clone(), threads, precision)?;
        Ok(Box::new(ev))
    }
    fn gpu(&self, ctx: Arc<GpuContext>, options: GpuOptions) -> Result<Box<dyn Evaluator>> {
        if self.first().setpoint_steps().is_some() {
            return Err(setpoint_elsewhere("the GPU"));
        }
        let integrator = self.first().scenario.integrator;
        if !integrator.is_rk4() {
            return Err(integrator_elsewhere(
                integrator,
                "the paper arm's GPU kernels",
            ));
        }
        Ok(Box::new(GpuEvaluator::on(ctx, self.clone(), options)?))
    }
}

impl Plants for ChainEnsemble {
    fn count(&self) -> usize {
        self.plants()
    }
    fn cpu(&self, threads: Option<usize>, precision: Precision) -> Result<Box<dyn Evaluator>> {
        let ev = ChainEvaluator::with_precision(self.clone(), threads, precision)?;
        Ok(Box::new(ev))
    }
    fn gpu(&self, ctx: Arc<GpuContext>, options: GpuOptions) -> Result<Box<dyn Evaluator>> {
        if self.first().setpoint_steps().is_some() {
            return Err(setpoint_elsewhere("the GPU"));
        }
        Ok(Box::new(ChainGpuEvaluator::on(ctx, self.clone(), options)?))
    }
}
