//! The evaluators an operation asks for: [`Backends`] builds each one the [`BackendOptions`]
//! describe, of any robot's [`Plants`], sharing one GPU context between them.

use std::cell::RefCell;
use std::sync::Arc;

use super::options::{Backend, BackendOptions};
use crate::error::Result;
use crate::eval::gpu::{list_adapters, GpuContext, GpuOptions, Precision};
use crate::eval::{Evaluator, Plants};

/// One evaluator of `plants` on the backend `b` asks for (see [`Backends::make`]).
pub fn make_evaluator(b: &BackendOptions, plants: &dyn Plants) -> Result<Box<dyn Evaluator>> {
    Backends::new(b).make(plants)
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

    fn gpu(&self, plants: &dyn Plants) -> Result<Box<dyn Evaluator>> {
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
        plants.gpu(
            ctx,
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
    pub fn make(&self, plants: &dyn Plants) -> Result<Box<dyn Evaluator>> {
        let b = self.args;
        let chosen = *self.chosen.borrow();
        match chosen.unwrap_or(b.backend) {
            Backend::Cpu => plants.cpu(b.threads, b.cpu_precision()),
            Backend::Gpu => self.gpu(plants),
            Backend::Auto => {
                let found = list_adapters();
                let real = found.iter().any(|a| a.device_type != "Cpu")
                    && (b.gpu_precision() == Precision::F32
                        || found.iter().any(|a| a.f64 && a.device_type != "Cpu"));
                if real || b.adapter.is_some() {
                    match self.gpu(plants) {
                        Ok(e) => {
                            b.notify.say(&format!("backend auto -> {}", e.describe()));
                            *self.chosen.borrow_mut() = Some(Backend::Gpu);
                            return Ok(e);
                        }
                        Err(err) => b.notify.say(&format!("backend auto: {err}; using cpu")),
                    }
                }
                let e = plants.cpu(b.threads, b.cpu_precision())?;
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
                b.notify
                    .say(&format!("backend auto -> {} ({why})", e.describe()));
                *self.chosen.borrow_mut() = Some(Backend::Cpu);
                Ok(e)
            }
        }
    }
}
