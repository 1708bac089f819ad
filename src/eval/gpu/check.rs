//! The `sin_cos` check kernel: the shader's sine and cosine on given arguments, so that tests
//! can compare them with the host's.

use wgpu::util::DeviceExt;

use super::buffers::read_back;
use super::GpuEvaluator;
use crate::error::Result;

/// Workgroup size of the sin_cos check kernel.
const WORKGROUP: u32 = 64;

impl GpuEvaluator {
    /// sin and cos of `xs` as the shader's `sin_cos` computes them (to test the f64 path).
    pub fn sin_cos(&self, xs: &[f64]) -> Result<Vec<(f64, f64)>> {
        let p = self.opts.precision;
        let ctx = &self.ctx;
        let (pipeline, bgl) = ctx.pipeline(p, "sin_cos_check", &[], "sin_cos_check", &[])?;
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
        let v = p.unpack(&read_back(
            ctx,
            &staging,
            n * 2 * p.bytes(),
            self.opts.timeout,
        )?);
        drop(input);
        Ok(v.chunks_exact(2)
            .take(xs.len())
            .map(|c| (c[0], c[1]))
            .collect())
    }
}
