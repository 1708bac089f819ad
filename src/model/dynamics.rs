//! The seam between the closed loop and the arm it drives: forward dynamics of N joints.
//!
//! The loop (`sim`) asks a [`Dynamics`] for q̈ and knows nothing else of the arm, so one loop
//! serves every model: the paper's closed-form planar 3R arm ([`robot::Plant`]) today, a chain
//! read from a URDF file next.
//!
//! [`robot::Plant`]: crate::model::robot::Plant

use crate::model::real::Real;

/// Forward dynamics of an arm of N joints, written once over [`Real`] (one `f64` run or a lane
/// vector of runs).
pub trait Dynamics<const N: usize> {
    /// q̈ of M(q)q̈ + h(q, q̇) + τ_d = τ: the arm's acceleration under the applied torque τ and
    /// the disturbance τ_d.
    fn forward_dynamics<T: Real>(
        &self,
        q: &[T; N],
        qdot: &[T; N],
        tau: &[T; N],
        tau_d: &[T; N],
    ) -> [T; N];

    /// q̈ of (M(q) + diag(`extra`)) q̈ + h(q, q̇) + τ_d = τ: the solve of an implicit
    /// integrator's step, `extra` the step times the velocity derivatives it takes implicitly
    /// (damping, an actuator's kv).
    fn forward_dynamics_implicit<T: Real>(
        &self,
        q: &[T; N],
        qdot: &[T; N],
        tau: &[T; N],
        tau_d: &[T; N],
        extra: &[T; N],
    ) -> [T; N];

    /// Joint j's viscous damping b \[N m s/rad\] (0 for an arm without).
    fn damping(&self, j: usize) -> f64;
}
