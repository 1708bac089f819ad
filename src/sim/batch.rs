//! What every backend is handed: the [`Ensemble`] of plants a batch is evaluated on, and the
//! [`Precision`] it computes in.

use serde::Serialize;

use crate::choice::Choice;
use crate::error::{Error, Result};
use crate::model::uncertainty::Aggregate;
use crate::sim::ClosedLoop;

/// Floating-point width of a backend: the shader's `real`, or the CPU's numbers (f64 for the
/// reference, f32 for the twin of the shader in `crate::sim_f32`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// 32-bit: every GPU has it; on the CPU, 16 (or 8) f32 lanes: the shader's deviation form for
    /// the paper's arm, the reference's own loop for a URDF robot.
    F32,
    /// 64-bit: needs SHADER_F64 on the adapter; on the CPU, the reference.
    F64,
}

impl Choice for Precision {
    const ALL: &'static [Self] = &[Precision::F32, Precision::F64];
    fn name(self) -> &'static str {
        Precision::name(self)
    }
    fn help(self) -> Option<&'static str> {
        Some(match self {
            Precision::F32 => "32-bit: every GPU has it; on the CPU, 16 (or 8) f32 lanes (the paper's arm: the shader's deviation form; a URDF robot: the reference's loop)",
            Precision::F64 => "64-bit: needs SHADER_F64 on the adapter; on the CPU, the reference",
        })
    }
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

    /// One fitness per gain set from the gain-major costs of `Evaluator::evaluate_each`.
    pub fn aggregate_each(&self, each: &[f64]) -> Vec<f64> {
        self.aggregate.each(each, self.plants())
    }
}

/// Entry g·M + m from a plant-major batch (entry m·P + g), the order the backends integrate in.
pub(crate) fn gain_major<T: Copy>(by_plant: &[T], gains: usize, plants: usize) -> Vec<T> {
    (0..gains * plants)
        .map(|k| by_plant[(k % plants) * gains + k / plants])
        .collect()
}
