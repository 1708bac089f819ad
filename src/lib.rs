// Index loops mirror the WGSL shader, which has no iterators.
#![allow(clippy::needless_range_loop)]
#![warn(missing_docs)]

//! rise-pso: tunes the gains of a serial robot arm's feedback controller by particle swarm
//! optimization, evaluating every particle's closed loop in one batch. The arm is the paper's
//! planar three-link arm in its closed form, or any serial chain read from a URDF file (1 to
//! 12 joints, by the articulated-body algorithm); the controller is RISE, PD or a sliding mode
//! (SMC, SMC-sat); the closed loops run on the CPU in f64 (the reference) or f32, or in WGSL
//! compute shaders on a GPU through wgpu.
//!
//! It starts from, and reproduces, *Optimal Design of a RISE Feedback Controller for a 3-DOF
//! Robot Manipulator Using Particle Swarm Optimization*: the arm M(q)q̈ + C(q,q̇)q̇ + G(q) + τ_d = τ (eq. 1) with
//! the parameters of Table 1, tracking q_d = [sin t, cos t, sin(t + π/3)] under the
//! disturbance τ_d = [0.2 sin 2t, 0.1 cos 2t, 0.1 sin t] (Section V), driven by the RISE law
//! τ = (ks+1)(e2 − e2(0)) + ∫[(ks+1)α2 e2 + β1 sgn(e2)] (eq. 8); a PSO with the constriction
//! coefficients of eqs. (11)–(12) and the settings of Table 2 minimizes the mean of the root
//! squared tracking error, the MRSE of eq. (10), over the box [0, 30]³.
//!
//! Data flows one way: [`config::Config`] → [`sim::ClosedLoop`] (validated plain data) →
//! [`pso`] asks an [`eval::Evaluator`] for a whole swarm's fitness per iteration. The
//! operations both front ends share ([`ops`]: tune, study, compare, paper, building an
//! evaluator) take plain option structs; the command line ([`cli`], one module per
//! subcommand) parses flags into them, calls the library and hands the results to [`report`],
//! which prints and writes them; the Python binding builds the same options from keyword
//! arguments.
//!
//! - [`model`]: the paper's arm (Section II) and a chain read from a URDF, the controllers
//!   (Section III and its rivals), the scenario (Section V) and the perturbed plants of an
//!   uncertainty set, as plain data and pure functions;
//! - [`sim`]: the closed loop integrated by RK4, and its MRSE (eq. 10), in f64;
//! - [`eval`]: the [`Evaluator`] seam, with the CPU reference [`eval::cpu::CpuEvaluator`] and the
//!   wgpu backend [`eval::gpu::GpuEvaluator`];
//! - [`pso`]: the swarm of Section IV (eq. 9), ask/tell: a pure optimizer of positions and
//!   costs;
//! - [`drive`]: what drives an evaluator: the PSO over gain sets ([`drive::swarm`]), the
//!   controllers against each other ([`drive::kinds`]), nominal against robust tuning on
//!   held-out plants ([`drive::nominal_robust`]) and the throughput benchmark
//!   ([`drive::throughput`]); [`study`]: many seeded runs in one batch;
//! - [`config`], [`files`], [`signals`], [`error`]: the TOML configuration, the files read and
//!   written, stopping on SIGTERM/SIGINT, and the error type.
//!
//! # Example
//!
//! The paper's closed loop (on a 1 s horizon instead of 10 s, so that it runs fast), a batch
//! of gain sets on the CPU backend, then a small PSO over the paper's box:
//!
//! ```
//! use rise_pso::config::Config;
//! use rise_pso::eval::cpu::CpuEvaluator;
//! use rise_pso::drive::swarm;
//! use rise_pso::{Evaluator, Gains};
//!
//! # fn main() -> rise_pso::Result<()> {
//! let mut cfg = Config::default(); // Table 1, Section V, Table 2
//! cfg.scenario.horizon = 1.0; // T [s]; dt stays 1 ms
//! let mut ev = CpuEvaluator::new(cfg.closed_loop()?, None)?;
//!
//! // One batched call: the MRSE (eq. 10) of each gain set, +∞ for a diverged run.
//! let gains = [
//!     Gains::PAPER, // Table 3: (25.32, 16.7, 29.3)
//!     Gains::new(10.0, 5.0, 20.0),
//!     Gains::new(1.0, 1.0, 1.0),
//! ];
//! let mrse = ev.evaluate(&gains)?;
//! assert_eq!(mrse.len(), gains.len());
//! assert!(mrse.iter().all(|m| !m.is_nan()));
//! assert!(mrse[0].is_finite());
//!
//! // A PSO of 10 particles and 5 iterations (Table 2 has 20 and 50): one batch per iteration.
//! cfg.pso.particles = 10;
//! cfg.pso.iterations = 5;
//! let r = swarm::tune(&cfg.pso, 7, &mut ev, None, |_, _| {})?;
//! let best = Gains::from_slice(&r.best);
//! println!("best (ks, beta1, alpha2) = ({best}), MRSE {:.4e}", r.best_cost);
//!
//! // The history is the best cost so far, one entry per iteration: it never goes up.
//! assert_eq!(r.history.len(), 5);
//! assert!(r.history.windows(2).all(|w| w[1] <= w[0]));
//! assert!(r.best_cost.is_finite() && r.best_cost <= r.history[0]);
//! // The CPU backend is deterministic: the best gains evaluate to the best cost again.
//! assert_eq!(ev.evaluate(&[best])?[0], r.best_cost);
//! # Ok(())
//! # }
//! ```
//!
//! Any other optimizer can drive an [`Evaluator`] the same way: `examples/own_optimizer.rs`
//! is a seeded random search in a few lines.

pub mod choice;
pub mod cli;
pub mod config;
pub mod drive;
pub mod error;
pub mod eval;
pub mod export;
pub mod files;
mod isa;
pub mod model;
pub mod ops;
pub mod pso;
pub mod report;
pub mod signals;
pub mod sim;
pub mod sim_f32;
pub mod study;

pub use error::{Error, Result};
pub use eval::{Ensemble, Evaluator};
pub use model::controller::Gains;
