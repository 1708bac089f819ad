//! The GPU backend: `shaders/closed_loop.wgsl` through wgpu, one invocation per gain set.
//!
//! Made once and reused across PSO iterations: instance, adapter, device, pipeline, buffers.
//! Buffers grow only when a batch needs more room. A batch is split into chunks that fit the
//! adapter's storage-binding and workgroup limits; a horizon into dispatches of bounded work,
//! with the state kept on the device between them. Only the fitness comes back.
//!
//! One file per job:
//! - `adapter.rs`: the wgpu instance (with a private XDG_RUNTIME_DIR where the process has
//!   none), the adapters it finds, their ranking and the choice among them;
//! - `context.rs`: [`GpuContext`]: the device and queue, its error scopes, the shader's parts
//!   and the pipelines compiled from them;
//! - `tables.rs`: what the host computes in f64 for the shader: `Params`, the plants' records,
//!   the reference and τ_nom tables;
//! - `buffers.rs`: the evaluator's buffers, their growth and the read-back;
//! - `dispatch.rs`: the kernel's shape, chunks of a batch, dispatches of a horizon;
//! - `check.rs`: the `sin_cos` check kernel.

mod adapter;
mod buffers;
mod chain;
mod check;
mod context;
mod dispatch;
pub mod shader;
mod tables;

use std::sync::Arc;
use std::time::Duration;

pub use crate::eval::Precision;
pub use adapter::{list_adapters, AdapterSummary};
pub use chain::ChainGpuEvaluator;
pub use context::GpuContext;

use crate::error::{Error, Result};
use crate::eval::cpu::CpuEvaluator;
use crate::eval::{Ensemble, Evaluator};
use crate::model::controller::Gains;
use crate::model::cost::Metrics;
use crate::sim::ClosedLoop;

/// Floating-point operations of one particle-step of the shader (one RK4 step of the
/// deviation form, the divergence test, the MRSE term and the stage defects derived from the
/// table) with the f32 and the f64 prelude,
/// counted in its IR by `tests/shader_flops.rs` with the rules of the CPU count; the CPU
/// reference's is [`crate::sim::FLOPS_PER_PARTICLE_STEP`].
pub const SHADER_F32_FLOPS_PER_PARTICLE_STEP: u64 = 1773;
/// [`SHADER_F32_FLOPS_PER_PARTICLE_STEP`] with the f64 prelude.
pub const SHADER_F64_FLOPS_PER_PARTICLE_STEP: u64 = 2001;

/// How the GPU backend is set up.
#[derive(Clone, Debug)]
pub struct GpuOptions {
    /// The shader's floating-point width (f64 needs SHADER_F64 on the adapter).
    pub precision: Precision,
    /// Pick the adapter whose name contains this (case-insensitive).
    pub adapter: Option<String>,
    /// Cap on gain sets per chunk (default: what the adapter's limits allow).
    pub max_chunk: Option<usize>,
    /// Cap on the steps the reference tables hold (default: what fits; tests use it to
    /// exercise refills).
    pub max_table_steps: Option<u64>,
    /// Particle-steps per dispatch, so no single dispatch runs for seconds.
    pub work_per_dispatch: u64,
    /// Longest wait for one dispatch before the backend gives up.
    pub timeout: Duration,
    /// Invocations per workgroup of the closed-loop kernel.
    pub workgroup_size: u32,
    /// Closed loops each invocation steps: 1 or 4 (the shader's lane file lanes1.wgsl or
    /// lanes2.wgsl). Default: 4 on a CPU adapter (lavapipe, llvmpipe), where independent chains
    /// of arithmetic keep the core busy, 1 on a GPU.
    pub loops_per_invocation: Option<u32>,
}

impl Default for GpuOptions {
    fn default() -> Self {
        GpuOptions {
            precision: Precision::F32,
            adapter: None,
            max_chunk: None,
            max_table_steps: None,
            work_per_dispatch: 1 << 26,
            timeout: Duration::from_secs(120),
            workgroup_size: 64,
            loops_per_invocation: None,
        }
    }
}

