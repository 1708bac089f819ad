//! The evaluator's buffers: those made once (`Fixed`), those a chunk of gain sets needs
//! (`Buffers`, grown when a chunk needs more room), and the read-back through a staging buffer.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use wgpu::util::DeviceExt;

use super::context::{one_line, GpuContext};
use super::{tables, GpuEvaluator, Precision};
use crate::error::{Error, Result};

/// Reals per gain set in the state buffer: eight vec4.
pub(super) const STATE_REALS: u64 = 32;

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
}

impl Fixed {
    /// `params` and `plant_params` uploaded; the tables sized for `table_steps` steps of `m`
    /// plants and left to fill.
    pub(super) fn new(
        ctx: &GpuContext,
        p: Precision,
        params: &[f64],
        plant_params: &[f64],
        table_steps: u64,
        m: usize,
    ) -> Result<Fixed> {
        ctx.scoped("allocating GPU buffers", || {
            let params = ctx
                .device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("params"),
                    contents: &p.pack(params),
                    usage: wgpu::BufferUsages::UNIFORM,
                });
            let plants = ctx
                .device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("plants"),
                    contents: &p.pack(plant_params),
                    usage: wgpu::BufferUsages::STORAGE,
                });
            let segment = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("segment"),
                size: 32,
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
        let buffers = ctx.scoped("allocating GPU buffers", || {
            let gains = storage("gains", n64 * 4 * p.bytes());
            let state = storage("state", loops * STATE_REALS * p.bytes());
            let fitness = storage("fitness", loops * p.bytes());
            let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("staging"),
                size: loops * p.bytes(),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let entries = [
                &fixed.params,
                &fixed.segment,
                &gains,
                &fixed.table,
                &state,
                &fitness,
                &fixed.plants,
                &fixed.tau_nom,
            ];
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
