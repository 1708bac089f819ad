//! The evaluator's buffers: those made once (`Fixed`), those a chunk of gain sets needs
//! (`Buffers`, grown when a chunk needs more room), and the read-back through a staging buffer.

use crate::sim::records::{reals, ArmCounts, Params, PlantParams, Segment, ARM_FIELDS};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use wgpu::util::DeviceExt;

use super::context::{one_line, GpuContext};
use super::{tables, GpuEvaluator, Precision};
use crate::error::{Error, Result};
use crate::eval::Ensemble;

/// Reals per closed loop in the state buffer: eight vec4 for the paper's kernel,
/// [`ARM_FIELDS`] for the real arm's.
pub(super) fn state_reals(arm: bool) -> u64 {
    if arm {
        4 * ARM_FIELDS as u64
    } else {
        32
    }
}

/// Reals per closed loop in the fitness buffer after the fitness itself: the real-arm
/// kernel's five metrics.
pub(super) const METRICS: u64 = 5;

/// Bindings 8, 9 and 10 of the real-arm kernel: `ArmParams`, `ArmCounts` (written per chunk)
/// and the noise table.
pub(super) struct ArmFixed {
    pub(super) params: wgpu::Buffer,
    pub(super) counts: wgpu::Buffer,
    pub(super) noise: wgpu::Buffer,
    /// Noise records per plant.
    pub(super) noise_samples: u64,
}

impl ArmFixed {
    pub(super) fn new(ctx: &GpuContext, p: Precision, ensemble: &Ensemble) -> Result<ArmFixed> {
        let noise = tables::noise_table(ensemble);
        let bytes = noise.len() as u64 * p.bytes();
        if bytes > ctx.limits.max_storage_buffer_binding_size {
            return Err(Error::config(format!(
                "the sensor-noise realization ({} samples on {} plants, {bytes} bytes) is more than this adapter binds at once; shorten the horizon, lengthen the sample period or use fewer plants",
                tables::noise_samples(ensemble),
                ensemble.plants()
            )));
        }
        ctx.scoped("allocating GPU buffers", || {
            let init = |label, contents: &[u8], usage| {
                ctx.device
                    .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: Some(label),
                        contents,
                        usage,
                    })
            };
            let params = init(
                "arm",
                &p.pack(reals(&[tables::arm_params(ensemble)])),
                wgpu::BufferUsages::UNIFORM,
            );
            let noise = init("noise", &p.pack(&noise), wgpu::BufferUsages::STORAGE);
            let counts = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("arm_counts"),
                size: std::mem::size_of::<ArmCounts>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            ArmFixed {
                params,
                counts,
                noise,
                noise_samples: tables::noise_samples(ensemble),
            }
        })
    }
}

/// Bindings 0, 1, 3, 6 and 7 of the closed-loop kernel, made once per evaluator.
pub(super) struct Fixed {
    /// `Params`.
    pub(super) params: wgpu::Buffer,
    /// The dispatch's `Segment`, written before each one.
    pub(super) segment: wgpu::Buffer,
    /// The reference table.
    pub(super) table: wgpu::Buffer,
    /// `PlantParams`, one per plant.
    pub(super) plants: wgpu::Buffer,
    /// The τ_nom table.
    pub(super) tau_nom: wgpu::Buffer,
    /// The real-arm kernel's own bindings.
    pub(super) arm: Option<ArmFixed>,
}

impl Fixed {
    /// `params` and `plant_params` uploaded; the tables sized for `table_steps` steps of `m`
    /// plants and left to fill.
    pub(super) fn new(
        ctx: &GpuContext,
        p: Precision,
        params: &Params,
        plant_params: &[PlantParams],
        table_steps: u64,
        m: usize,
    ) -> Result<Fixed> {
        ctx.scoped("allocating GPU buffers", || {
            let params = ctx
                .device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("params"),
                    contents: &p.pack(reals(std::slice::from_ref(params))),
                    usage: wgpu::BufferUsages::UNIFORM,
                });
            let plants = ctx
                .device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("plants"),
                    contents: &p.pack(reals(plant_params)),
                    usage: wgpu::BufferUsages::STORAGE,
                });
            let segment = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("segment"),
                size: std::mem::size_of::<Segment>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let table = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("table"),
                size: (table_steps + 1) * tables::table_bytes_per_step(p),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let tau_nom = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("tau_nom"),
                size: (table_steps + 1) * tables::tau_nom_bytes_per_step(m, p),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            Fixed {
                params,
                segment,
                table,
                plants,
                tau_nom,
                arm: None,
            }
        })
    }
}

