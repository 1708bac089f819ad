//! The device and queue, opened once, and the pipelines compiled on them from the kernels that
//! `shader` assembles.

use std::borrow::Cow;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use super::adapter::{self, AdapterSummary};
use super::shader;
use super::Precision;
use crate::error::{Error, Result};

/// A wgpu error or message on one line.
pub(super) fn one_line(s: impl std::fmt::Display) -> String {
    s.to_string()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

/// Instance, adapter, device and queue, made once, and the pipelines compiled on them. One
/// context can serve several evaluators (`GpuEvaluator::on`): a command that evaluates on
/// several plant sets or scenarios opens the device and compiles the shader once.
pub struct GpuContext {
    /// The logical device, opened with the adapter's own limits (and SHADER_F64 when asked).
    pub device: wgpu::Device,
    /// The device's queue every dispatch is submitted to.
    pub queue: wgpu::Queue,
    /// The adapter the device was opened on.
    pub adapter: AdapterSummary,
    pub(super) limits: wgpu::Limits,
    /// Whether the device was opened with SHADER_F64.
    pub(super) f64: bool,
    /// The first uncaptured device error or loss, if any.
    fault: Arc<Mutex<Option<String>>>,
    /// Compiled pipelines by precision, entry point and override constants.
    pipelines: Mutex<HashMap<String, (wgpu::ComputePipeline, wgpu::BindGroupLayout)>>,
}

impl GpuContext {
    /// Opens the best adapter (see [`list_adapters`](super::list_adapters)) whose name
    /// contains `adapter_name` (case-insensitive) and, with `need_f64`, that has SHADER_F64.
    pub fn new(adapter_name: Option<&str>, need_f64: bool) -> Result<GpuContext> {
        let instance = adapter::instance();
        let all = adapter::ranked_adapters(&instance);
        let adapter = adapter::choose(&all, adapter_name, need_f64)?;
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
            adapter: adapter::summary(adapter),
            limits,
            f64: need_f64,
            fault,
            pipelines: Mutex::new(HashMap::new()),
        })
    }

    /// The first device error or loss so far, as an error.
    pub(super) fn check(&self) -> Result<()> {
        let slot = self.fault.lock().unwrap_or_else(|p| p.into_inner());
        match slot.as_ref() {
            Some(msg) => Err(Error::device(msg.clone())),
            None => Ok(()),
        }
    }

    /// Submits and waits, at most `timeout`.
    pub(super) fn submit_and_wait(
        &self,
        cmd: wgpu::CommandBuffer,
        timeout: Duration,
    ) -> Result<()> {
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
    pub(super) fn scoped<T>(&self, what: &str, make: impl FnOnce() -> T) -> Result<T> {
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
    pub(super) fn pipeline(
        &self,
        precision: Precision,
        root: &str,
        defines: &[&str],
        entry: &str,
        constants: &[(&str, f64)],
    ) -> Result<(wgpu::ComputePipeline, wgpu::BindGroupLayout)> {
        self.pipeline_with(precision, "", root, defines, entry, constants)
    }

    /// [`GpuContext::pipeline`] of a kernel that begins with `header` (the constants its
    /// array sizes need, such as the chain kernel's joint count).
    pub(super) fn pipeline_with(
        &self,
        precision: Precision,
        header: &str,
        root: &str,
        defines: &[&str],
        entry: &str,
        constants: &[(&str, f64)],
    ) -> Result<(wgpu::ComputePipeline, wgpu::BindGroupLayout)> {
        let mut defines = defines.to_vec();
        if precision == Precision::F64 {
            defines.push("F64");
        }
        let source = format!("{header}{}", shader::assemble(root, &defines)?);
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
}
