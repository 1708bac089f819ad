//! What drives an [`Evaluator`](crate::eval::Evaluator), between the operations ([`crate::ops`])
//! and the evaluators ([`crate::eval`]): the PSO over gain sets, the controller kinds tuned
//! alike, nominal against robust tuning, and the throughput benchmark. Each takes evaluators
//! already built and a plain `PsoSettings`; building them from a robot and a config is
//! `ops`' work.
//!
//! - [`swarm`]: the PSO ([`crate::pso`]) driven by an evaluator: positions become gain sets,
//!   one batched call per iteration;
//! - [`kinds`]: every controller kind (RISE, SMC-sat, SMC, PD) tuned by the same PSO with the
//!   same seeds, evaluated and summarized;
//! - [`nominal_robust`]: the same seeds tuned on the nominal plant and on a training set,
//!   every best gain set evaluated on held-out plants;
//! - [`throughput`]: the benchmark's gain sets, timed batches and check against the CPU
//!   reference.

pub mod kinds;
pub mod nominal_robust;
pub mod swarm;
pub mod throughput;
