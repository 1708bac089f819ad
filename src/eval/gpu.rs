//! The GPU backend: `shaders/closed_loop.wgsl` through wgpu, one invocation per gain set.
//!
//! Made once and reused across PSO iterations: instance, adapter, device, pipeline, buffers.
//! Buffers grow only when a batch needs more room. A batch is split into chunks that fit the
//! adapter's storage-binding and workgroup limits; a horizon into dispatches of bounded work,
//! with the state kept on the device between them. Only the fitness comes back.

use std::borrow::Cow;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use rayon::prelude::*;
use serde::Serialize;
use wgpu::util::DeviceExt;

use crate::error::{Error, Result};
use crate::eval::{gain_major, Ensemble, Evaluator};
use crate::model::rise::Gains;
use crate::model::robot::{coriolis_times_qdot, gravity, inertia_matrix, Trig};
use crate::sim::ClosedLoop;
use nalgebra::Vector3;

/// Floating-point width of the shader.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// 32-bit: every GPU has it.
    F32,
    /// 64-bit: needs SHADER_F64 on the adapter.
    F64,
}

impl Precision {
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }
    fn bytes(self) -> u64 {
        match self {
            Precision::F32 => 4,
            Precision::F64 => 8,
        }
    }
    fn prelude(self) -> &'static str {
        match self {
            Precision::F32 => include_str!("../../shaders/prelude_f32.wgsl"),
            Precision::F64 => include_str!("../../shaders/prelude_f64.wgsl"),
        }
    }
    /// f64 values as the shader's `real`, little-endian bytes.
    fn pack(self, v: &[f64]) -> Vec<u8> {
        match self {
            Precision::F32 => {
                let f: Vec<f32> = v.iter().map(|&x| x as f32).collect();
                bytemuck::cast_slice(&f).to_vec()
            }
            Precision::F64 => bytemuck::cast_slice(v).to_vec(),
        }
    }
    fn unpack(self, b: &[u8]) -> Vec<f64> {
        match self {
            Precision::F32 => bytemuck::pod_collect_to_vec::<u8, f32>(b)
                .into_iter()
                .map(f64::from)
                .collect(),
            Precision::F64 => bytemuck::pod_collect_to_vec::<u8, f64>(b),
        }
    }
}

/// Floating-point operations of one particle-step of the shader (one RK4 step of the
/// deviation form, the divergence test, the MRSE term and the stage defects derived from the
/// table) with the f32 and the f64 prelude,
/// counted in its IR by `tests/shader_flops.rs` with the rules of the CPU count; the CPU
/// reference's is [`crate::sim::FLOPS_PER_PARTICLE_STEP`].
pub const SHADER_F32_FLOPS_PER_PARTICLE_STEP: u64 = 1773;
pub const SHADER_F64_FLOPS_PER_PARTICLE_STEP: u64 = 2001;

