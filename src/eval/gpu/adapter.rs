//! The wgpu instance, the adapters it finds, how they rank and which one a context opens.

use serde::Serialize;

use crate::error::{Error, Result};

/// One adapter as `rise-pso devices` lists it.
#[derive(Clone, Debug, Serialize)]
pub struct AdapterSummary {
    pub name: String,
    pub backend: String,
    pub device_type: String,
    pub driver: String,
    pub f64: bool,
}

pub(super) fn instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

pub(super) fn summary(a: &wgpu::Adapter) -> AdapterSummary {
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
pub(super) fn ranked_adapters(instance: &wgpu::Instance) -> Vec<wgpu::Adapter> {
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

/// The best of the ranked adapters `all` whose name contains `adapter_name`
/// (case-insensitive) and, if `need_f64`, that has SHADER_F64.
pub(super) fn choose<'a>(
    all: &'a [wgpu::Adapter],
    adapter_name: Option<&str>,
    need_f64: bool,
) -> Result<&'a wgpu::Adapter> {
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
    Ok(candidates[0])
}
