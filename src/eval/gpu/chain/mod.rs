//! A URDF robot on the GPU: `shaders/chain.wgsl` through wgpu, one invocation per closed loop
//! (plant, gain set), every plant of a [`ChainEnsemble`] in one dispatch.
//!
//! What the host computes, in f64, for the kernel (`ChainLoop::device_*`): each plant's link
//! table and initial state, the reference (q_d, q̇_d at every step and half step), each
//! plant's disturbance, each plant's sensor noise. The reference tables hold a window of steps
//! and are refilled as the horizon goes on, as the paper's kernel's are; a batch goes in chunks
//! that fit the adapter's limits, a horizon in dispatches of bounded work with the state kept
//! on the device. Only the fitness (and, when asked, the metrics) comes back.

use std::sync::Arc;

mod setup;

use super::buffers::METRICS;
use super::context::GpuContext;
use super::dispatch::{self, run_horizon, Horizon, Kernel};
use super::{GpuOptions, Precision};
use crate::error::{Error, Result};
use crate::eval::chain::{check_dim, positions_if_shared, sets};
use crate::eval::Evaluator;
use crate::model::controller::Gains;
use crate::model::cost::Metrics;
use crate::sim::chain::{ChainEnsemble, ChainLoop};
use crate::sim::group::GainSets;
use crate::sim::records::ChainCounts;
use setup::{check_options, chunk_capacity, sensor_noise, table_steps, Buffers, Shared};

/// Steps per dispatch on a CPU adapter. llvmpipe (lavapipe) ends every loop of an invocation
/// once the invocation has run 65535 loop iterations in all (`LP_MAX_TGSI_LOOP_ITERATIONS`,
/// its guard against shaders that never end), silently: a dispatch must stay below that.
/// The kernel's loops over the joints that the compiler does not unroll count too; this
/// bounds them all, 32 per joint and step (the step loop, the stages' laws and
/// articulated-body passes, the update, a sample, the norm, the metrics, the bound and the
/// reference), plus the loops that load and store the state.
fn cpu_adapter_steps(n: usize) -> u64 {
    let n = n as u64;
    ((65535 - 16 * n - 64) / (32 * n + 8)).max(1)
}

/// The pipeline of one set of features (the fitness alone, or the metrics too).
struct Pipeline {
    pipeline: wgpu::ComputePipeline,
    bgl: wgpu::BindGroupLayout,
}

/// A URDF robot's closed loops in WGSL, in f32 or f64.
pub struct ChainGpuEvaluator {
    ctx: Arc<GpuContext>,
    plants: ChainEnsemble,
    opts: GpuOptions,
    /// Fitness only ([0]: metrics only where the cost needs them) and with the metrics ([1]).
    pipelines: [Option<Pipeline>; 2],
    params: wgpu::Buffer,
    segment: wgpu::Buffer,
    counts: wgpu::Buffer,
    table: wgpu::Buffer,
    plant_buf: wgpu::Buffer,
    disturbance: wgpu::Buffer,
    noise: wgpu::Buffer,
    noise_samples: u64,
    table_steps: u64,
    table_step0: Option<u64>,
    chunk_cap: usize,
    buffers: Option<Buffers>,
}

impl ChainGpuEvaluator {
    /// Every gain set on every plant of `plants`, on a context of its own.
    pub fn new(plants: ChainEnsemble, opts: GpuOptions) -> Result<ChainGpuEvaluator> {
        let ctx = GpuContext::new(opts.adapter.as_deref(), opts.precision == Precision::F64)?;
        ChainGpuEvaluator::on(Arc::new(ctx), plants, opts)
    }

