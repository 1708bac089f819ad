//! What a [`ChainGpuEvaluator`](super::ChainGpuEvaluator) sizes and makes once: the checks of
//! its options, the reference window, the sensor noise, the buffers every chunk shares and the
//! gain sets per chunk; and the buffers of a chunk, grown on demand.

use wgpu::util::DeviceExt;

use super::super::buffers::METRICS;
use super::super::context::GpuContext;
use super::super::{dispatch, GpuOptions, Precision};
use crate::error::{Error, Result};
use crate::sim::chain::{ChainEnsemble, ChainLoop};
use crate::sim::records::{reals, ChainCounts, ChainParams, Segment};

/// Bytes the reference tables may take together (they are refilled beyond it).
const TABLE_BUDGET: u64 = 64 << 20;

/// Refuses the options a URDF robot's kernel cannot run with on `ctx`.
pub(super) fn check_options(ctx: &GpuContext, opts: &GpuOptions) -> Result<()> {
    let p = opts.precision;
    if p == Precision::F64 && !ctx.f64 {
        return Err(Error::device(format!(
            "{} was opened without f64 shaders",
            ctx.adapter.name
        )));
    }
    if opts.loops_per_invocation.is_some_and(|k| k != 1) {
        return Err(Error::config(
            "--loops-per-invocation: a URDF robot's kernel steps one closed loop per invocation",
        ));
    }
    dispatch::workgroup_size(ctx, opts.workgroup_size)?;
    Ok(())
}

/// Steps the reference tables hold before a refill: what their byte budget and the adapter's
/// binding limit allow, at most the horizon and `opts.max_table_steps`.
pub(super) fn table_steps(
    ctx: &GpuContext,
    plants: &ChainEnsemble,
    opts: &GpuOptions,
) -> Result<u64> {
    let cl = plants.first();
    let n = cl.joints();
    let m = plants.plants();
    let steps = cl.steps();
    let bytes = opts.precision.bytes();
    let disturbed = cl.disturbed();
    // The reference window: q_d, q̇_d (4N per step) and each plant's τ_d (2N per step).
    let per_step = (4 * n as u64
        + if disturbed {
            2 * n as u64 * m as u64
        } else {
            0
        })
        * bytes;
    let cap = TABLE_BUDGET.min(ctx.limits.max_storage_buffer_binding_size);
    let mut table_steps = (cap / per_step).saturating_sub(1).min(steps);
    if let Some(t) = opts.max_table_steps {
        table_steps = table_steps.min(t.max(1));
    }
    if table_steps == 0 {
        return Err(Error::config(format!(
            "{m} plants are too many for this adapter's storage buffers"
        )));
    }
    Ok(table_steps)
}

/// Every plant's sensor-noise realization, plant after plant (one 0 without noise), and the
/// samples of one plant's; refused where the adapter cannot bind it.
pub(super) fn sensor_noise(
    ctx: &GpuContext,
    plants: &ChainEnsemble,
    bytes: u64,
) -> Result<(Vec<f64>, u64)> {
    let cl = plants.first();
    let n = cl.joints();
    let m = plants.plants();
    let noise: Vec<f64> = if cl.device_noise().is_some() {
        plants
            .loops
            .iter()
            .flat_map(|l| l.device_noise().unwrap_or_default())
            .collect()
    } else {
        vec![0.0]
    };
    let noise_samples = cl.device_noise().map_or(0, |z| (z.len() / (2 * n)) as u64);
    if noise.len() as u64 * bytes > ctx.limits.max_storage_buffer_binding_size {
        return Err(Error::config(format!(
            "the sensor-noise realization ({noise_samples} samples on {m} plants) is more than this adapter binds at once; shorten the horizon, lengthen the sample period or use fewer plants"
        )));
    }
    Ok((noise, noise_samples))
}

/// The kernel's constants: the step, the horizon and the cost's weights.
fn chain_params(cl: &ChainLoop) -> ChainParams {
    let steps = cl.steps();
    let h = cl.task.dt;
    ChainParams {
        step: [h, 0.5 * h, h / 6.0, cl.task.divergence_bound],
        run: [
            steps as f64,
            1.0 / cl.task.horizon,
            cl.controller.sample_period.unwrap_or(0.0),
            0.0,
        ],
        weights: [cl.cost.mrse, cl.cost.rms_tau, cl.cost.tv_tau, 0.0],
    }
}

/// The buffers every chunk shares: the constants, the segment and the counts, the reference
/// window, the plants' link tables, their disturbance and their sensor noise.
pub(super) struct Shared {
    pub(super) params: wgpu::Buffer,
    pub(super) segment: wgpu::Buffer,
    pub(super) counts: wgpu::Buffer,
    pub(super) table: wgpu::Buffer,
    pub(super) plant_buf: wgpu::Buffer,
    pub(super) disturbance: wgpu::Buffer,
    pub(super) noise: wgpu::Buffer,
}

