//! The kernel's shape (invocations per workgroup, closed loops per invocation), a batch in
//! chunks that fit the adapter's limits, a horizon in dispatches of bounded work: encoding,
//! submitting, and the fitness back.

use super::buffers::{read_back, METRICS};
use super::context::GpuContext;
use super::{GpuEvaluator, Precision};
use crate::error::{Error, Result};
use crate::model::controller::Gains;
use crate::model::cost::Metrics;
use crate::sim::batch::gain_major;
use crate::sim::records::{ArmCounts, Segment};

/// `wg` invocations per workgroup, if the adapter allows it.
pub(super) fn workgroup_size(ctx: &GpuContext, wg: u32) -> Result<u32> {
    let wg_max = ctx
        .limits
        .max_compute_invocations_per_workgroup
        .min(ctx.limits.max_compute_workgroup_size_x);
    if wg == 0 || wg > wg_max {
        return Err(Error::config(format!(
            "workgroup size {wg} is outside 1..={wg_max} on this adapter"
        )));
    }
    Ok(wg)
}

/// Closed loops per invocation: 1 or 4 as asked, else 4 on a CPU adapter and 1 on a GPU.
pub(super) fn loops_per_invocation(ctx: &GpuContext, asked: Option<u32>) -> Result<u32> {
    match asked {
        None if ctx.adapter.device_type == "Cpu" => Ok(4),
        None => Ok(1),
        Some(k @ (1 | 4)) => Ok(k),
        Some(k) => Err(Error::config(format!(
            "loops per invocation must be 1 or 4, got {k}"
        ))),
    }
}

/// Gain sets per chunk: P × M closed loops within the storage limits, and
/// ceil(P / (workgroup · loops per invocation)) × M workgroups within the dispatch limit;
/// at most `max_chunk`.
pub(super) fn chunk_capacity(
    ctx: &GpuContext,
    p: Precision,
    m: usize,
    state_reals: u64,
    wg: u32,
    loops_per_invocation: u32,
    max_chunk: Option<usize>,
) -> Result<usize> {
    let stride = state_reals * p.bytes() * m as u64;
    let by_binding = ctx.limits.max_storage_buffer_binding_size / stride;
    let by_buffer = ctx.limits.max_buffer_size / stride;
    let by_groups = u64::from(ctx.limits.max_compute_workgroups_per_dimension) / m as u64
        * u64::from(wg)
        * u64::from(loops_per_invocation);
    let mut chunk_cap = by_binding.min(by_buffer).min(by_groups) as usize;
    if let Some(c) = max_chunk {
        chunk_cap = chunk_cap.min(c.max(1));
    }
    if chunk_cap == 0 {
        return Err(Error::config(format!(
            "{m} plants are too many for this adapter's dispatch limits"
        )));
    }
    Ok(chunk_cap)
}

/// What the segment driver ([`run_horizon`]) asks of a kernel's evaluator: every GPU
/// evaluator (the paper's arm's kernels, a chain's) runs its chunks' horizons through it, so
/// the windows of the reference tables, the segments, the dispatches and the read-back are
/// written once.
pub(super) trait Kernel {
    /// The context the kernel runs on.
    fn ctx(&self) -> &GpuContext;
    /// The longest wait for one dispatch.
    fn timeout(&self) -> std::time::Duration;
    /// The steps the reference tables hold, and the step they start at (None: not filled).
    fn window(&self) -> (u64, Option<u64>);
    /// Makes the tables hold steps step0..=step0 + the window's steps.
    fn fill_table(&mut self, step0: u64) -> Result<()>;
    /// The uniform buffer of the dispatch's [`Segment`].
    fn segment(&self) -> &wgpu::Buffer;
    /// Sets the pipeline of kernel `k` and its bind group on `pass`.
    fn bind(&self, pass: &mut wgpu::ComputePass<'_>, k: usize) -> Result<()>;
    /// The fitness buffer and its staging buffer.
    fn results(&self) -> Result<(&wgpu::Buffer, &wgpu::Buffer)>;
}

/// One chunk's horizon on a kernel.
pub(super) struct Horizon {
    /// Which of the evaluator's kernels (pipelines) runs.
    pub kernel: usize,
    /// N, the steps of every closed loop.
    pub steps: u64,
    /// The most steps one dispatch runs.
    pub per_dispatch: u64,
    /// Gain sets of the chunk (each on every plant).
    pub gain_count: usize,
    /// Workgroups per plant.
    pub groups_per_plant: u32,
    /// M, the plants.
    pub plants: usize,
    /// Bytes read back after the last dispatch.
    pub read_bytes: u64,
    /// The compute pass's label.
    pub label: &'static str,
}

/// Runs a chunk's horizon in dispatches of at most `h.per_dispatch` steps, the state kept on
/// the device between them and the tables refilled where a dispatch leaves their window;
/// returns the `h.read_bytes` bytes of the fitness buffer after the last.
pub(super) fn run_horizon<K: Kernel + ?Sized>(k: &mut K, h: &Horizon) -> Result<Vec<u8>> {
    let mut step0 = 0;
    while step0 < h.steps {
        let len = h.per_dispatch.min(h.steps - step0);
        let (table_steps, t0) = k.window();
        let t0 = t0.unwrap_or(0);
        if step0 < t0 || step0 + len > t0 + table_steps {
            k.fill_table(step0)?;
        }
        let last = step0 + len == h.steps;
        let seg = Segment {
            step0: step0 as u32,
            steps: len as u32,
            first: u32::from(step0 == 0),
            last: u32::from(last),
            gain_count: h.gain_count as u32,
            table_step0: k.window().1.unwrap_or(0) as u32,
            groups_per_plant: h.groups_per_plant,
            table_len: (table_steps + 1) as u32,
        };
        let ctx = k.ctx();
        ctx.queue
            .write_buffer(k.segment(), 0, bytemuck::bytes_of(&seg));
        let mut enc = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(h.label),
                timestamp_writes: None,
            });
            k.bind(&mut pass, h.kernel)?;
            pass.dispatch_workgroups(h.groups_per_plant * h.plants as u32, 1, 1);
        }
        if last {
            let (fitness, staging) = k.results()?;
            enc.copy_buffer_to_buffer(fitness, 0, staging, 0, h.read_bytes);
        }
        ctx.submit_and_wait(enc.finish(), k.timeout())?;
        step0 += len;
    }
    let (_, staging) = k.results()?;
    read_back(k.ctx(), staging, h.read_bytes, k.timeout())
}