    /// The same on a shared context.
    pub fn on(
        ctx: Arc<GpuContext>,
        plants: ChainEnsemble,
        opts: GpuOptions,
    ) -> Result<ChainGpuEvaluator> {
        check_options(&ctx, &opts)?;
        let table_steps = table_steps(&ctx, &plants, &opts)?;
        let (noise, noise_samples) = sensor_noise(&ctx, &plants, opts.precision.bytes())?;
        let Shared {
            params,
            segment,
            counts,
            table,
            plant_buf,
            disturbance,
            noise,
        } = Shared::new(&ctx, &plants, opts.precision, table_steps, &noise)?;
        let cl = plants.first();
        let chunk_cap = chunk_capacity(&ctx, &opts, cl.joints(), plants.plants())?;
        let mut ev = ChainGpuEvaluator {
            ctx,
            plants,
            opts,
            pipelines: [None, None],
            params,
            segment,
            counts,
            table,
            plant_buf,
            disturbance,
            noise,
            noise_samples,
            table_steps,
            table_step0: None,
            chunk_cap,
            buffers: None,
        };
        ev.pipeline(false)?;
        ev.fill_table(0)?;
        Ok(ev)
    }

    /// The first plant's closed loop.
    pub fn closed_loop(&self) -> &ChainLoop {
        self.plants.first()
    }

    /// Gain sets per chunk.
    pub fn chunk_capacity(&self) -> usize {
        self.chunk_cap
    }

    /// Steps the reference tables hold before a refill.
    pub fn table_steps(&self) -> u64 {
        self.table_steps
    }

    /// The kernel with the metrics (`metrics`) or the fitness alone, compiled on first use.
    fn pipeline(&mut self, metrics: bool) -> Result<usize> {
        let cl = self.plants.first();
        let k = usize::from(metrics || !cl.cost.is_mrse());
        if self.pipelines[k].is_some() {
            return Ok(k);
        }
        let c = &cl.controller;
        let flag = |b: bool| f64::from(u8::from(b));
        let p = self.opts.precision;
        let header = super::shader::constant("NJ", cl.joints());
        let (pipeline, bgl) = self.ctx.pipeline_with(
            p,
            &header,
            "chain",
            &[],
            "closed_loop_chain",
            &[
                ("WORKGROUP_SIZE", f64::from(self.opts.workgroup_size)),
                ("KIND", f64::from(c.kind.shader_index())),
                ("LIMITED", flag(c.torque_limit.is_some())),
                (
                    "ANTI_WINDUP",
                    flag(c.anti_windup && c.torque_limit.is_some()),
                ),
                ("SAMPLED", flag(c.sample_period.is_some())),
                ("NOISY", flag(cl.device_noise().is_some())),
                ("DISTURBED", flag(cl.disturbed())),
                ("METRICS", flag(k == 1)),
                ("KAHAN", flag(p == Precision::F32)),
                ("INTEGRATOR", f64::from(cl.task.integrator.shader_index())),
            ],
        )?;
        self.pipelines[k] = Some(Pipeline { pipeline, bgl });
        Ok(k)
    }

    /// Makes the tables hold steps step0..=step0 + table_steps, unless they do already.
    fn fill_table(&mut self, step0: u64) -> Result<()> {
        if self.table_step0 == Some(step0) {
            return Ok(());
        }
        let p = self.opts.precision;
        let cl = self.plants.first();
        let steps = self.table_steps;
        let q = &self.ctx.queue;
        q.write_buffer(
            &self.table,
            0,
            &p.pack(&cl.device_reference(step0, steps, false)),
        );
        if cl.disturbed() {
            let d: Vec<f64> = self
                .plants
                .loops
                .iter()
                .flat_map(|l| l.device_reference(step0, steps, true))
                .collect();
            q.write_buffer(&self.disturbance, 0, &p.pack(&d));
        }
        self.table_step0 = Some(step0);
        Ok(())
    }

    /// Buffers for `n` gain sets on every plant, unless those there hold as many.
    fn ensure_capacity(&mut self, n: usize) -> Result<()> {
        if self.buffers.as_ref().is_some_and(|b| b.capacity >= n) {
            return Ok(());
        }
        let p = self.opts.precision;
        let j = self.plants.first().joints() as u64;
        let loops = n as u64 * self.plants.plants() as u64;
        self.buffers = Some(Buffers::new(&self.ctx, p, n, j, loops)?);
        Ok(())
    }

