// Index loops mirror the WGSL shader, which has no iterators.
#![allow(clippy::needless_range_loop)]
#![warn(missing_docs)]

//! rise-pso: tunes the gains (ks, β1, α2) of a RISE feedback controller for a 3-DOF planar
//! arm by particle swarm optimization, evaluating every particle's closed loop in one batch.
//!
//! Data flows one way: [`config::Config`] → [`sim::ClosedLoop`] (validated plain data) →
//! [`pso`] asks an [`eval::Evaluator`] for a whole swarm's fitness per iteration. The command
//! line ([`cli`], one module per subcommand) parses flags, calls the library and hands the
//! results to [`report`], which prints and writes them.

pub mod bench;
pub mod cli;
pub mod config;
#[allow(missing_docs)] // documented separately
pub mod error;
pub mod eval;
pub mod files;
pub mod model;
#[allow(missing_docs)] // documented separately
pub mod pso;
pub mod report;
pub mod robust;
#[allow(missing_docs)] // documented separately
pub mod signals;
pub mod sim;
#[allow(missing_docs)] // documented separately
pub mod study;

pub use error::{Error, Result};
pub use eval::{Ensemble, Evaluator};
pub use model::rise::Gains;