/// The closed loops of a batch, in WGSL: the paper's kernel (`closed_loop`), or the real arm's
/// (`closed_loop_arm`, which also computes the metrics) when a torque limit, a sample period
/// or a `[cost]` other than the MRSE is set.
pub struct GpuEvaluator {
    ctx: Arc<GpuContext>,
    ensemble: Ensemble,
    opts: GpuOptions,
    pipeline: wgpu::ComputePipeline,
    bgl: wgpu::BindGroupLayout,
    /// Made once: Params, the segment, the tables, the plants.
    fixed: buffers::Fixed,
    /// Steps the tables hold, and the step they start at now.
    table_steps: u64,
    table_step0: Option<u64>,
    /// Gain sets per chunk (each on every plant).
    chunk_cap: usize,
    /// 1 or 4: which entry point runs (see GpuOptions::loops_per_invocation).
    loops_per_invocation: u32,
    /// What a chunk needs; grown on demand.
    buffers: Option<buffers::Buffers>,
    /// Whether the pipeline is the real arm's kernel.
    arm: bool,
    /// The real-arm kernel on the same plants, for the metrics of a paper closed loop (made on
    /// first use).
    metrics_twin: Option<Box<GpuEvaluator>>,
}

impl GpuEvaluator {
    /// The nominal plant.
    pub fn new(cl: ClosedLoop, opts: GpuOptions) -> Result<GpuEvaluator> {
        GpuEvaluator::with_ensemble(Ensemble::nominal(cl), opts)
    }

    /// Every gain set on every plant of `ensemble`, P × M closed loops per dispatch, on a
    /// context of its own (`opts.adapter`).
    pub fn with_ensemble(ensemble: Ensemble, opts: GpuOptions) -> Result<GpuEvaluator> {
        let ctx = GpuContext::new(opts.adapter.as_deref(), opts.precision == Precision::F64)?;
        GpuEvaluator::on(Arc::new(ctx), ensemble, opts)
    }

    /// The same on a shared context (`opts.adapter` is then the context's business).
    pub fn on(ctx: Arc<GpuContext>, ensemble: Ensemble, opts: GpuOptions) -> Result<GpuEvaluator> {
        let arm = !ensemble.first().is_paper_loop();
        GpuEvaluator::build(ctx, ensemble, opts, arm)
    }

    /// With the paper's kernel, or with the real arm's (`arm`, which any closed loop may run).
    fn build(
        ctx: Arc<GpuContext>,
        ensemble: Ensemble,
        opts: GpuOptions,
        arm: bool,
    ) -> Result<GpuEvaluator> {
        let p = opts.precision;
        if p == Precision::F64 && !ctx.f64 {
            return Err(Error::device(format!(
                "{} was opened without f64 shaders",
                ctx.adapter.name
            )));
        }
        // The kernel's shape, and the pipeline compiled for it.
        let wg = dispatch::workgroup_size(&ctx, opts.workgroup_size)?;
        let loops_per_invocation = dispatch::loops_per_invocation(&ctx, opts.loops_per_invocation)?;
        let lanes: &[&str] = if loops_per_invocation == 4 {
            &["LANES4"]
        } else {
            &[]
        };
        let (pipeline, bgl) = if arm {
            let c = &ensemble.first().controller;
            let flag = |b: bool| f64::from(u8::from(b));
            ctx.pipeline(
                p,
                "arm",
                lanes,
                "closed_loop_arm",
                &[
                    ("WORKGROUP_SIZE", f64::from(wg)),
                    ("KIND", f64::from(c.kind.shader_index())),
                    ("LIMITED", flag(c.torque_limit.is_some())),
                    (
                        "ANTI_WINDUP",
                        flag(c.anti_windup == crate::model::controller::AntiWindup::Conditional),
                    ),
                    ("SAMPLED", flag(c.sample_period.is_some())),
                    ("NOISY", flag(ensemble.first().noise.is_some())),
                ],
            )?
        } else {
            ctx.pipeline(
                p,
                "closed_loop",
                lanes,
                "closed_loop",
                &[("WORKGROUP_SIZE", f64::from(wg))],
            )?
        };
        // What the shader reads once, and the steps the tables hold.
        let m = ensemble.plants();
        let params = tables::params(&ensemble, p);
        let plant_params = tables::plant_params(&ensemble);
        let table_steps = tables::table_steps(&ensemble, p, &ctx.limits, opts.max_table_steps)?;
        let mut fixed = buffers::Fixed::new(&ctx, p, &params, &plant_params, table_steps, m)?;
        if arm {
            fixed.arm = Some(buffers::ArmFixed::new(&ctx, p, &ensemble)?);
        }
        // Gain sets per chunk.
        let chunk_cap = dispatch::chunk_capacity(
            &ctx,
            p,
            m,
            buffers::state_reals(arm),
            wg,
            loops_per_invocation,
            opts.max_chunk,
        )?;
        let mut ev = GpuEvaluator {
            ctx,
            ensemble,
            opts,
            pipeline,
            bgl,
            fixed,
            table_steps,
            table_step0: None,
            chunk_cap,
            loops_per_invocation,
            buffers: None,
            arm,
            metrics_twin: None,
        };
        ev.fill_table(0)?;
        Ok(ev)
    }

