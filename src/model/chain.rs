//! A serial chain of N joints (a robot read from its URDF, [`crate::model::urdf`]) behind the
//! [`Dynamics`] seam: the plant (M(q) + diag(a)) q̈ + h(q, q̇) + b q̇ + f sgn(q̇) + τ_d = τ.
//!
//! [`ChainModel`] is plain data: per moving joint its type, axis, the placement of its frame
//! in the parent body's frame, and the rigid body it moves (every link fixed to it lumped in),
//! with armature a, viscous damping b and Coulomb friction f. [`Chain`] is the same with
//! the spatial inertias precomputed, for a joint count N known at compile time.
//!
//! Forward dynamics is Featherstone's articulated-body algorithm in body coordinates
//! ([`Chain::forward_dynamics`]), written once over [`Real`] so that one closed loop or a lane
//! vector of them runs the same code. [`Chain::inverse_dynamics`] is the recursive
//! Newton–Euler algorithm, an independent computation: it gives h(q, q̇) and, column by
//! column, M(q) ([`Chain::mass_matrix`]), which the tests hold the articulated-body result
//! against.
//!
//! Conventions: a body's frame is its joint's frame (URDF: the child link's frame); spatial
//! vectors are (angular; linear); the base is fixed at the root link's origin, gravity g along
//! −z of the root link.

use nalgebra::{Matrix3, Vector3};

use crate::error::{Error, Result};
use crate::model::dynamics::Dynamics;
use crate::model::real::Real;
use crate::model::spatial::{add, cross, dot, mm, mtv, mv, scale, splat3, sub, Inertia6, M3, V3};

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
    /// mass, armature, damping or friction, an inertia that is not finite, and a body whose
    /// articulated inertia about its own axis can be zero (a massless chain end without armature).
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
        }
        // The last body's own inertia about its axis (plus armature) is the articulated
        // inertia D of the articulated-body algorithm there: it must not vanish.
        let last = &self.bodies[n - 1];
        let d = last.armature
            + match last.kind {
                JointKind::Revolute => {
                    let s = last.axis;
                    let c = last.com;
                    (s.transpose() * last.inertia * s)[0]
                        + last.mass * (c.norm_squared() - c.dot(&s).powi(2))
                }
                JointKind::Prismatic => last.mass,
            };
        if d.is_nan() || d <= 0.0 {
            return Err(Error::config(format!(
                "joint '{}': nothing it moves has inertia about its axis (give the tip link \
                 mass and inertia, or robot.armature > 0)",
                last.joint
            )));
        }
        Ok(())
    }
}

