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
    /// The device that evaluates: the GPU adapter's name, or the CPU.
    fn device(&self) -> String;
    /// `f64` or `f32`.
    fn precision(&self) -> &'static str;
    /// Allocates what a batch of `n` gain sets needs, so that a timed call measures the
    /// evaluation alone.
    fn prepare(&mut self, _n: usize) -> Result<()> {
        Ok(())
    }
    fn evaluate(&mut self, gains: &[Gains]) -> Result<Vec<f64>>;
}
