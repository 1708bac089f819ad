//! The seam between the optimizer and the backends: one batched call per swarm.
//!
//! An [`Evaluator`] turns a slice of [`Gains`] into one fitness each (the MRSE of eq. 10, or
//! an aggregate over an [`Ensemble`] of plants). [`cpu::CpuEvaluator`] is the f64 reference;
//! [`gpu::GpuEvaluator`] runs the same closed loop as WGSL compute shaders. [`crate::pso`]
//! drives one, and so can any other optimizer (`examples/own_optimizer.rs`).

pub mod cpu;
pub mod gpu;
pub(crate) mod tables;

use crate::error::{Error, Result};
use crate::model::cost::Metrics;
use crate::model::rise::Gains;
use crate::model::uncertainty::Aggregate;
use crate::sim::ClosedLoop;

use serde::Serialize;

/// Floating-point width of a backend: the shader's `real`, or the CPU's numbers (f64 for the
/// reference, f32 for the twin of the shader in [`crate::sim_f32`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// 32-bit: every GPU has it; on the CPU, the shader's deviation form on 16 (or 8) lanes.
    F32,
    /// 64-bit: needs SHADER_F64 on the adapter; on the CPU, the reference.
    F64,
}

impl Precision {
    /// `f32` or `f64`, as the CLI and the reports spell it.
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }
    pub(crate) fn bytes(self) -> u64 {
        match self {
            Precision::F32 => 4,
            Precision::F64 => 8,
        }
    }
    /// f64 values as the shader's `real`, little-endian bytes.
    pub(crate) fn pack(self, v: &[f64]) -> Vec<u8> {
        match self {
            Precision::F32 => {
                let f: Vec<f32> = v.iter().map(|&x| x as f32).collect();
                bytemuck::cast_slice(&f).to_vec()
            }
            Precision::F64 => bytemuck::cast_slice(v).to_vec(),
        }
    }
    pub(crate) fn unpack(self, b: &[u8]) -> Vec<f64> {
        match self {
            Precision::F32 => bytemuck::pod_collect_to_vec::<u8, f32>(b)
                .into_iter()
                .map(f64::from)
                .collect(),
            Precision::F64 => bytemuck::pod_collect_to_vec::<u8, f64>(b),
        }
    }
}

/// The plants every gain set is evaluated on, and how their costs become one fitness.
///
/// The nominal case is one plant. With an uncertainty set the M closed loops share the
/// controller, the desired trajectory, the step, the horizon and the divergence bound; they
/// differ in the arm's parameters, the disturbance and the initial state.
#[derive(Clone, Debug)]
pub struct Ensemble {
    /// The M closed loops, plant 0 first.
    pub loops: Vec<ClosedLoop>,
    /// How the M MRSEs of one gain set become its fitness (mean, worst, mean + k·std).
    pub aggregate: Aggregate,
}

impl Ensemble {
    /// The nominal plant alone: the fitness is its MRSE.
    pub fn nominal(cl: ClosedLoop) -> Ensemble {
        Ensemble {
            loops: vec![cl],
            aggregate: Aggregate::Mean,
        }
    }

    /// M plants with one aggregate; refuses an empty list and plants that differ from plant 0
    /// in what they must share (controller, step, horizon, desired trajectory, divergence
    /// bound).
    pub fn new(loops: Vec<ClosedLoop>, aggregate: Aggregate) -> Result<Ensemble> {
        let Some(first) = loops.first() else {
            return Err(Error::config("an ensemble needs at least one plant"));
        };
        let (a, c) = (&first.scenario, &first.controller);
        for (k, cl) in loops.iter().enumerate() {
            let s = &cl.scenario;
            if s.dt != a.dt
                || s.steps() != a.steps()
                || s.desired != a.desired
                || s.divergence_bound != a.divergence_bound
                || cl.controller != *c
                || cl.cost != first.cost
            {
                return Err(Error::config(format!(
                    "plant {k} differs from plant 0 in the controller, cost, step, horizon, desired trajectory or divergence bound"
                )));
            }
        }
        Ok(Ensemble { loops, aggregate })
    }

    /// M, the number of plants.
    pub fn plants(&self) -> usize {
        self.loops.len()
    }

    /// N = T/dt, the steps of every plant's run.
    pub fn steps(&self) -> u64 {
        self.loops[0].steps()
    }

    /// The first plant: the nominal one unless an uncertainty set says otherwise.
    pub fn first(&self) -> &ClosedLoop {
        &self.loops[0]
    }

    /// One fitness per gain set from the gain-major costs of [`Evaluator::evaluate_each`].
    pub fn aggregate_each(&self, each: &[f64]) -> Vec<f64> {
        let m = self.plants();
        if m == 1 {
            return each.to_vec();
        }
        each.chunks_exact(m)
            .map(|c| self.aggregate.apply(c))
            .collect()
    }
}

/// Entry g·M + m from a plant-major batch (entry m·P + g), the order the backends integrate in.
pub(crate) fn gain_major<T: Copy>(by_plant: &[T], gains: usize, plants: usize) -> Vec<T> {
    (0..gains * plants)
        .map(|k| by_plant[(k % plants) * gains + k / plants])
        .collect()
}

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
    /// The plants each gain set is evaluated on.
    fn ensemble(&self) -> &Ensemble;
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
    /// The fitness of every gain set.
    fn evaluate(&mut self, gains: &[Gains]) -> Result<Vec<f64>> {
        let each = self.evaluate_each(gains)?;
        Ok(self.ensemble().aggregate_each(&each))
    }
}

/// With an f32 evaluator, the f64 CPU reference on the same plants (same aggregate); `None`
/// when `ev` computes in f64 already. f32 costs differ from f64 by up to about 1 % near the
/// optimum, and a swarm keeps its luckiest evaluation (docs/accuracy.md, "What f32 means for a PSO"), so tuned
/// gains are also given, or checked, as the reference computes them.
pub fn f64_reference(
    ev: &dyn Evaluator,
    threads: Option<usize>,
) -> Result<Option<cpu::CpuEvaluator>> {
    if ev.precision() != "f32" {
        return Ok(None);
    }
    Ok(Some(cpu::CpuEvaluator::with_ensemble(
        ev.ensemble().clone(),
        threads,
    )?))
}

/// The fitness of `gains` on [`f64_reference`], if `ev` has one.
pub fn f64_reference_costs(
    ev: &dyn Evaluator,
    gains: &[Gains],
    threads: Option<usize>,
) -> Result<Option<Vec<f64>>> {
    f64_reference(ev, threads)?
        .map(|mut cpu| cpu.evaluate(gains))
        .transpose()
}