/// One body of a [`Chain`], its constants as the kernel reads them.
#[derive(Clone, Copy, Debug)]
struct Link {
    revolute: bool,
    /// The unit axis s.
    s: [f64; 3],
    /// The joint frame's orientation in the parent frame at q = 0 (rows).
    ro: [[f64; 3]; 3],
    /// Its origin in the parent frame.
    po: [f64; 3],
    /// The spatial inertia about the body origin: A = I_c + m(|c|²1 − c cᵀ), B = m [c]×, C = m 1.
    ia: [[f64; 3]; 3],
    ib: [[f64; 3]; 3],
    mass: f64,
    armature: f64,
    damping: f64,
    friction: f64,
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

fn rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

impl Link {
    fn of(b: &Body) -> Link {
        let c = b.com;
        let a = b.inertia + b.mass * (Matrix3::identity() * c.norm_squared() - c * c.transpose());
        Link {
            revolute: b.kind == JointKind::Revolute,
            s: [b.axis.x, b.axis.y, b.axis.z],
            ro: rows(&b.rotation),
            po: [b.translation.x, b.translation.y, b.translation.z],
            ia: rows(&a),
            ib: rows(&(b.mass * skew(&c))),
            mass: b.mass,
            armature: b.armature,
            damping: b.damping,
            friction: b.friction,
        }
    }
}

/// Reals per body in [`device_links`].
pub const DEVICE_LINK: usize = 42;

/// The bodies' constants as the shader's `Link` reads them (shaders/chain.wgsl), the same
/// numbers [`Chain`] computes with, [`DEVICE_LINK`] per body: s, Ro (rows), po, Ro s, the
/// spatial inertia's A and B (rows), mass, armature, damping, friction, `limits[j]` (the
/// torque limit, ∞ for none) and 1 for a revolute joint (0 prismatic).
pub fn device_links(model: &ChainModel, limits: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(DEVICE_LINK * model.bodies.len());
    for (j, b) in model.bodies.iter().enumerate() {
        let l = Link::of(b);
        // Ro s as `Chain::placement` forms it: row by row, left to right.
        let d: [f64; 3] = std::array::from_fn(|i| {
            l.ro[i][0] * l.s[0] + l.ro[i][1] * l.s[1] + l.ro[i][2] * l.s[2]
        });
        out.extend(l.s);
        l.ro.iter().for_each(|r| out.extend(r));
        out.extend(l.po);
        out.extend(d);
        l.ia.iter().for_each(|r| out.extend(r));
        l.ib.iter().for_each(|r| out.extend(r));
        out.extend([
            l.mass,
            l.armature,
            l.damping,
            l.friction,
            limits.get(j).copied().unwrap_or(f64::INFINITY),
            f64::from(u8::from(l.revolute)),
        ]);
    }
    out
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
        };
        Ok(Chain {
            links: std::array::from_fn(|i| model.bodies.get(i).map_or(pad, Link::of)),
            n,
            gravity: model.gravity,
        })
    }

    /// E (parent coordinates into body i's) and r (body i's origin in the parent frame) at q_i.
    #[inline(always)]
    fn placement<T: Real>(&self, i: usize, q: T) -> (M3<T>, V3<T>) {
        let l = &self.links[i];
        let ro: M3<T> = [splat3(&l.ro[0]), splat3(&l.ro[1]), splat3(&l.ro[2])];
        let po = splat3::<T>(&l.po);
        let s = splat3::<T>(&l.s);
        if l.revolute {
            // R = Ro Rs(q) with Rs(q) = 1 + sin q [s]× + (1 − cos q)[s]×² (Rodrigues), E = Rᵀ.
            let (sn, cs) = q.sin_cos();
            let k = T::splat(1.0) - cs;
            let mut rs = [[T::default(); 3]; 3];
            for i in 0..3 {
                for j in 0..3 {
                    let id = if i == j { T::splat(1.0) } else { T::splat(0.0) };
                    rs[i][j] = id * cs + k * s[i] * s[j];
                }
            }
            // + sin q [s]×.
            rs[0][1] = rs[0][1] - sn * s[2];
            rs[0][2] = rs[0][2] + sn * s[1];
            rs[1][0] = rs[1][0] + sn * s[2];
            rs[1][2] = rs[1][2] - sn * s[0];
            rs[2][0] = rs[2][0] - sn * s[1];
            rs[2][1] = rs[2][1] + sn * s[0];
            let r = mm(&ro, &rs);
            let mut e = r;
            for i in 0..3 {
                for j in 0..3 {
                    e[i][j] = r[j][i];
                }
            }
            (e, po)
        } else {
            let mut e = ro;
            for i in 0..3 {
                for j in 0..3 {
                    e[i][j] = ro[j][i];
                }
            }
            // The body's origin moves along the axis, seen from the parent: Ro s q.
            let d = mv(&ro, &s);
            (e, add(&po, &scale(&d, q)))
        }
    }

    #[inline(always)]
    fn inertia<T: Real>(&self, i: usize) -> Inertia6<T> {
        let l = &self.links[i];
        let m = T::splat(l.mass);
        let z = T::splat(0.0);
        Inertia6 {
            a: [splat3(&l.ia[0]), splat3(&l.ia[1]), splat3(&l.ia[2])],
            b: [splat3(&l.ib[0]), splat3(&l.ib[1]), splat3(&l.ib[2])],
            c: [[m, z, z], [z, m, z], [z, z, m]],
        }
    }

    /// τ_j − τ_d,j − b_j q̇_j − f_j sgn(q̇_j): the generalized force the articulated-body
    /// algorithm sees (damping and friction are part of the plant).
    #[inline(always)]
    fn net_force<T: Real>(&self, qdot: &[T; N], tau: &[T; N], tau_d: &[T; N]) -> [T; N] {
        let mut u = [T::default(); N];
        for j in 0..self.n {
            let l = &self.links[j];
            u[j] = tau[j] - tau_d[j];
            if l.damping != 0.0 {
                u[j] = u[j] - T::splat(l.damping) * qdot[j];
            }
            if l.friction != 0.0 {
                u[j] = u[j] - T::splat(l.friction) * qdot[j].sgn();
            }
        }
        u
    }

    /// The recursive Newton–Euler algorithm: the generalized forces that give the
    /// accelerations q̈ at (q, q̇), with gravity (`with_gravity`) or without; no armature,
    /// damping or friction. τ = M(q) q̈ + h(q, q̇).
    pub fn inverse_dynamics<T: Real>(
        &self,
        q: &[T; N],
        qdot: &[T; N],
        qddot: &[T; N],
        with_gravity: bool,
    ) -> [T; N] {
        let z = T::splat(0.0);
        let g = if with_gravity {
            T::splat(self.gravity)
        } else {
            z
        };
        let mut place = [([[z; 3]; 3], [z; 3]); N];
        let mut f = [([z; 3], [z; 3]); N];
        // The base's acceleration: −gravity, so that every body feels its weight.
        let mut w = [z; 3];
        let mut v = [z; 3];
        let mut dw = [z; 3];
        let mut dv = [z, z, g];
        for i in 0..self.n {
            let (e, r) = self.placement(i, q[i]);
            let s = splat3::<T>(&self.links[i].s);
            let mut wi = mv(&e, &w);
            let mut vi = mv(&e, &sub(&v, &cross(&r, &w)));
            let mut dwi = mv(&e, &dw);
            let mut dvi = mv(&e, &sub(&dv, &cross(&r, &dw)));
            let sq = scale(&s, qdot[i]);
            if self.links[i].revolute {
                wi = add(&wi, &sq);
                // v_i × (S q̇) + S q̈ with S = (s, 0).
                dwi = add(&add(&dwi, &cross(&wi, &sq)), &scale(&s, qddot[i]));
                dvi = add(&dvi, &cross(&vi, &sq));
            } else {
                vi = add(&vi, &sq);
                dvi = add(&add(&dvi, &cross(&wi, &sq)), &scale(&s, qddot[i]));
            }
            let inertia = self.inertia::<T>(i);
            let (fa, fl) = inertia.times(&dwi, &dvi);
            let (ha, hl) = inertia.times(&wi, &vi);
            // f = I a + v ×* I v, with (ω, v) ×* (n, f) = (ω × n + v × f, ω × f).
            f[i] = (
                add(&fa, &add(&cross(&wi, &ha), &cross(&vi, &hl))),
                add(&fl, &cross(&wi, &hl)),
            );
            place[i] = (e, r);
            w = wi;
            v = vi;
            dw = dwi;
            dv = dvi;
        }
        let mut tau = [z; N];
        for i in (0..self.n).rev() {
            let s = splat3::<T>(&self.links[i].s);
            let (n, fl) = f[i];
            tau[i] = if self.links[i].revolute {
                dot(&s, &n)
            } else {
                dot(&s, &fl)
            };
            if i > 0 {
                let (e, r) = &place[i];
                let fp = mtv(e, &fl);
                let np = add(&mtv(e, &n), &cross(r, &fp));
                f[i - 1] = (add(&f[i - 1].0, &np), add(&f[i - 1].1, &fp));
            }
        }
        tau
    }

    /// M(q) + diag(a), the matrix that multiplies q̈, column by column from
    /// [`Chain::inverse_dynamics`].
    pub fn mass_matrix(&self, q: &[f64; N]) -> [[f64; N]; N] {
        let zero = [0.0; N];
        let mut m = [[0.0; N]; N];
        for j in 0..self.n {
            let mut e = [0.0; N];
            e[j] = 1.0;
            let col = self.inverse_dynamics(q, &zero, &e, false);
            for i in 0..self.n {
                m[i][j] = col[i];
            }
            m[j][j] += self.links[j].armature;
        }
        m
    }

    /// h(q, q̇) = C(q, q̇) q̇ + g(q) (no damping, friction or armature).
    pub fn bias(&self, q: &[f64; N], qdot: &[f64; N]) -> [f64; N] {
        self.inverse_dynamics(q, qdot, &[0.0; N], true)
    }

    /// The smallest eigenvalue of M(q) + diag(a) and the joint that moves most in its
    /// eigenvector: the stiffest direction a gain on the error's rate acts in.
    pub fn lightest_mode(&self, q: &[f64; N]) -> (usize, f64) {
        let m = self.mass_matrix(q);
        let n = self.n;
        let dm = nalgebra::DMatrix::from_fn(n, n, |i, j| m[i][j]);
        let eig = dm.symmetric_eigen();
        let k = eig.eigenvalues.imin();
        let v = eig.eigenvectors.column(k);
        (v.iamax(), eig.eigenvalues[k])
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
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512dq")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the features were detected above.
                return unsafe { aba_avx512(self, q, qdot, tau, tau_d) };
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the features were detected above.
                return unsafe { aba_avx2(self, q, qdot, tau, tau_d) };
            }
        }
        aba_baseline(self, q, qdot, tau, tau_d)
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
fn aba_avx512<T: Real, const N: usize>(
    c: &Chain<N>,
    q: &[T; N],
    qdot: &[T; N],
    tau: &[T; N],
    tau_d: &[T; N],
) -> [T; N] {
    c.articulated_body(q, qdot, tau, tau_d)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn aba_avx2<T: Real, const N: usize>(
    c: &Chain<N>,
    q: &[T; N],
    qdot: &[T; N],
    tau: &[T; N],
    tau_d: &[T; N],
) -> [T; N] {
    c.articulated_body(q, qdot, tau, tau_d)
}

#[inline(never)]
fn aba_baseline<T: Real, const N: usize>(
    c: &Chain<N>,
    q: &[T; N],
    qdot: &[T; N],
    tau: &[T; N],
    tau_d: &[T; N],
) -> [T; N] {
    c.articulated_body(q, qdot, tau, tau_d)
}

impl<const N: usize> Chain<N> {
    /// q̈ by the articulated-body algorithm (Featherstone, RBDA Table 7.1) in body
    /// coordinates, with the armature on each joint's articulated inertia and damping and
    /// friction in the joint force.
    #[inline(always)]
    pub fn articulated_body<T: Real>(
        &self,
        q: &[T; N],
        qdot: &[T; N],
        tau: &[T; N],
        tau_d: &[T; N],
    ) -> [T; N] {
        let z = T::splat(0.0);
        let u_net = self.net_force(qdot, tau, tau_d);
        let zm = [[z; 3]; 3];
        let mut place = [(zm, [z; 3]); N];
        // c_i (the velocity-product acceleration), I^A_i, p^A_i.
        let mut cacc = [([z; 3], [z; 3]); N];
        let mut ia = [Inertia6 {
            a: zm,
            b: zm,
            c: zm,
        }; N];
        let mut pa = [([z; 3], [z; 3]); N];
        let mut w = [z; 3];
        let mut v = [z; 3];
        for i in 0..self.n {
            let (e, r) = self.placement(i, q[i]);
            let s = splat3::<T>(&self.links[i].s);
            let mut wi = mv(&e, &w);
            let mut vi = mv(&e, &sub(&v, &cross(&r, &w)));
            let sq = scale(&s, qdot[i]);
            if self.links[i].revolute {
                wi = add(&wi, &sq);
                cacc[i] = (cross(&wi, &sq), cross(&vi, &sq));
            } else {
                vi = add(&vi, &sq);
                cacc[i] = ([z; 3], cross(&wi, &sq));
            }
            let inertia = self.inertia::<T>(i);
            let (ha, hl) = inertia.times(&wi, &vi);
            pa[i] = (add(&cross(&wi, &ha), &cross(&vi, &hl)), cross(&wi, &hl));
            ia[i] = inertia;
            place[i] = (e, r);
            w = wi;
            v = vi;
        }
        // U_i = I^A_i S_i, D_i = S_iᵀ U_i + a_i, u_i = τ_i − S_iᵀ p^A_i.
        let mut uvec = [([z; 3], [z; 3]); N];
        let mut dinv = [z; N];
        let mut u = [z; N];
        for i in (0..self.n).rev() {
            let l = &self.links[i];
            let s = splat3::<T>(&l.s);
            let art = ia[i];
            let (ut, ub, d, ui) = if l.revolute {
                let ut = mv(&art.a, &s);
                let ub = mtv(&art.b, &s);
                let d = dot(&s, &ut) + T::splat(l.armature);
                (ut, ub, d, u_net[i] - dot(&s, &pa[i].0))
            } else {
                let ut = mv(&art.b, &s);
                let ub = mv(&art.c, &s);
                let d = dot(&s, &ub) + T::splat(l.armature);
                (ut, ub, d, u_net[i] - dot(&s, &pa[i].1))
            };
            let di = T::splat(1.0) / d;
            uvec[i] = (ut, ub);
            dinv[i] = di;
            u[i] = ui;
            if i > 0 {
                // I^a = I^A − U Uᵀ / D, p^a = p^A + I^a c + U u / D, carried to the parent.
                let mut a = art;
                for r in 0..3 {
                    let utr = ut[r] * di;
                    let ubr = ub[r] * di;
                    for c in 0..3 {
                        a.a[r][c] = a.a[r][c] - utr * ut[c];
                        a.b[r][c] = a.b[r][c] - utr * ub[c];
                        a.c[r][c] = a.c[r][c] - ubr * ub[c];
                    }
                }
                let (ca, cl) = a.times(&cacc[i].0, &cacc[i].1);
                let k = ui * di;
                let pn = add(&add(&pa[i].0, &ca), &scale(&ut, k));
                let pf = add(&add(&pa[i].1, &cl), &scale(&ub, k));
                let (e, r) = &place[i];
                let parent = a.seen_from_parent(e, r);
                let fp = mtv(e, &pf);
                let np = add(&mtv(e, &pn), &cross(r, &fp));
                let p = &mut ia[i - 1];
                for rr in 0..3 {
                    for cc in 0..3 {
                        p.a[rr][cc] = p.a[rr][cc] + parent.a[rr][cc];
                        p.b[rr][cc] = p.b[rr][cc] + parent.b[rr][cc];
                        p.c[rr][cc] = p.c[rr][cc] + parent.c[rr][cc];
                    }
                }
                pa[i - 1] = (add(&pa[i - 1].0, &np), add(&pa[i - 1].1, &fp));
            }
        }
        // a'_i = X_i a_{i−1} + c_i, q̈_i = (u_i − U_iᵀ a'_i) / D_i, a_i = a'_i + S_i q̈_i; the
        // base accelerates at −gravity.
        let mut dw = [z; 3];
        let mut dv = [z, z, T::splat(self.gravity)];
        let mut qddot = [z; N];
        for i in 0..self.n {
            let (e, r) = &place[i];
            let dwi = add(&mv(e, &dw), &cacc[i].0);
            let dvi = add(&mv(e, &sub(&dv, &cross(r, &dw))), &cacc[i].1);
            let (ut, ub) = &uvec[i];
            let qdd = (u[i] - dot(ut, &dwi) - dot(ub, &dvi)) * dinv[i];
            let s = splat3::<T>(&self.links[i].s);
            let sq = scale(&s, qdd);
            if self.links[i].revolute {
                dw = add(&dwi, &sq);
                dv = dvi;
            } else {
                dw = dwi;
                dv = add(&dvi, &sq);
            }
            qddot[i] = qdd;
        }
        qddot
    }
}