/// How the GPU backend is set up.
#[derive(Clone, Debug)]
pub struct GpuOptions {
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

/// One adapter as `rise-pso devices` lists it.
#[derive(Clone, Debug, Serialize)]
pub struct AdapterSummary {
    pub name: String,
    pub backend: String,
    pub device_type: String,
    pub driver: String,
    pub f64: bool,
}

fn instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

fn summary(a: &wgpu::Adapter) -> AdapterSummary {
    let i = a.get_info();
    AdapterSummary {
        name: i.name.clone(),
        backend: format!("{:?}", i.backend).to_lowercase(),
        device_type: format!("{:?}", i.device_type),
        driver: format!("{} {}", i.driver, i.driver_info).trim().to_string(),
        f64: a.features().contains(wgpu::Features::SHADER_F64),
    }
}

/// Every adapter wgpu finds, best first.
pub fn list_adapters() -> Vec<AdapterSummary> {
    ranked_adapters(&instance()).iter().map(summary).collect()
}

/// Real GPUs before virtual and software ones; Vulkan/Metal/DX12 before GL.
fn ranked_adapters(instance: &wgpu::Instance) -> Vec<wgpu::Adapter> {
    let mut all = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
    let rank = |a: &wgpu::Adapter| {
        let i = a.get_info();
        let t = match i.device_type {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu => 2,
            wgpu::DeviceType::Cpu => 3,
            wgpu::DeviceType::Other => 4,
        };
        let b = u8::from(i.backend == wgpu::Backend::Gl);
        (t, b)
    };
    all.sort_by_key(rank);
    all
}

fn one_line(s: impl std::fmt::Display) -> String {
    s.to_string()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

/// Instance, adapter, device and queue, made once, and the pipelines compiled on them. One
/// context can serve several evaluators (`GpuEvaluator::on`): a command that evaluates on
/// several plant sets or scenarios opens the device and compiles the shader once.
pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter: AdapterSummary,
    limits: wgpu::Limits,
    /// Whether the device was opened with SHADER_F64.
    f64: bool,
    /// The first uncaptured device error or loss, if any.
    fault: Arc<Mutex<Option<String>>>,
    /// Compiled pipelines by precision, entry point and override constants.
    pipelines: Mutex<HashMap<String, (wgpu::ComputePipeline, wgpu::BindGroupLayout)>>,
}

impl GpuContext {
    pub fn new(adapter_name: Option<&str>, need_f64: bool) -> Result<GpuContext> {
        let instance = instance();
        let all = ranked_adapters(&instance);
        if all.is_empty() {
            return Err(Error::device(
                "no GPU adapter found (install a driver, or Mesa's lavapipe: apt-get install mesa-vulkan-drivers)",
            ));
        }
        let names = || {
            all.iter()
                .map(|a| a.get_info().name)
                .collect::<Vec<_>>()
                .join(", ")
        };
        let mut candidates: Vec<&wgpu::Adapter> = all.iter().collect();
        if let Some(want) = adapter_name {
            let w = want.to_lowercase();
            candidates.retain(|a| a.get_info().name.to_lowercase().contains(&w));
            if candidates.is_empty() {
                return Err(Error::device(format!(
                    "no adapter matches '{want}' (found: {})",
                    names()
                )));
            }
        }
        if need_f64 {
            candidates.retain(|a| a.features().contains(wgpu::Features::SHADER_F64));
            if candidates.is_empty() {
                return Err(Error::device(format!(
                    "no adapter with f64 shaders (SHADER_F64) among: {}; use --precision f32",
                    names()
                )));
            }
        }
        let adapter = candidates[0];
        let mut features = wgpu::Features::empty();
        if need_f64 {
            features |= wgpu::Features::SHADER_F64;
        }
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("rise-pso"),
            required_features: features,
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| {
            Error::device(format!(
                "cannot open {}: {}",
                adapter.get_info().name,
                one_line(e)
            ))
        })?;
        let fault = Arc::new(Mutex::new(None::<String>));
        let f = fault.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            let mut slot = f.lock().unwrap_or_else(|p| p.into_inner());
            slot.get_or_insert_with(|| one_line(e));
        }));
        let f = fault.clone();
        device.set_device_lost_callback(move |reason, msg| {
            let mut slot = f.lock().unwrap_or_else(|p| p.into_inner());
            slot.get_or_insert_with(|| format!("device lost ({reason:?}): {}", one_line(msg)));
        });
        Ok(GpuContext {
            device,
            queue,
            adapter: summary(adapter),
            limits,
            f64: need_f64,
            fault,
            pipelines: Mutex::new(HashMap::new()),
        })
    }

    fn check(&self) -> Result<()> {
        let slot = self.fault.lock().unwrap_or_else(|p| p.into_inner());
        match slot.as_ref() {
            Some(msg) => Err(Error::device(msg.clone())),
            None => Ok(()),
        }
    }

    /// Submits and waits, at most `timeout`.
    fn submit_and_wait(&self, cmd: wgpu::CommandBuffer, timeout: Duration) -> Result<()> {
        let idx = self.queue.submit([cmd]);
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(idx),
                timeout: Some(timeout),
            })
            .map_err(|e| Error::device(format!("waiting for the GPU: {}", one_line(e))))?;
        self.check()
    }

    /// Runs `make` inside validation and out-of-memory error scopes.
    fn scoped<T>(&self, what: &str, make: impl FnOnce() -> T) -> Result<T> {
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let val = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let out = make();
        let v = pollster::block_on(val.pop());
        let o = pollster::block_on(oom.pop());
        if let Some(e) = v.or(o) {
            return Err(Error::device(format!("{what}: {}", one_line(e))));
        }
        Ok(out)
    }

    /// A compute pipeline from a precision prelude and the shader parts after it (a lane file
    /// and a body), compiled on first use of that source, entry point and constants.
    fn pipeline(
        &self,
        precision: Precision,
        parts: &[&str],
        entry: &str,
        constants: &[(&str, f64)],
    ) -> Result<(wgpu::ComputePipeline, wgpu::BindGroupLayout)> {
        let source = std::iter::once(precision.prelude())
            .chain(parts.iter().copied())
            .collect::<Vec<_>>()
            .join("\n");
        let key = format!("{entry}/{constants:?}\n{source}");
        let mut cache = self.pipelines.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(hit) = cache.get(&key) {
            return Ok(hit.clone());
        }
        let made = self.scoped("compiling the shader", || {
            let module = self
                .device
                .create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(entry),
                    source: wgpu::ShaderSource::Wgsl(Cow::Owned(source)),
                });
            let pipeline = self
                .device
                .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(entry),
                    layout: None,
                    module: &module,
                    entry_point: Some(entry),
                    compilation_options: wgpu::PipelineCompilationOptions {
                        constants,
                        ..Default::default()
                    },
                    cache: None,
                });
            let bgl = pipeline.get_bind_group_layout(0);
            (pipeline, bgl)
        })?;
        cache.insert(key, made.clone());
        Ok(made)
    }

    fn read_back(&self, buf: &wgpu::Buffer, size: u64, timeout: Duration) -> Result<Vec<u8>> {
        let slice = buf.slice(..size);
        let done = Arc::new(Mutex::new(None));
        let d = done.clone();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            *d.lock().unwrap_or_else(|p| p.into_inner()) = Some(r);
        });
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: Some(timeout),
            })
            .map_err(|e| Error::device(format!("waiting for the read-back: {}", one_line(e))))?;
        self.check()?;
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
}

