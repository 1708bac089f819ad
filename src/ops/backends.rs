//! The evaluators an operation asks for: [`Backends`] builds each one the [`BackendOptions`]
//! describe, sharing one GPU context between them; a URDF robot's is [`chain_evaluator`].

use std::cell::RefCell;
use std::sync::Arc;

use super::options::{Backend, BackendOptions};
use crate::error::Result;
use crate::eval::chain::ChainEvaluator;
use crate::eval::cpu::CpuEvaluator;
use crate::eval::gpu::{
    list_adapters, ChainGpuEvaluator, GpuContext, GpuEvaluator, GpuOptions, Precision,
};
use crate::eval::{Ensemble, Evaluator};
use crate::sim::chain::ChainEnsemble;

/// One evaluator of the backend `b` asks for (see [`Backends::make`]).
pub fn make_evaluator(b: &BackendOptions, cl: Ensemble) -> Result<Box<dyn Evaluator>> {
    Backends::new(b).make(cl)
}

/// The evaluator of a URDF robot: the CPU loop (f64, the reference, or f32 with `--precision
/// f32`), or the chain's WGSL kernel with `--backend gpu` (f32 or f64); `auto` takes a real
/// GPU where there is one and the CPU otherwise, as [`Backends::make`] does.
pub fn chain_evaluator(b: &BackendOptions, plants: ChainEnsemble) -> Result<Box<dyn Evaluator>> {
    let gpu = |plants| -> Result<ChainGpuEvaluator> {
        ChainGpuEvaluator::new(
            plants,
            GpuOptions {
                precision: b.gpu_precision(),
                adapter: b.adapter.clone(),
                workgroup_size: b.workgroup_size,
                loops_per_invocation: b.loops_per_invocation,
                ..GpuOptions::default()
            },
        )
    };
    let cpu = |plants| -> Result<Box<dyn Evaluator>> {
        Ok(Box::new(ChainEvaluator::with_precision(
            plants,
            b.threads,
            b.cpu_precision(),
        )?))
    };
    match b.backend {
        Backend::Gpu => Ok(Box::new(gpu(plants)?)),
        Backend::Cpu => cpu(plants),
        Backend::Auto => {
            let found = list_adapters();
            let real = found.iter().any(|a| a.device_type != "Cpu")
                && (b.gpu_precision() == Precision::F32
                    || found.iter().any(|a| a.f64 && a.device_type != "Cpu"));
            if real || b.adapter.is_some() {
                match gpu(plants.clone()) {
                    Ok(e) => {
                        eprintln!("rise-pso: backend auto -> {}", e.describe());
                        return Ok(Box::new(e));
                    }
                    Err(err) => eprintln!("rise-pso: backend auto: {err}; using cpu"),
                }
            }
            cpu(plants)
        }
    }
}

/// The evaluators of one command (paper's two rows, robust's three plant sets, a sweep's
/// points): on the GPU all on one context, so the device is opened and the shader compiled
/// once; `--backend auto` decides once and says so once.
pub struct Backends<'a> {
    pub(super) args: &'a BackendOptions,
    gpu: RefCell<Option<Arc<GpuContext>>>,
    /// What `auto` chose, after the first evaluator.
    chosen: RefCell<Option<Backend>>,
}

impl<'a> Backends<'a> {
    /// No evaluator made yet: the GPU context is opened, and `auto` decided, by the first
    /// [`Backends::make`].
    pub fn new(args: &'a BackendOptions) -> Backends<'a> {
        Backends {
            args,
            gpu: RefCell::new(None),
            chosen: RefCell::new(None),
        }
    }

    fn gpu(&self, cl: Ensemble) -> Result<GpuEvaluator> {
        let b = self.args;
        let shared = self.gpu.borrow().clone();
        let ctx = match shared {
            Some(ctx) => ctx,
            None => {
                let ctx = Arc::new(GpuContext::new(
                    b.adapter.as_deref(),
                    b.gpu_precision() == Precision::F64,
                )?);
                *self.gpu.borrow_mut() = Some(ctx.clone());
                ctx
            }
        };
        GpuEvaluator::on(
            ctx,
            cl,
            GpuOptions {
                precision: b.gpu_precision(),
                adapter: b.adapter.clone(),
                workgroup_size: b.workgroup_size,
                loops_per_invocation: b.loops_per_invocation,
                ..GpuOptions::default()
            },
        )
    }

    /// Builds the evaluator the `--backend` asks for, saying on stderr which one `auto` chose.
    ///
    /// `auto` takes a real GPU (discrete, integrated or virtual) when one is found; a software
    /// adapter (lavapipe, llvmpipe) is no faster than the CPU backend, so `auto` then uses
    /// `cpu`, in f64 unless `--precision f32` is given.
    pub fn make(&self, cl: Ensemble) -> Result<Box<dyn Evaluator>> {
        let b = self.args;
        let chosen = *self.chosen.borrow();
        match chosen.unwrap_or(b.backend) {
            Backend::Cpu => Ok(Box::new(CpuEvaluator::with_precision(
                cl,
                b.threads,
                b.cpu_precision(),
            )?)),
            Backend::Gpu => Ok(Box::new(self.gpu(cl)?)),
            Backend::Auto => {
                let found = list_adapters();
                let real = found.iter().any(|a| a.device_type != "Cpu")
                    && (b.gpu_precision() == Precision::F32
                        || found.iter().any(|a| a.f64 && a.device_type != "Cpu"));
                if real || b.adapter.is_some() {
                    match self.gpu(cl.clone()) {
                        Ok(e) => {
                            eprintln!("rise-pso: backend auto -> {}", e.describe());
                            *self.chosen.borrow_mut() = Some(Backend::Gpu);
                            return Ok(Box::new(e));
                        }
                        Err(err) => eprintln!("rise-pso: backend auto: {err}; using cpu"),
                    }
                }
                let e = CpuEvaluator::with_precision(cl, b.threads, b.cpu_precision())?;
                let why = if found.is_empty() {
                    "no GPU adapter found".to_string()
                } else if real {
                    "the GPU failed".to_string()
                } else {
                    format!(
                        "only software adapters found ({}); --backend gpu uses them",
                        found[0].name
                    )
                };
                eprintln!("rise-pso: backend auto -> {} ({why})", e.describe());
                *self.chosen.borrow_mut() = Some(Backend::Cpu);
                Ok(Box::new(e))
            }
        }
    }
}
