//! A serial chain of N joints (a robot read from its URDF, [`crate::model::urdf`]) behind the
//! [`Dynamics`] seam: the plant (M(q) + diag(a)) q̈ + h(q, q̇) + b q̇ + f sgn(q̇) + τ_d = τ.
//!
//! [`ChainModel`] is plain data: per moving joint its type, axis, the placement of its frame
//! in the parent body's frame, and the rigid body it moves (every link fixed to it lumped in),
//! with armature a, viscous damping b and Coulomb friction f. [`Chain`] is the same with
//! the spatial inertias precomputed, for a joint count N known at compile time.
//!
//! Forward dynamics is Featherstone's articulated-body algorithm in world coordinates
//! ([`Chain::forward_dynamics`]), written once over [`Real`] so that one closed loop or a lane
//! vector of them runs the same code. [`Chain::inverse_dynamics`] is the recursive
//! Newton–Euler algorithm in body coordinates, an independent computation: it gives h(q, q̇)
//! and, column by column, M(q) ([`Chain::mass_matrix`]), which the tests hold the
//! articulated-body result against.
//!
//! Conventions: a body's frame is its joint's frame (URDF: the child link's frame); spatial
//! vectors are (angular; linear); the base is fixed at the root link's origin, gravity g along
//! −z of the root link.
//!
//! One algorithm a file, as Pinocchio splits them: this module the model and [`Chain`]'s
//! construction and its `Dynamics` impl, `aba` the articulated-body algorithm, `rnea` the
//! recursive Newton–Euler algorithm and the mass matrix, `device` the bodies' constants and
//! the GPU's link table. The impl and its per-instruction-set copies stay here: the module a
//! function is defined in decides its codegen unit, and with the copies in `aba` LLVM
//! compiled the algorithm to twice the instructions (callgrind, Panda, 64 x 200).

mod aba;
mod device;
mod rnea;

use nalgebra::{Matrix3, Vector3};

use crate::error::{Error, Result};
use crate::isa::multiversion;
use crate::model::dynamics::Dynamics;
use crate::model::inertia;
use crate::model::real::Real;

pub use device::{device_links, DEVICE_LINK};
use device::{links, Link};

/// The most moving joints a chain may have.
pub const MAX_JOINTS: usize = 12;

/// How a joint moves its body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis by q \[rad\] (URDF `revolute` and `continuous`).
    Revolute,
    /// Translation along the axis by q \[m\].
    Prismatic,
}

/// One moving joint and the rigid body it moves.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    /// The joint's name in the URDF.
    pub joint: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// The unit axis, in the body's (the joint's) frame.
    pub axis: Vector3<f64>,
    /// The orientation of the joint frame at q = 0 in the parent body's frame.
    pub rotation: Matrix3<f64>,
    /// The origin of the joint frame in the parent body's frame \[m\].
    pub translation: Vector3<f64>,
    /// Mass of the body and everything lumped into it \[kg\].
    pub mass: f64,
    /// Its centre of mass in the body frame \[m\] (0 for a massless body).
    pub com: Vector3<f64>,
    /// Its inertia about the centre of mass, in the body frame's axes [kg m²].
    pub inertia: Matrix3<f64>,
    /// Armature a (rotor inertia through the gearbox) [kg m², kg].
    pub armature: f64,
    /// Viscous damping b [N m s/rad, N s/m].
    pub damping: f64,
    /// Coulomb friction f [N m, N].
    pub friction: f64,
    /// The URDF's effort limit [N m, N], if it gives one.
    pub effort: Option<f64>,
    /// The URDF's position limits, if any (none for a `continuous` joint).
    pub limits: Option<(f64, f64)>,
}

/// A serial chain of moving joints from a fixed base.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainModel {
    /// The robot's name in the URDF.
    pub name: String,
    /// The root link (the fixed base).
    pub root: String,
    /// The link the chain ends at.
    pub tip: String,
    /// The bodies, base to tip.
    pub bodies: Vec<Body>,
    /// Gravitational acceleration g along −z of the root link [m/s²].
    pub gravity: f64,
    /// The payload \[kg\], a point mass at `tip_origin`, lumped into the last body.
    pub payload: f64,
    /// The origin of the tip link's frame in the last body's frame \[m\].
    pub tip_origin: Vector3<f64>,
    /// What the reader accepted but no physical robot has (a link's inertia that breaks the
    /// triangle inequality), one line each, naming the file and the link: for the front end
    /// to show.
    pub warnings: Vec<String>,
}

