//! The records that cross the host/device boundary and feed the CPU's f32 twin, one
//! `#[repr(C)]` `Pod` type each, field for field as `shaders/records.wgsl` and `shaders/arm.wgsl`
//! declare them. The reals are f64 here (computed by `sim::tables`); the GPU uploads them
//! rounded to its `real` (`Precision::pack`), the f32 twin rounds them the same way.

use bytemuck::{Pod, Zeroable};

/// `Params`: the step and what every loop shares.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Params {
    /// dt, the divergence bound, 1/N, unused.
    pub dt_bound_inv_n: [f64; 4],
    /// dt/6 rounded to the kernel's `real` (hi), dt/6 − hi (lo), unused, unused.
    pub sixth: [f64; 4],
}

/// `PlantParams`: one plant of the ensemble (the planar arm's d1..d6 and G coefficients, τ_nom(0)
/// and the initial errors).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct PlantParams {
    /// d1..d4 (eq. 3).
    pub d1234: [f64; 4],
    /// d5, d6, gc1, gc2.
    pub d56_gc12: [f64; 4],
    /// gc3, τ_nom(0).
    pub gc3_tau0: [f64; 4],
    /// e1(0) = q_d(0) − q(0), unused.
    pub e1_0: [f64; 4],
    /// ė1(0), unused.
    pub e1_dot_0: [f64; 4],
}

/// `ArmParams`: the real arm's numbers.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ArmParams {
    /// Torque limits L1..L3 [N m] (0 where there are none), the sample period Ts \[s\].
    pub limit_ts: [f64; 4],
    /// The cost's weights of mrse, rms_tau and tv_tau, and 1/T.
    pub cost: [f64; 4],
}

/// `Segment`: what one dispatch of a chunk does.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct Segment {
    /// First step of this dispatch.
    pub step0: u32,
    /// Steps in this dispatch.
    pub steps: u32,
    /// 1: start from x(0).
    pub first: u32,
    /// 1: write the fitness.
    pub last: u32,
    /// Gain sets in this chunk.
    pub gain_count: u32,
    /// The step at which `table` and `tau_nom_table` start.
    pub table_step0: u32,
    /// Workgroups per plant.
    pub groups_per_plant: u32,
    /// Steps + 1 that `tau_nom_table` holds per plant.
    pub table_len: u32,
}

/// `ArmCounts`: the real arm's counts, per chunk.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct ArmCounts {
    /// Ts/dt.
    pub sample_steps: u32,
    /// Noise records per plant: N/(Ts/dt) + 1.
    pub noise_samples: u32,
    /// Closed loops in this chunk (plants × gain sets): where the metrics start.
    pub total_loops: u32,
    /// Padding to 16 bytes.
    pub unused: u32,
}

/// `ChainParams` of shaders/chain.wgsl: a URDF robot's step, run and cost.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ChainParams {
    /// h, h/2, h/6 (each as the CPU loop forms it), the divergence bound.
    pub step: [f64; 4],
    /// N (the steps, as a real), 1/T, Ts (0 for continuous control), unused.
    pub run: [f64; 4],
    /// The cost's weights of mrse, rms_tau and tv_tau, unused.
    pub weights: [f64; 4],
}

/// `ChainCounts` of shaders/chain.wgsl, per chunk.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct ChainCounts {
    /// Ts/dt (1 for continuous control).
    pub sample_steps: u32,
    /// Noise records per plant.
    pub noise_samples: u32,
    /// Closed loops in this chunk (plants × gain sets): where the metrics start.
    pub total_loops: u32,
    /// Padding to 16 bytes.
    pub unused: u32,
}

/// The reals of f64 records, in order (what `Precision::pack` rounds and uploads).
pub fn reals<R: Pod>(records: &[R]) -> &[f64] {
    bytemuck::cast_slice(records)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each record has the size its WGSL struct has: vec4<real> fields (16 bytes in f32, 32 in
    /// f64 here) and u32 fields.
    #[test]
    fn sizes_match_the_shader() {
        assert_eq!(std::mem::size_of::<Params>(), 2 * 32);
        assert_eq!(std::mem::size_of::<PlantParams>(), 5 * 32);
        assert_eq!(std::mem::size_of::<ArmParams>(), 2 * 32);
        assert_eq!(std::mem::size_of::<Segment>(), 8 * 4);
        assert_eq!(std::mem::size_of::<ArmCounts>(), 4 * 4);
        assert_eq!(std::mem::size_of::<ChainParams>(), 3 * 32);
        assert_eq!(std::mem::size_of::<ChainCounts>(), 4 * 4);
        let chain = crate::eval::gpu::shader::assemble("chain", &[]).unwrap();
        for (name, fields) in [("ChainParams", 3), ("Segment", 8), ("ChainCounts", 4)] {
            let body = chain
                .split(&format!("struct {name} {{"))
                .nth(1)
                .and_then(|s| s.split('}').next())
                .unwrap_or_else(|| panic!("no struct {name} in the chain shader"));
            assert_eq!(
                body.lines().filter(|l| l.contains(':')).count(),
                fields,
                "{name}"
            );
        }
        let wgsl = crate::eval::gpu::shader::assemble("arm", &[]).unwrap();
        for (name, fields) in [
            ("Params", 2),
            ("PlantParams", 5),
            ("ArmParams", 2),
            ("Segment", 8),
            ("ArmCounts", 4),
        ] {
            let body = wgsl
                .split(&format!("struct {name} {{"))
                .nth(1)
                .and_then(|s| s.split('}').next())
                .unwrap_or_else(|| panic!("no struct {name} in the shader"));
            let n = body.lines().filter(|l| l.contains(':')).count();
            assert_eq!(n, fields, "{name}");
        }
    }
}
