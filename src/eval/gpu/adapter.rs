//! The wgpu instance, the adapters it finds, how they rank and which one a context opens.

use serde::Serialize;

use crate::error::{Error, Result};

/// One adapter as `rise-pso devices` lists it.
#[derive(Clone, Debug, Serialize)]
pub struct AdapterSummary {
    /// The adapter's name, e.g. `NVIDIA H100 80GB HBM3` or `llvmpipe (LLVM 15.0.7, 256 bits)`.
    pub name: String,
    /// The graphics API wgpu reaches it through, lowercase: `vulkan`, `metal`, `dx12`, `gl`.
    pub backend: String,
    /// wgpu's device type: `DiscreteGpu`, `IntegratedGpu`, `VirtualGpu`, `Cpu` or `Other`.
    pub device_type: String,
    /// The driver's name and version information.
    pub driver: String,
    /// Whether the adapter offers 64-bit shader floats (SHADER_F64), which `--precision f64`
    /// needs.
    pub f64: bool,
}

/// A wgpu instance for compute: no display handle, backends and flags from the environment
/// (`WGPU_BACKEND` etc.). Every instance of this crate is made here.
pub(super) fn instance() -> wgpu::Instance {
    runtime_dir::ensure();
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

/// A private `XDG_RUNTIME_DIR` for a process that has none.
///
/// Mesa's implicit Vulkan layer `VK_LAYER_MESA_device_select` (libVkLayer_MESA_device_select,
/// installed with mesa-vulkan-drivers) looks for the Wayland compositor's GPU in
/// `vkEnumeratePhysicalDevices`: it calls `wl_display_connect(NULL)`, and libwayland-client,
/// when `XDG_RUNTIME_DIR` is unset or not absolute (and `WAYLAND_DISPLAY` is not an absolute
/// path), prints `error: XDG_RUNTIME_DIR is invalid or not set in the environment.` on stderr:
/// once per enumeration, on a successful run. With a runtime folder that holds no socket the
/// connection fails quietly, as it fails without one, and the layer orders the adapters as
/// before.
///
/// The folder is `rise-pso-runtime-<uid>` in the temp dir, made 0700 or reused only if it is
/// a real folder of ours with mode 0700; otherwise nothing is set (and the message stays).
/// The variable is set once, before the first wgpu instance, so before any Mesa, LLVM or
/// Vulkan loader thread that reads the environment from C exists; reads from Rust take std's
/// lock on the environment.
#[cfg(target_os = "linux")]
mod runtime_dir {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
    use std::path::{Path, PathBuf};
    use std::sync::Once;

    pub(super) fn ensure() {
        static ONCE: Once = Once::new();
        ONCE.call_once(|| {
            let absolute = |var| std::env::var_os(var).is_some_and(|v| Path::new(&v).is_absolute());
            if absolute("XDG_RUNTIME_DIR")
                || absolute("WAYLAND_DISPLAY")
                || std::env::var_os("WAYLAND_SOCKET").is_some()
            {
                return;
            }
            if let Some(dir) = private_dir() {
                std::env::set_var("XDG_RUNTIME_DIR", &dir);
            }
        });
    }

    fn private_dir() -> Option<PathBuf> {
        let uid = std::fs::metadata("/proc/self").ok()?.uid();
        let dir = std::env::temp_dir().join(format!("rise-pso-runtime-{uid}"));
        if !dir.is_absolute() {
            return None;
        }
        if std::fs::DirBuilder::new().mode(0o700).create(&dir).is_ok() {
            return Some(dir);
        }
        let m = std::fs::symlink_metadata(&dir).ok()?;
        let ours = m.is_dir() && m.uid() == uid && m.permissions().mode() & 0o777 == 0o700;
        ours.then_some(dir)
    }
}

#[cfg(not(target_os = "linux"))]
mod runtime_dir {
    pub(super) fn ensure() {}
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