    /// The bind group of pipeline `k` over the current buffers.
    fn bind_group(&mut self, k: usize) -> Result<()> {
        let (Some(b), Some(pl)) = (self.buffers.as_mut(), self.pipelines[k].as_ref()) else {
            return Err(Error::device("buffers missing"));
        };
        if b.groups[k].is_some() {
            return Ok(());
        }
        let entries = [
            &self.params,
            &self.segment,
            &b.gains,
            &self.table,
            &b.state,
            &b.fitness,
            &self.plant_buf,
            &self.disturbance,
            &self.counts,
            &self.noise,
        ];
        let entries: Vec<wgpu::BindGroupEntry> = entries
            .iter()
            .enumerate()
            .map(|(i, buf)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: buf.as_entire_binding(),
            })
            .collect();
        let group = self.ctx.scoped("binding GPU buffers", || {
            self.ctx
                .device
                .create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("closed_loop_chain"),
                    layout: &pl.bgl,
                    entries: &entries,
                })
        })?;
        b.groups[k] = Some(group);
        Ok(())
    }

    /// Gain sets `sets` (at most a chunk) on every plant; appends their costs, and with
    /// `metrics` their metrics, gain-major.
    fn evaluate_chunk(
        &mut self,
        sets: GainSets,
        out: &mut Vec<f64>,
        metrics: Option<&mut Vec<Metrics>>,
    ) -> Result<()> {
        let count = sets.len();
        let m = self.plants.plants();
        let loops = count * m;
        let k = self.pipeline(metrics.is_some())?;
        self.ensure_capacity(count)?;
        self.bind_group(k)?;
        let p = self.opts.precision;
        let cl = self.plants.first();
        let n = cl.joints();
        // Slots 0..3 per joint, the CPU loop's defaults where a set has none: α1 is the
        // controller's (RISE) or 1 (a stateless law's φ).
        let alpha1 = if cl.controller.kind.is_rise() {
            cl.controller.alpha1
        } else {
            1.0
        };
        let mut flat = Vec::with_capacity(count * 4 * n);
        for g in 0..count {
            for s in 0..4 {
                let or = if s == 3 { alpha1 } else { 0.0 };
                flat.extend((0..n).map(|j| sets.slot(g, s, j).unwrap_or(or)));
            }
        }
        let counts = ChainCounts {
            sample_steps: cl.sample_steps_of().unwrap_or(1) as u32,
            noise_samples: self.noise_samples as u32,
            total_loops: loops as u32,
            unused: 0,
        };
        let steps = cl.steps();
        let q = &self.ctx.queue;
        q.write_buffer(&self.counts, 0, bytemuck::bytes_of(&counts));
        let Some(b) = self.buffers.as_ref() else {
            return Err(Error::device("buffers missing"));
        };
        q.write_buffer(&b.gains, 0, &p.pack(&flat));
        let reals = loops as u64 * if k == 1 { 1 + METRICS } else { 1 };
        // Particle-steps per dispatch, counting a joint of the chain as a paper arm's step.
        let mut per_dispatch = (self.opts.work_per_dispatch / (loops as u64 * n as u64).max(1))
            .clamp(1, self.table_steps);
        if self.ctx.adapter.device_type == "Cpu" {
            per_dispatch = per_dispatch.min(cpu_adapter_steps(n));
        }
        let horizon = Horizon {
            kernel: k,
            steps,
            per_dispatch,
            gain_count: count,
            groups_per_plant: (count as u32).div_ceil(self.opts.workgroup_size),
            plants: m,
            read_bytes: reals * p.bytes(),
            label: "closed_loop_chain",
        };
        let bytes = run_horizon(self, &horizon)?;
        dispatch::decode(p, &bytes, count, m, out, metrics);
        Ok(())
    }

    /// Every gain set of `sets` on every plant, chunk by chunk, gain-major.
    fn each(&mut self, sets: GainSets, metrics: bool) -> Result<(Vec<f64>, Vec<Metrics>)> {
        let total = sets.len();
        let mut out = Vec::with_capacity(total * self.plants.plants());
        let mut met = Vec::new();
        let cap = self.chunk_cap;
        let mut at = 0;
        while at < total {
            let end = (at + cap).min(total);
            self.evaluate_chunk(sets.range(at, end), &mut out, metrics.then_some(&mut met))?;
            at = end;
        }
        Ok((out, met))
    }
}