/// Steps whose reference table is uploaded at once; longer horizons are refilled per dispatch.
const TABLE_STEPS: u64 = 16_384;
/// Workgroup size of the sin_cos check kernel.
const WORKGROUP: u32 = 64;
/// vec4 per step in the reference table (`RECORD` in the shader).
const RECORD: usize = 10;
/// vec4 per plant and step in the τ_nom table (`TAU_NOM_RECORD` in the shader).
const TAU_NOM_RECORD: usize = 3;
/// vec4 per plant in the plants buffer (`PlantParams` in the shader).
const PLANT_VEC4: usize = 5;
/// Largest τ_nom table: with many plants the table covers fewer steps.
const TAU_NOM_BUDGET: u64 = 64 << 20;
/// The shader's lane files: one closed loop per invocation, or four.
const LANES1: &str = include_str!("../../shaders/lanes1.wgsl");
const LANES2: &str = include_str!("../../shaders/lanes2.wgsl");
/// Reals per gain set in the state buffer: eight vec4.
const STATE_REALS: u64 = 32;

struct Buffers {
    /// Gain sets (each on every plant) the buffers hold.
    capacity: usize,
    gains: wgpu::Buffer,
    /// Bound in `bind_group`; kept here so its lifetime is plain.
    _state: wgpu::Buffer,
    fitness: wgpu::Buffer,
    staging: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

/// τ_nom(t) = M(q_d) q̈_d + C(q_d, q̇_d) q̇_d + G(q_d) + τ_d: the plant's inverse dynamics on
/// the reference (what ν learns), in f64.
fn tau_nom(cl: &ClosedLoop, t: f64) -> [f64; 3] {
    let r = cl.scenario.reference(t);
    let qd_ddot = cl.scenario.desired.second_derivative(t);
    let trig = Trig::new(&r.qd);
    let m = inertia_matrix(&cl.plant, &r.qd) * Vector3::from(qd_ddot);
    let cq = coriolis_times_qdot(&cl.plant, &trig, &r.qd_dot);
    let g = gravity(&cl.plant, &trig);
    std::array::from_fn(|j| m[j] + cq[j] + g[j] + r.tau_d[j])
}

/// The closed loops of a batch, in WGSL.
pub struct GpuEvaluator {
    ctx: Arc<GpuContext>,
    ensemble: Ensemble,
    opts: GpuOptions,
    pipeline: wgpu::ComputePipeline,
    bgl: wgpu::BindGroupLayout,
    params: wgpu::Buffer,
    segment: wgpu::Buffer,
    table: wgpu::Buffer,
    plants: wgpu::Buffer,
    tau_nom: wgpu::Buffer,
    /// Steps the tables hold, and the step they start at now.
    table_steps: u64,
    table_step0: Option<u64>,
    /// Gain sets per chunk (each on every plant).
    chunk_cap: usize,
    /// 1 or 4: which entry point runs (see GpuOptions::loops_per_invocation).
    loops_per_invocation: u32,
    buffers: Option<Buffers>,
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
        let p = opts.precision;
        if p == Precision::F64 && !ctx.f64 {
            return Err(Error::device(format!(
                "{} was opened without f64 shaders",
                ctx.adapter.name
            )));
        }
        let wg = opts.workgroup_size;
        let wg_max = ctx
            .limits
            .max_compute_invocations_per_workgroup
            .min(ctx.limits.max_compute_workgroup_size_x);
        if wg == 0 || wg > wg_max {
            return Err(Error::config(format!(
                "workgroup size {wg} is outside 1..={wg_max} on this adapter"
            )));
        }
        let loops_per_invocation = match opts.loops_per_invocation {
            None if ctx.adapter.device_type == "Cpu" => 4,
            None => 1,
            Some(k @ (1 | 4)) => k,
            Some(k) => {
                return Err(Error::config(format!(
                    "loops per invocation must be 1 or 4, got {k}"
                )))
            }
        };
        let lanes = if loops_per_invocation == 4 {
            LANES2
        } else {
            LANES1
        };
        let (pipeline, bgl) = ctx.pipeline(
            p,
            &[lanes, include_str!("../../shaders/closed_loop.wgsl")],
            "closed_loop",
            &[("WORKGROUP_SIZE", f64::from(wg))],
        )?;