impl Kernel for GpuEvaluator {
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
        GpuEvaluator::fill_table(self, step0)
    }
    fn segment(&self) -> &wgpu::Buffer {
        &self.fixed.segment
    }
    fn bind(&self, pass: &mut wgpu::ComputePass<'_>, _k: usize) -> Result<()> {
        let Some(b) = self.buffers.as_ref() else {
            return Err(Error::device("buffers missing"));
        };
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &b.bind_group, &[]);
        Ok(())
    }
    fn results(&self) -> Result<(&wgpu::Buffer, &wgpu::Buffer)> {
        let Some(b) = self.buffers.as_ref() else {
            return Err(Error::device("buffers missing"));
        };
        Ok((&b.fitness, &b.staging))
    }
}

impl GpuEvaluator {
    /// Gain sets `gains` on every plant; appends their costs to `out`, and with `metrics`
    /// (the real-arm kernel) their metrics to it, gain-major.
    pub(super) fn evaluate_chunk(
        &mut self,
        gains: &[Gains],
        out: &mut Vec<f64>,
        metrics: Option<&mut Vec<Metrics>>,
    ) -> Result<()> {
        let count = gains.len();
        let m = self.ensemble.plants();
        let loops = count * m;
        self.ensure_capacity(count)?;
        let p = self.opts.precision;
        let flat: Vec<f64> = gains
            .iter()
            .flat_map(|g| {
                [
                    g.ks,
                    g.beta1,
                    g.alpha2,
                    g.alpha1_or(self.ensemble.first().controller.alpha1),
                ]
            })
            .collect();
        let Some(b) = self.buffers.as_ref() else {
            return Err(Error::device("buffers missing"));
        };
        self.ctx.queue.write_buffer(&b.gains, 0, &p.pack(&flat));
        if let Some(a) = &self.fixed.arm {
            let sample_steps = self.ensemble.first().sample_steps().unwrap_or(1);
            let counts = ArmCounts {
                sample_steps: sample_steps as u32,
                noise_samples: a.noise_samples as u32,
                total_loops: loops as u32,
                unused: 0,
            };
            self.ctx
                .queue
                .write_buffer(&a.counts, 0, bytemuck::bytes_of(&counts));
        }
        // What comes back: the fitness, and the metrics after it when asked.
        let reals = if metrics.is_some() {
            loops as u64 * (1 + METRICS)
        } else {
            loops as u64
        };
        let horizon = Horizon {
            kernel: 0,
            steps: self.ensemble.steps(),
            per_dispatch: (self.opts.work_per_dispatch / loops as u64).clamp(1, self.table_steps),
            gain_count: count,
            groups_per_plant: (count as u32)
                .div_ceil(self.loops_per_invocation * self.opts.workgroup_size),
            plants: m,
            read_bytes: reals * p.bytes(),
            label: "closed_loop",
        };
        let bytes = run_horizon(self, &horizon)?;
        decode(p, &bytes, count, m, out, metrics);
        Ok(())
    }
}

/// The read-back of `count` gain sets on `m` plants (plant-major, as the kernels write it):
/// the costs appended to `out` and, with `metrics`, the five metrics after them, gain-major.
/// −1 (or anything not a finite number ≥ 0) marks a diverged run: +∞.
pub(super) fn decode(
    p: Precision,
    bytes: &[u8],
    count: usize,
    m: usize,
    out: &mut Vec<f64>,
    metrics: Option<&mut Vec<Metrics>>,
) {
    let values: Vec<f64> = p
        .unpack(bytes)
        .into_iter()
        .map(|v| {
            if v >= 0.0 && v.is_finite() {
                v
            } else {
                f64::INFINITY
            }
        })
        .collect();
    let (by_plant, rest) = values.split_at(count * m);
    out.extend(gain_major(by_plant, count, m));
    if let Some(metrics) = metrics {
        let by_plant: Vec<Metrics> = rest
            .chunks_exact(METRICS as usize)
            .map(|v| {
                let x = Metrics::from_values([v[0], v[1], v[2], v[3], v[4]]);
                if x.finite() {
                    x
                } else {
                    Metrics::DIVERGED
                }
            })
            .collect();
        metrics.extend(gain_major(&by_plant, count, m));
    }
}