/// What a chunk of gain sets needs: bindings 2, 4 and 5, the staging buffer of the read-back,
/// and the bind group of all eight.
pub(super) struct Buffers {
    /// Gain sets (each on every plant) the buffers hold.
    pub(super) capacity: usize,
    pub(super) gains: wgpu::Buffer,
    /// Bound in `bind_group`; kept here so its lifetime is plain.
    _state: wgpu::Buffer,
    pub(super) fitness: wgpu::Buffer,
    pub(super) staging: wgpu::Buffer,
    pub(super) bind_group: wgpu::BindGroup,
}

impl GpuEvaluator {
    /// Buffers for `n` gain sets on every plant, unless those there hold as many.
    pub(super) fn ensure_capacity(&mut self, n: usize) -> Result<()> {
        if self.buffers.as_ref().is_some_and(|b| b.capacity >= n) {
            return Ok(());
        }
        let p = self.opts.precision;
        let n64 = n as u64;
        let ctx = &self.ctx;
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
        let loops = n64 * self.ensemble.plants() as u64;
        let fixed = &self.fixed;
        // The real-arm kernel writes its metrics after the fitness.
        let per_loop = if fixed.arm.is_some() { 1 + METRICS } else { 1 };
        let state_reals = state_reals(fixed.arm.is_some());
        let buffers = ctx.scoped("allocating GPU buffers", || {
            let gains = storage("gains", n64 * 4 * p.bytes());
            let state = storage("state", loops * state_reals * p.bytes());
            let fitness = storage("fitness", loops * per_loop * p.bytes());
            let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("staging"),
                size: loops * per_loop * p.bytes(),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let mut entries = vec![
                &fixed.params,
                &fixed.segment,
                &gains,
                &fixed.table,
                &state,
                &fitness,
                &fixed.plants,
                &fixed.tau_nom,
            ];
            if let Some(a) = &fixed.arm {
                entries.extend([&a.params, &a.counts, &a.noise]);
            }
            let entries: Vec<wgpu::BindGroupEntry> = entries
                .iter()
                .enumerate()
                .map(|(i, b)| wgpu::BindGroupEntry {
                    binding: i as u32,
                    resource: b.as_entire_binding(),
                })
                .collect();
            let bind_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("closed_loop"),
                layout: &self.bgl,
                entries: &entries,
            });
            Buffers {
                capacity: n,
                gains,
                _state: state,
                fitness,
                staging,
                bind_group,
            }
        })?;
        self.buffers = Some(buffers);
        Ok(())
    }
}

/// The first `size` bytes of the mappable `buf`, waiting at most `timeout`.
pub(super) fn read_back(
    ctx: &GpuContext,
    buf: &wgpu::Buffer,
    size: u64,
    timeout: Duration,
) -> Result<Vec<u8>> {
    let slice = buf.slice(..size);
    let done = Arc::new(Mutex::new(None));
    let d = done.clone();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        *d.lock().unwrap_or_else(|p| p.into_inner()) = Some(r);
    });
    ctx.device
        .poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: Some(timeout),
        })
        .map_err(|e| Error::device(format!("waiting for the read-back: {}", one_line(e))))?;
    ctx.check()?;
    match done.lock().unwrap_or_else(|p| p.into_inner()).take() {
        Some(Ok(())) => {}
        Some(Err(e)) => return Err(Error::device(format!("read-back: {}", one_line(e)))),
        None => return Err(Error::device("read-back did not complete")),
    }
    let bytes = slice
        .get_mapped_range()
        .map_err(|e| Error::device(format!("read-back: {}", one_line(e))))?
        .to_vec();
    buf.unmap();
    Ok(bytes)
}
