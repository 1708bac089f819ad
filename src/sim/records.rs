//! The records that cross the host/device boundary and feed the CPU's f32 twin, one
//! `#[repr(C)]` `Pod` type each. The WGSL structs are generated from these declarations
//! (`record!` describes each field, `shader::assemble` writes the struct), as are the layout
//! constants the kernels share with the host; tests/shader_layout.rs parses the kernels with
//! naga and checks that every struct's size and member offsets are the Rust record's. The reals
//! are f64 here (computed by `sim::tables`); the GPU uploads them rounded to its `real`
//! (`Precision::pack`), the f32 twin rounds them the same way.

use bytemuck::{Pod, Zeroable};

pub use crate::model::chain::DEVICE_LINK;
pub use crate::sim::tables::{RECORD, TAU_NOM_RECORD};

/// vec4 per closed loop in the real arm's state buffer (`ARM_FIELDS` of shaders/arm.wgsl):
/// (e1, sum), (ė1, comp), (μ, alive), (e2(0), Σ‖τ‖²), (e1's compensation, peak), (ė1's,
/// Σ‖τ‖²'s), (μ's, tv's), (held, tv), (τ_prev, max ‖e1‖).
pub const ARM_FIELDS: usize = 9;

/// A field of a [`Record`]: what its WGSL struct member is and where the Rust record has it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Field {
    /// The member's name (the Rust field's).
    pub name: &'static str,
    /// Its WGSL type.
    pub wgsl: &'static str,
    /// Its doc comment, which the WGSL member carries as a comment.
    pub doc: &'static str,
    /// Its offset in the Rust record.
    pub offset: usize,
    /// Its size in the Rust record.
    pub size: usize,
}

/// A record that a WGSL struct mirrors: its name and fields, in order.
pub trait Record: Pod {
    /// The struct's name (the Rust type's).
    const NAME: &'static str;
    /// The fields.
    const FIELDS: &'static [Field];
}

/// The WGSL type of a record's field type: f64 becomes the kernel's `real`.
pub trait WgslType {
    /// The type as WGSL writes it.
    const WGSL: &'static str;
}

impl WgslType for u32 {
    const WGSL: &'static str = "u32";
}
impl WgslType for f64 {
    const WGSL: &'static str = "real";
}
impl WgslType for [f64; 2] {
    const WGSL: &'static str = "vec2<real>";
}
impl WgslType for [f64; 3] {
    const WGSL: &'static str = "vec3<real>";
}
impl WgslType for [f64; 4] {
    const WGSL: &'static str = "vec4<real>";
}

/// Declares `#[repr(C)]` `Pod` records and their [`Record`] descriptions from one declaration.
macro_rules! records {
    ($(
        $(#[doc = $sdoc:literal])*
        #[derive($($derive:ident),*)]
        pub struct $name:ident {
            $( $(#[doc = $doc:literal])* pub $field:ident: $ty:ty, )*
        }
    )*) => {$(
        $(#[doc = $sdoc])*
        #[repr(C)]
        #[derive($($derive),*)]
        pub struct $name {
            $( $(#[doc = $doc])* pub $field: $ty, )*
        }

        impl Record for $name {
            const NAME: &'static str = stringify!($name);
            const FIELDS: &'static [Field] = &[$(Field {
                name: stringify!($field),
                wgsl: <$ty as WgslType>::WGSL,
                doc: concat!($($doc),*),
                offset: std::mem::offset_of!($name, $field),
                size: std::mem::size_of::<$ty>(),
            }),*];
        }
    )*};
}

records! {
    /// `Params`: the step and what every loop shares.
    #[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
    pub struct Params {
        /// dt, the divergence bound, 1/N, unused.
        pub dt_bound_inv_n: [f64; 4],
        /// dt/6 rounded to the kernel's `real` (hi), dt/6 − hi (lo), unused, unused.
        pub sixth: [f64; 4],
    }

    /// `PlantParams`: one plant of the ensemble (the planar arm's d1..d6 and G coefficients,
    /// τ_nom(0) and the initial errors).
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
    #[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
    pub struct ArmParams {
        /// Torque limits L1..L3 [N m] (0 where there are none), the sample period Ts \[s\].
        pub limit_ts: [f64; 4],
        /// The cost's weights of mrse, rms_tau and tv_tau, and 1/T.
        pub cost: [f64; 4],
    }

    /// `Segment`: what one dispatch of a chunk does.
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
        /// Workgroups per plant: ceil(gain_count / (GROUPS·LANES·WORKGROUP_SIZE)).
        pub groups_per_plant: u32,
        /// Steps + 1 that `tau_nom_table` holds per plant.
        pub table_len: u32,
    }

    /// `ArmCounts`: the real arm's counts, per chunk.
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
}

/// The reals of f64 records, in order (what `Precision::pack` rounds and uploads).
pub fn reals<R: Pod>(records: &[R]) -> &[f64] {
    bytemuck::cast_slice(records)
}