impl Body {
    /// The body with a point mass `m` at `at` (body frame) lumped in; a negative `m` takes one
    /// out. The inertia about the new centre of mass by the parallel-axis theorem.
    pub fn with_point_mass(&self, m: f64, at: Vector3<f64>) -> Body {
        let total = self.mass + m;
        let c = if total == 0.0 {
            Vector3::zeros()
        } else {
            (self.mass * self.com + m * at) / total
        };
        let shift = |mass: f64, p: Vector3<f64>| {
            let d = p - c;
            mass * (Matrix3::identity() * d.norm_squared() - d * d.transpose())
        };
        Body {
            mass: total,
            com: c,
            inertia: self.inertia + shift(self.mass, self.com) + shift(m, at),
            ..self.clone()
        }
    }
}

impl ChainModel {
    /// The chain with body j's mass scaled by 1 + `mass[j]` and its inertia about the centre
    /// of mass by 1 + `inertia[j]` (each list empty or N long), and `payload` \[kg\] added to
    /// the robot's. The robot's own payload is not scaled: it is taken out of the last body,
    /// which is scaled, and put back with the extra payload. `what` names the plant in an
    /// error.
    pub fn perturbed(
        &self,
        mass: &[f64],
        inertia: &[f64],
        payload: f64,
        what: &str,
    ) -> Result<ChainModel> {
        let mut m = self.clone();
        let n = m.joints();
        let rel = |v: &[f64], j: usize| v.get(j).copied().unwrap_or(0.0);
        let last_scaled = rel(mass, n - 1) != 0.0 || rel(inertia, n - 1) != 0.0;
        if last_scaled && self.payload != 0.0 {
            m.bodies[n - 1] = m.bodies[n - 1].with_point_mass(-self.payload, self.tip_origin);
        }
        for (j, b) in m.bodies.iter_mut().enumerate() {
            let (dm, di) = (rel(mass, j), rel(inertia, j));
            b.mass *= 1.0 + dm;
            b.inertia *= 1.0 + di;
            for (name, d) in [("mass", dm), ("inertia", di)] {
                if 1.0 + d < 0.0 {
                    return Err(Error::config(format!(
                        "{what}: {name} change {d} makes joint '{}'s body's {name} negative",
                        b.joint
                    )));
                }
            }
        }
        m.payload += payload;
        if m.payload < 0.0 {
            return Err(Error::config(format!(
                "{what}: payload {payload} makes the robot's payload {} (must be >= 0)",
                m.payload
            )));
        }
        let added = if last_scaled { m.payload } else { payload };
        if added != 0.0 {
            m.bodies[n - 1] = m.bodies[n - 1].with_point_mass(added, self.tip_origin);
        }
        m.validate()
            .map_err(|e| Error::config(format!("{what}: {e}")))?;
        Ok(m)
    }

    /// Moving joints.
    pub fn joints(&self) -> usize {
        self.bodies.len()
    }

    /// The joints' names, base to tip.
    pub fn joint_names(&self) -> Vec<String> {
        self.bodies.iter().map(|b| b.joint.clone()).collect()
    }

    /// Refuses a chain of no or more than [`MAX_JOINTS`] joints, a negative or non-finite
    /// mass, armature, damping or friction, an inertia that is not finite, a body that cannot
    /// move (a mass or a principal moment of inertia of at most [`inertia::MIN_VALUE`], as
    /// MuJoCo's compiler refuses it: [`inertia::immovable`]) and a joint whose lower limit is
    /// above its upper one.
    pub fn validate(&self) -> Result<()> {
        let n = self.bodies.len();
        if n == 0 || n > MAX_JOINTS {
            return Err(Error::config(format!(
                "robot '{}': {n} moving joints between '{}' and '{}'; a chain has 1 to {MAX_JOINTS}",
                self.name, self.root, self.tip
            )));
        }
        if !self.gravity.is_finite() {
            return Err(Error::config("robot.gravity must be finite"));
        }
        for b in &self.bodies {
            let name = &b.joint;
            for (what, v) in [
                ("mass", b.mass),
                ("armature", b.armature),
                ("damping", b.damping),
                ("friction", b.friction),
            ] {
                if !v.is_finite() || v < 0.0 {
                    return Err(Error::config(format!(
                        "joint '{name}': {what} must be a finite number >= 0, got {v}"
                    )));
                }
            }
            if b.inertia.iter().any(|x| !x.is_finite()) || b.com.iter().any(|x| !x.is_finite()) {
                return Err(Error::config(format!(
                    "joint '{name}': its body's inertia is not finite"
                )));
            }
            if let Some(p) = inertia::immovable(b.mass, &b.com, &b.inertia) {
                return Err(Error::config(format!("joint '{name}': its body {p}")));
            }
            if let Some((lo, hi)) = b.limits {
                if lo.is_nan() || hi.is_nan() || lo > hi {
                    return Err(Error::config(format!(
                        "joint '{name}': the lower limit {lo} is above the upper limit {hi}"
                    )));
                }
            }
        }
        Ok(())
    }
}