impl Kernel for ChainGpuEvaluator {
    fn ctx(&self) -> &GpuContext {
        &self.ctx
    }
    fn timeout(&self) -> std::time::Duration {
        self.opts.timeout
    }
    fn window(&self) -> (u64, Option<u64>) {
        (self.table_steps, self.table_step0)
    }
    fn fill_table(&mut self, step0: u64) -> Result<()> {
        ChainGpuEvaluator::fill_table(self, step0)
    }
    fn segment(&self) -> &wgpu::Buffer {
        &self.segment
    }
    fn bind(&self, pass: &mut wgpu::ComputePass<'_>, k: usize) -> Result<()> {
        let (Some(b), Some(pl)) = (self.buffers.as_ref(), self.pipelines[k].as_ref()) else {
            return Err(Error::device("buffers missing"));
        };
        pass.set_pipeline(&pl.pipeline);
        pass.set_bind_group(0, b.groups[k].as_ref(), &[]);
        Ok(())
    }
    fn results(&self) -> Result<(&wgpu::Buffer, &wgpu::Buffer)> {
        let Some(b) = self.buffers.as_ref() else {
            return Err(Error::device("buffers missing"));
        };
        Ok((&b.fitness, &b.staging))
    }
}

impl Evaluator for ChainGpuEvaluator {
    fn describe(&self) -> String {
        let m = self.plants.plants();
        let plants = if m > 1 {
            format!(", {m} plants")
        } else {
            String::new()
        };
        let cl = self.plants.first();
        format!(
            "gpu ({}, {} on {}, {}), {} joints of '{}'{plants}",
            self.opts.precision.name(),
            self.ctx.adapter.name,
            self.ctx.adapter.backend,
            self.ctx.adapter.device_type,
            cl.joints(),
            cl.model.name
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
        Some(1)
    }
    fn plants(&self) -> usize {
        self.plants.plants()
    }
    fn f64_reference(&self, threads: Option<usize>) -> Result<Option<Box<dyn Evaluator>>> {
        match self.opts.precision {
            Precision::F32 => Ok(Some(Box::new(
                crate::eval::chain::ChainEvaluator::with_plants(self.plants.clone(), threads)?,
            ))),
            Precision::F64 => Ok(None),
        }
    }
    fn prepare(&mut self, n: usize) -> Result<()> {
        self.ensure_capacity(n.min(self.chunk_cap))
    }
    fn check_dim(&self, dim: usize) -> Result<()> {
        check_dim(self.plants.first(), dim)
    }
    fn evaluate_positions(&mut self, x: &[f64], dim: usize) -> Result<Vec<f64>> {
        let each = self.evaluate_positions_each(x, dim)?;
        Ok(self.plants.aggregate_each(&each))
    }
    fn evaluate_positions_each(&mut self, x: &[f64], dim: usize) -> Result<Vec<f64>> {
        self.check_dim(dim)?;
        let cl = self.plants.first().clone();
        let shared = positions_if_shared(&cl, x, dim);
        Ok(self.each(sets(&cl, x, dim, &shared), false)?.0)
    }
    fn evaluate_positions_metrics(&mut self, x: &[f64], dim: usize) -> Result<Vec<Metrics>> {
        self.check_dim(dim)?;
        let cl = self.plants.first().clone();
        let shared = positions_if_shared(&cl, x, dim);
        Ok(self.each(sets(&cl, x, dim, &shared), true)?.1)
    }
    fn evaluate(&mut self, gains: &[Gains]) -> Result<Vec<f64>> {
        let each = self.evaluate_each(gains)?;
        Ok(self.plants.aggregate_each(&each))
    }
    fn evaluate_each(&mut self, gains: &[Gains]) -> Result<Vec<f64>> {
        Ok(self.each(GainSets::Shared(gains), false)?.0)
    }
    fn evaluate_metrics(&mut self, gains: &[Gains]) -> Result<Vec<Metrics>> {
        Ok(self.each(GainSets::Shared(gains), true)?.1)
    }
}