        // Params and PlantParams: see the shader.
        let m = ensemble.plants();
        let cl = ensemble.first();
        // dt/6 in two parts: the nearest `real` and what that rounding leaves off.
        let sixth = cl.scenario.dt / 6.0;
        let sixth_hi = match p {
            Precision::F32 => f64::from(sixth as f32),
            Precision::F64 => sixth,
        };
        let params = [
            cl.scenario.dt,
            cl.scenario.divergence_bound,
            1.0 / cl.steps() as f64,
            0.0,
            sixth_hi,
            sixth - sixth_hi,
            0.0,
            0.0,
        ];
        let plant_params: Vec<f64> = ensemble
            .loops
            .iter()
            .flat_map(|cl| {
                let pl = &cl.plant;
                let (q0, qdot0) = cl.scenario.initial_state();
                let r0 = cl.scenario.reference(0.0);
                let e1_0: [f64; 3] = std::array::from_fn(|j| r0.qd[j] - q0[j]);
                let e1_dot_0: [f64; 3] = std::array::from_fn(|j| r0.qd_dot[j] - qdot0[j]);
                let tau0 = tau_nom(cl, 0.0);
                [
                    pl.d[0],
                    pl.d[1],
                    pl.d[2],
                    pl.d[3], //
                    pl.d[4],
                    pl.d[5],
                    pl.gc[0],
                    pl.gc[1], //
                    pl.gc[2],
                    tau0[0],
                    tau0[1],
                    tau0[2], //
                    e1_0[0],
                    e1_0[1],
                    e1_0[2],
                    0.0, //
                    e1_dot_0[0],
                    e1_dot_0[1],
                    e1_dot_0[2],
                    0.0,
                ]
            })
            .collect();
        debug_assert_eq!(plant_params.len(), m * PLANT_VEC4 * 4);
        // The τ_nom table holds every plant over the same steps as the reference
        // table: fewer steps (more refills) when there are many plants.
        let vec4 = 4 * p.bytes();
        let tau_nom_cap = TAU_NOM_BUDGET.min(ctx.limits.max_storage_buffer_binding_size);
        let per_step = m as u64 * TAU_NOM_RECORD as u64 * vec4;
        let table_steps = cl
            .steps()
            .min(TABLE_STEPS)
            .min((tau_nom_cap / per_step).saturating_sub(1))
            .min(opts.max_table_steps.unwrap_or(u64::MAX));
        if table_steps == 0 {
            return Err(Error::config(format!(
                "{m} plants are too many for this adapter's storage buffers"
            )));
        }
        let (params, segment, table, plants, tau_nom) =
            ctx.scoped("allocating GPU buffers", || {
                let params = ctx
                    .device
                    .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: Some("params"),
                        contents: &p.pack(&params),
                        usage: wgpu::BufferUsages::UNIFORM,
                    });
                let plants = ctx
                    .device
                    .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: Some("plants"),
                        contents: &p.pack(&plant_params),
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
                    size: (table_steps + 1) * RECORD as u64 * vec4,
                    usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
                let tau_nom = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("tau_nom"),
                    size: (table_steps + 1) * per_step,
                    usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
                (params, segment, table, plants, tau_nom)
            })?;

        // Gain sets per chunk: P × M closed loops within the storage limits, and
        // ceil(P / (workgroup · loops per invocation)) × M workgroups within the dispatch limit.
        let stride = STATE_REALS * p.bytes() * m as u64;
        let by_binding = ctx.limits.max_storage_buffer_binding_size / stride;
        let by_buffer = ctx.limits.max_buffer_size / stride;
        let by_groups = u64::from(ctx.limits.max_compute_workgroups_per_dimension) / m as u64
            * u64::from(wg)
            * u64::from(loops_per_invocation);
        let mut chunk_cap = by_binding.min(by_buffer).min(by_groups) as usize;
        if let Some(c) = opts.max_chunk {
            chunk_cap = chunk_cap.min(c.max(1));
        }
        if chunk_cap == 0 {
            return Err(Error::config(format!(
                "{m} plants are too many for this adapter's dispatch limits"
            )));
        }
        let mut ev = GpuEvaluator {
            ctx,
            ensemble,
            opts,
            pipeline,
            bgl,
            params,
            segment,
            table,
            plants,
            tau_nom,
            table_steps,
            table_step0: None,
            chunk_cap,
            loops_per_invocation,
            buffers: None,
        };
        ev.fill_table(0)?;
        Ok(ev)
    }

    pub fn adapter(&self) -> &AdapterSummary {
        &self.ctx.adapter
    }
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

    /// The per-step records of `shaders/closed_loop.wgsl` (see `step_reference` there) for
    /// steps step0..=step0 + table_steps, computed in f64: the reference's stage defects of q_d
    /// and q̇_d (shared), and per plant the changes of its inverse dynamics τ_nom on the
    /// reference, taken here before rounding to the shader's precision.
    fn fill_table(&mut self, step0: u64) -> Result<()> {
        if self.table_step0 == Some(step0) {
            return Ok(());
        }
        let sc = &self.ensemble.first().scenario;
        let h = sc.dt;
        let records = self.table_steps as usize + 1;
        // The same time expressions as sim.rs: t_n = n·dt and t_n + dt/2; each quantity is
        // evaluated once per node, the record of step n also reads node n + 1.
        let nodes: Vec<f64> = (step0..=step0 + self.table_steps + 1)
            .map(|n| n as f64 * h)
            .collect();
        let halves: Vec<f64> = nodes[..records].iter().map(|t| t + 0.5 * h).collect();
        // a − b − c·w, per component.
        let defect = |a: [f64; 3], b: [f64; 3], c: f64, w: [f64; 3]| {
            std::array::from_fn::<f64, 3, _>(|j| (a[j] - b[j]) - c * w[j])
        };
        let diff = |a: [f64; 3], b: [f64; 3]| std::array::from_fn::<f64, 3, _>(|j| a[j] - b[j]);
        let push = |v: &mut Vec<f64>, a: [f64; 3]| {
            v.extend_from_slice(&a);
            v.push(0.0);
        };
        // q_d, q̇_d, q̈_d, sin q_d, cos q_d at t.
        let at = |t: &f64| {
            let r = sc.reference(*t);
            let qd_ddot = sc.desired.second_derivative(*t);
            (
                r.qd,
                r.qd_dot,
                qd_ddot,
                r.qd.map(f64::sin),
                r.qd.map(f64::cos),
            )
        };
        let (node, half): (Vec<_>, Vec<_>) = (
            nodes.iter().map(at).collect(),
            halves.iter().map(at).collect(),
        );
        let simpson = |x0: [f64; 3], xh: [f64; 3], x1: [f64; 3]| {
            std::array::from_fn::<f64, 3, _>(|j| (x0[j] + 4.0 * xh[j] + x1[j]) / 6.0)
        };
        // Four 3-vectors as three vec4: a, b, c in xyz, d in the w's (`vec3x4` in the shader).
        let push4 = |v: &mut Vec<f64>, [a, b, c, d]: [[f64; 3]; 4]| {
            for (x, w) in [(a, d[0]), (b, d[1]), (c, d[2])] {
                v.extend_from_slice(&x);
                v.push(w);
            }
        };
        let mut v = Vec::with_capacity(records * RECORD * 4);
        for k in 0..records {
            let (qd0, v0, a0, s0, c0) = node[k];
            let (qdh, vh, ah, sh, ch) = half[k];
            let (qd1, v1, a1, _, _) = node[k + 1];
            push4(&mut v, [s0, c0, a0, v0]);
            push4(&mut v, [sh, ch, ah, vh]);
            // Stage 2 and the update; the shader derives stages 3 and 4 from them.
            push4(
                &mut v,
                [
                    defect(qdh, qd0, 0.5 * h, v0),
                    defect(qd1, qd0, h, simpson(v0, vh, v1)),
                    defect(vh, v0, 0.5 * h, a0),
                    defect(v1, v0, h, simpson(a0, ah, a1)),
                ],
            );
            push(&mut v, qd1);
        }
        debug_assert_eq!(v.len(), records * RECORD * 4);
        // Per plant: τ_nom(t_n + h/2) − τ_nom(t_n) and τ_nom(t_n+1) − τ_nom(t_n), with
        // τ_nom(t_n+1) in their w and the third vec4's x.
        let per_plant: Vec<Vec<f64>> = self
            .ensemble
            .loops
            .par_iter()
            .map(|cl| {
                let node: Vec<[f64; 3]> = nodes.iter().map(|&t| tau_nom(cl, t)).collect();
                let half: Vec<[f64; 3]> = halves.iter().map(|&t| tau_nom(cl, t)).collect();
                let mut w = Vec::with_capacity(records * TAU_NOM_RECORD * 4);
                for k in 0..records {
                    let [dh, d1, next] = [
                        diff(half[k], node[k]),
                        diff(node[k + 1], node[k]),
                        node[k + 1],
                    ];
                    w.extend_from_slice(&[dh[0], dh[1], dh[2], next[0]]);
                    w.extend_from_slice(&[d1[0], d1[1], d1[2], next[1]]);
                    w.extend_from_slice(&[next[2], 0.0, 0.0, 0.0]);
                }
                w
            })
            .collect();
        let p = self.opts.precision;
        self.ctx.queue.write_buffer(&self.table, 0, &p.pack(&v));
        self.ctx
            .queue
            .write_buffer(&self.tau_nom, 0, &p.pack(&per_plant.concat()));
        self.table_step0 = Some(step0);
        Ok(())
    }

    fn ensure_capacity(&mut self, n: usize) -> Result<()> {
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
                &self.params,
                &self.segment,
                &gains,
                &self.table,
                &state,
                &fitness,
                &self.plants,
                &self.tau_nom,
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

    /// Gain sets `gains` on every plant; appends their costs to `out`, gain-major.
    fn evaluate_chunk(&mut self, gains: &[Gains], out: &mut Vec<f64>) -> Result<()> {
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

        let n = self.ensemble.steps();
        let per_dispatch = (self.opts.work_per_dispatch / loops as u64).clamp(1, self.table_steps);
        let groups_per_plant =
            (count as u32).div_ceil(self.loops_per_invocation * self.opts.workgroup_size);
        let mut step0 = 0;
        while step0 < n {
            let steps = per_dispatch.min(n - step0);
            let table_step0 = self.table_step0.unwrap_or(0);
            if step0 < table_step0 || step0 + steps > table_step0 + self.table_steps {
                self.fill_table(step0)?;
            }
            let last = step0 + steps == n;
            let seg: [u32; 8] = [
                step0 as u32,
                steps as u32,
                u32::from(step0 == 0),
                u32::from(last),
                count as u32,
                self.table_step0.unwrap_or(0) as u32,
                groups_per_plant,
                (self.table_steps + 1) as u32,
            ];
            self.ctx
                .queue
                .write_buffer(&self.segment, 0, bytemuck::cast_slice(&seg));
            let Some(b) = self.buffers.as_ref() else {
                return Err(Error::device("buffers missing"));
            };
            let mut enc = self
                .ctx
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("closed_loop"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(&self.pipeline);
                pass.set_bind_group(0, &b.bind_group, &[]);
                pass.dispatch_workgroups(groups_per_plant * m as u32, 1, 1);
            }
            if last {
                enc.copy_buffer_to_buffer(&b.fitness, 0, &b.staging, 0, loops as u64 * p.bytes());
            }
            self.ctx.submit_and_wait(enc.finish(), self.opts.timeout)?;
            step0 += steps;
        }
        let Some(b) = self.buffers.as_ref() else {
            return Err(Error::device("buffers missing"));
        };
        let bytes = self
            .ctx
            .read_back(&b.staging, loops as u64 * p.bytes(), self.opts.timeout)?;
        let by_plant: Vec<f64> = p
            .unpack(&bytes)
            .into_iter()
            .map(|v| {
                if v >= 0.0 && v.is_finite() {
                    v
                } else {
                    f64::INFINITY
                }
            })
            .collect();
        // The shader writes plant-major (m·count + g); the seam is gain-major.
        out.extend(gain_major(&by_plant, count, m));
        Ok(())
    }

    /// sin and cos of `xs` as the shader's `sin_cos` computes them (to test the f64 path).
    pub fn sin_cos(&self, xs: &[f64]) -> Result<Vec<(f64, f64)>> {
        let p = self.opts.precision;
        let ctx = &self.ctx;
        let (pipeline, bgl) = ctx.pipeline(
            p,
            &[LANES1, include_str!("../../shaders/sin_cos_check.wgsl")],
            "sin_cos_check",
            &[],
        )?;
        let n = xs.len().max(1) as u64;
        let (input, output, staging, bg) = ctx.scoped("allocating GPU buffers", || {
            let input = ctx
                .device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("xs"),
                    contents: &p.pack(xs),
                    usage: wgpu::BufferUsages::STORAGE,
                });
            let output = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("sin_cos"),
                size: n * 2 * p.bytes(),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            });
            let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("staging"),
                size: n * 2 * p.bytes(),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let bg = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: None,
                layout: &bgl,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: input.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: output.as_entire_binding(),
                    },
                ],
            });
            (input, output, staging, bg)
        })?;
        let mut enc = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: None,
                timestamp_writes: None,
            });
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &bg, &[]);
            pass.dispatch_workgroups((xs.len() as u32).div_ceil(WORKGROUP), 1, 1);
        }
        enc.copy_buffer_to_buffer(&output, 0, &staging, 0, n * 2 * p.bytes());
        ctx.submit_and_wait(enc.finish(), self.opts.timeout)?;
        let v = p.unpack(&ctx.read_back(&staging, n * 2 * p.bytes(), self.opts.timeout)?);
        drop(input);
        Ok(v.chunks_exact(2)
            .take(xs.len())
            .map(|c| (c[0], c[1]))
            .collect())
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
    fn ensemble(&self) -> &Ensemble {
        &self.ensemble
    }
    fn prepare(&mut self, n: usize) -> Result<()> {
        self.ensure_capacity(n.min(self.chunk_cap))
    }
    fn evaluate_each(&mut self, gains: &[Gains]) -> Result<Vec<f64>> {
        let mut out = Vec::with_capacity(gains.len() * self.ensemble.plants());
        let cap = self.chunk_cap;
        for chunk in gains.chunks(cap) {
            self.evaluate_chunk(chunk, &mut out)?;
        }
        Ok(out)
    }
}