/// A [`ChainModel`] of up to N joints ready for the loop: the spatial inertias precomputed.
///
/// N is the capacity the loop is compiled for; a chain of n < N joints pads the rest, whose
/// q̈ is 0 (their state stays 0, and so does a law's torque on them). The algorithms loop
/// over the n bodies with a bound known at run time only, so that each capacity compiles to
/// one body of code rather than N unrolled copies.
#[derive(Clone, Copy, Debug)]
pub struct Chain<const N: usize> {
    links: [Link; N],
    /// The chain's joints, ≤ N; the others are padding and stay at rest.
    n: usize,
    gravity: f64,
}

impl<const N: usize> Chain<N> {
    /// The chain of `model`, which must have at most N joints.
    pub fn new(model: &ChainModel) -> Result<Chain<N>> {
        let n = model.bodies.len();
        if n > N {
            return Err(Error::config(format!(
                "a chain of {n} joints cannot run in a loop compiled for {N}"
            )));
        }
        let pad = Link {
            revolute: true,
            s: [0.0, 0.0, 1.0],
            ro: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            po: [0.0; 3],
            ia: [[0.0; 3]; 3],
            ib: [[0.0; 3]; 3],
            mass: 0.0,
            armature: 0.0,
            damping: 0.0,
            friction: 0.0,
            zr: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            zp: [0.0; 3],
            zc: [0.0; 3],
            zic: [0.0; 6],
        };
        let links = links(model);
        Ok(Chain {
            links: std::array::from_fn(|i| links.get(i).copied().unwrap_or(pad)),
            n,
            gravity: model.gravity,
        })
    }
}

impl<const N: usize> Dynamics<N> for Chain<N> {
    /// q̈ by the articulated-body algorithm ([`Chain::articulated_body`]), compiled for the
    /// widest registers this CPU has.
    ///
    /// Unlike the paper arm's closed form, the algorithm is not inlined into the loop: it is a
    /// function of its own, compiled once per instruction set with that set's target features
    /// (a function inlined into the loop would be compiled into every copy of the loop, and
    /// one called without target features would run on SSE2 alone).
    #[inline(always)]
    fn forward_dynamics<T: Real>(
        &self,
        q: &[T; N],
        qdot: &[T; N],
        tau: &[T; N],
        tau_d: &[T; N],
    ) -> [T; N] {
        aba(self, q, qdot, tau, tau_d)
    }

    /// The articulated-body algorithm with `extra` added to each joint's armature: the same
    /// solve as (M + diag(a + extra)) q̈ = τ − h − …, compiled apart from RK4's.
    #[inline(always)]
    fn forward_dynamics_implicit<T: Real>(
        &self,
        q: &[T; N],
        qdot: &[T; N],
        tau: &[T; N],
        tau_d: &[T; N],
        extra: &[T; N],
    ) -> [T; N] {
        aba_implicit(self, q, qdot, tau, tau_d, extra)
    }

    fn damping(&self, j: usize) -> f64 {
        self.links[j].damping
    }
}

multiversion! {
    /// [`Chain::articulated_body`] compiled per instruction set (AVX-512, AVX2, each with FMA,
    /// and a baseline never inlined), the widest this CPU has.
    #[inline(always)]
    fn aba[T: Real, const N: usize](
        c: &Chain<N>,
        q: &[T; N],
        qdot: &[T; N],
        tau: &[T; N],
        tau_d: &[T; N],
    ) -> [T; N];
    fma #[inline(never)] => { c.articulated_body(q, qdot, tau, tau_d, None) }
}

multiversion! {
    /// [`Chain::articulated_body`] with an implicit step's extra armature, compiled per
    /// instruction set as [`aba`] is.
    #[inline(always)]
    fn aba_implicit[T: Real, const N: usize](
        c: &Chain<N>,
        q: &[T; N],
        qdot: &[T; N],
        tau: &[T; N],
        tau_d: &[T; N],
        extra: &[T; N],
    ) -> [T; N];
    fma #[inline(never)] => { c.articulated_body(q, qdot, tau, tau_d, Some(extra)) }
}