impl Shared {
    /// The buffers of `plants` in precision `p`, the reference window `table_steps` long,
    /// `noise` as [`sensor_noise`] gives it.
    pub(super) fn new(
        ctx: &GpuContext,
        plants: &ChainEnsemble,
        p: Precision,
        table_steps: u64,
        noise: &[f64],
    ) -> Result<Shared> {
        let cl = plants.first();
        let n = cl.joints();
        let m = plants.plants();
        let bytes = p.bytes();
        let disturbed = cl.disturbed();
        let plant_data: Vec<f64> = plants.loops.iter().flat_map(|l| l.device_plant()).collect();
        let params = chain_params(cl);
        let made = ctx.scoped("allocating GPU buffers", || {
            let init = |label, contents: &[u8], usage| {
                ctx.device
                    .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: Some(label),
                        contents,
                        usage,
                    })
            };
            let empty = |label, size, usage| {
                ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(label),
                    size,
                    usage,
                    mapped_at_creation: false,
                })
            };
            let uniform = wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST;
            let storage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
            (
                init(
                    "chain params",
                    &p.pack(reals(std::slice::from_ref(&params))),
                    wgpu::BufferUsages::UNIFORM,
                ),
                empty("segment", std::mem::size_of::<Segment>() as u64, uniform),
                empty(
                    "chain counts",
                    std::mem::size_of::<ChainCounts>() as u64,
                    uniform,
                ),
                empty(
                    "reference",
                    (table_steps + 1) * 4 * n as u64 * bytes,
                    storage,
                ),
                init("plants", &p.pack(&plant_data), wgpu::BufferUsages::STORAGE),
                empty(
                    "disturbance",
                    if disturbed {
                        (table_steps + 1) * 2 * n as u64 * m as u64 * bytes
                    } else {
                        bytes
                    },
                    storage,
                ),
                init("noise", &p.pack(noise), wgpu::BufferUsages::STORAGE),
            )
        })?;
        let (params, segment, counts, table, plant_buf, disturbance, noise) = made;
        Ok(Shared {
            params,
            segment,
            counts,
            table,
            plant_buf,
            disturbance,
            noise,
        })
    }
}

/// Gain sets per chunk for `m` plants of `n` joints, refused where not one fits.
pub(super) fn chunk_capacity(
    ctx: &GpuContext,
    opts: &GpuOptions,
    n: usize,
    m: usize,
) -> Result<usize> {
    let bytes = opts.precision.bytes();
    // Gain sets per chunk: the state and fitness of P × M loops within the binding limits,
    // ⌈P / workgroup⌉ × M workgroups within the dispatch limit.
    let state = (9 * n as u64 + 9).max(4 * n as u64) * bytes * m as u64;
    let by_binding = ctx.limits.max_storage_buffer_binding_size / state;
    let by_buffer = ctx.limits.max_buffer_size / state;
    let by_groups = u64::from(ctx.limits.max_compute_workgroups_per_dimension) / m as u64
        * u64::from(opts.workgroup_size);
    let mut chunk_cap = by_binding.min(by_buffer).min(by_groups) as usize;
    if let Some(c) = opts.max_chunk {
        chunk_cap = chunk_cap.min(c.max(1));
    }
    if chunk_cap == 0 {
        return Err(Error::config(format!(
            "{m} plants are too many for this adapter's dispatch limits"
        )));
    }
    Ok(chunk_cap)
}

/// What a chunk needs; grown on demand.
pub(super) struct Buffers {
    pub(super) capacity: usize,
    pub(super) gains: wgpu::Buffer,
    pub(super) state: wgpu::Buffer,
    pub(super) fitness: wgpu::Buffer,
    pub(super) staging: wgpu::Buffer,
    /// One bind group per pipeline layout (fitness, metrics), made when first needed.
    pub(super) groups: [Option<wgpu::BindGroup>; 2],
}

impl Buffers {
    /// Buffers for `n` gain sets on `loops` = n × plants closed loops of `j` joints.
    pub(super) fn new(
        ctx: &GpuContext,
        p: Precision,
        n: usize,
        j: u64,
        loops: u64,
    ) -> Result<Buffers> {
        ctx.scoped("allocating GPU buffers", || {
            let storage = |label, size| {
                ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(label),
                    size,
                    usage: wgpu::BufferUsages::STORAGE
                        | wgpu::BufferUsages::COPY_DST
                        | wgpu::BufferUsages::COPY_SRC,
                    mapped_at_creation: false,
                })
            };
            let out = loops * (1 + METRICS) * p.bytes();
            Buffers {
                capacity: n,
                gains: storage("gains", n as u64 * 4 * j * p.bytes()),
                state: storage("state", loops * (9 * j + 9) * p.bytes()),
                fitness: storage("fitness", out),
                staging: ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("staging"),
                    size: out,
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                }),
                groups: [None, None],
            }
        })
    }
}