    /// The adapter this evaluator's context opened.
    pub fn adapter(&self) -> &AdapterSummary {
        &self.ctx.adapter
    }
    /// The shader's floating-point width.
    pub fn precision(&self) -> Precision {
        self.opts.precision
    }
    /// Gain sets per chunk (each on every plant).
    pub fn chunk_capacity(&self) -> usize {
        self.chunk_cap
    }
    /// Steps the reference tables hold before a refill.
    pub fn table_steps(&self) -> u64 {
        self.table_steps
    }
}

impl Evaluator for GpuEvaluator {
    fn describe(&self) -> String {
        format!(
            "gpu ({}, {} on {}, {})",
            self.opts.precision.name(),
            self.ctx.adapter.name,
            self.ctx.adapter.backend,
            self.ctx.adapter.device_type
        )
    }
    fn backend(&self) -> &'static str {
        "gpu"
    }
    fn device(&self) -> String {
        format!(
            "{} ({}, {})",
            self.ctx.adapter.name, self.ctx.adapter.backend, self.ctx.adapter.device_type
        )
    }
    fn precision(&self) -> &'static str {
        self.opts.precision.name()
    }
    fn loops_per_invocation(&self) -> Option<u32> {
        Some(self.loops_per_invocation)
    }
    fn ensemble(&self) -> Option<&Ensemble> {
        Some(&self.ensemble)
    }
    fn f64_reference(&self, threads: Option<usize>) -> Result<Option<Box<dyn Evaluator>>> {
        match self.opts.precision {
            Precision::F32 => Ok(Some(Box::new(CpuEvaluator::with_ensemble(
                self.ensemble.clone(),
                threads,
            )?))),
            Precision::F64 => Ok(None),
        }
    }
    fn prepare(&mut self, n: usize) -> Result<()> {
        self.ensure_capacity(n.min(self.chunk_cap))
    }
    fn evaluate_each(&mut self, gains: &[Gains]) -> Result<Vec<f64>> {
        let mut out = Vec::with_capacity(gains.len() * self.ensemble.plants());
        let cap = self.chunk_cap;
        for chunk in gains.chunks(cap) {
            self.evaluate_chunk(chunk, &mut out, None)?;
        }
        Ok(out)
    }
    fn evaluate_metrics(&mut self, gains: &[Gains]) -> Result<Vec<Metrics>> {
        if !self.arm {
            if self.metrics_twin.is_none() {
                let twin = GpuEvaluator::build(
                    self.ctx.clone(),
                    self.ensemble.clone(),
                    self.opts.clone(),
                    true,
                )?;
                self.metrics_twin = Some(Box::new(twin));
            }
            if let Some(twin) = self.metrics_twin.as_mut() {
                return twin.evaluate_metrics(gains);
            }
        }
        let n = gains.len() * self.ensemble.plants();
        let mut fitness = Vec::with_capacity(n);
        let mut metrics = Vec::with_capacity(n);
        let cap = self.chunk_cap;
        for chunk in gains.chunks(cap) {
            self.evaluate_chunk(chunk, &mut fitness, Some(&mut metrics))?;
        }
        Ok(metrics)
    }
}
