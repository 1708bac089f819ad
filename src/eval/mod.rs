//! The seam between the optimizer and the backends: one batched call per swarm.

pub mod cpu;
pub mod gpu;

use crate::error::Result;
use crate::model::rise::Gains;

/// Evaluates the fitness (MRSE, eq. 10) of many gain sets at once.
///
/// The returned vector has one entry per gain set, in input order; a diverged run is
/// `f64::INFINITY`, never NaN.
pub trait Evaluator {
    /// A short description of the backend, e.g. `cpu (2 threads)`.
    fn describe(&self) -> String;
    /// The backend's name as the CLI spells it (`cpu`, `gpu`).
    fn backend(&self) -> &'static str;
    fn evaluate(&mut self, gains: &[Gains]) -> Result<Vec<f64>>;
}
