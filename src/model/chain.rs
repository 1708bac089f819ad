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

use arrayvec::ArrayVec;
use nalgebra::{Matrix3, Vector3};

use crate::error::{Error, Result};
use crate::model::dynamics::Dynamics;
use crate::model::inertia;
use crate::model::real::Real;
use crate::model::spatial::{
    add, cross, dot, mm, mtv, mv, scale, splat3, sub, sym_rotated, Inertia6, Sym3, SymInertia, M3,
    V3,
};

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
    /// The same joint and body in the joint's *axis frame*, the joint frame turned so that
    /// its axis is z ([`axis_frame`]), as the articulated-body algorithm reads them: the axis
    /// frame's orientation at q = 0 in the parent's axis frame (rows), its origin there,
    /// the centre of mass and the inertia about it (upper triangle, [`Sym3`]).
    zr: [[f64; 3]; 3],
    zp: [f64; 3],
    zc: [f64; 3],
    zic: [f64; 6],
}

/// Q, a rotation that takes z to the unit axis `s` (Q e_z = s): the joint's axis frame is its
/// joint frame turned by Q. For an axis along ±x, ±y or ±z, Q is a signed permutation, so
/// that the numbers of a URDF with such axes go through it without rounding.
fn axis_frame(s: &Vector3<f64>) -> Matrix3<f64> {
    let e = |i: usize| Vector3::from_fn(|k, _| f64::from(u8::from(k == i)));
    for i in 0..3 {
        for sign in [1.0, -1.0] {
            if *s == sign * e(i) {
                // Columns (x', y', s) with x' × y' = s.
                let (x, y) = if sign > 0.0 {
                    (e((i + 1) % 3), e((i + 2) % 3))
                } else {
                    (e((i + 2) % 3), e((i + 1) % 3))
                };
                return Matrix3::from_columns(&[x, y, *s]);
            }
        }
    }
    // The coordinate axis least along s, made orthogonal to it.
    let k = s.iamin();
    let x = (e(k) - s * s[k]).normalize();
    Matrix3::from_columns(&[x, s.cross(&x), *s])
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
    /// Body `b` whose parent's axis frame is the parent's joint frame turned by `parent`
    /// ([`axis_frame`]; the identity for the base).
    fn of(b: &Body, parent: &Matrix3<f64>) -> Link {
        let c = b.com;
        let a = b.inertia + b.mass * (Matrix3::identity() * c.norm_squared() - c * c.transpose());
        let q = axis_frame(&b.axis);
        let ic = q.transpose() * b.inertia * q;
        let zc = q.transpose() * c;
        let zp = parent.transpose() * b.translation;
        Link {
            zr: rows(&(parent.transpose() * b.rotation * q)),
            zp: [zp.x, zp.y, zp.z],
            zc: [zc.x, zc.y, zc.z],
            zic: [
                ic[(0, 0)],
                ic[(1, 1)],
                ic[(2, 2)],
                ic[(0, 1)],
                ic[(0, 2)],
                ic[(1, 2)],
            ],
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
pub const DEVICE_LINK: usize = 27;

/// The bodies' constants as the shader's `Link` reads them (shaders/chain.wgsl), the same
/// numbers [`Chain::articulated_body`] computes with, [`DEVICE_LINK`] per body, in the joint's
/// axis frame: its orientation in the parent's (rows), its origin there, the centre of mass,
/// the inertia about it (s00, s11, s22, s01, s02, s12), then mass, armature, damping,
/// friction, `limits[j]` (the torque limit, ∞ for none) and 1 for a revolute joint (0
/// prismatic).
pub fn device_links(model: &ChainModel, limits: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(DEVICE_LINK * model.bodies.len());
    for (j, l) in links(model).into_iter().enumerate() {
        l.zr.iter().for_each(|r| out.extend(r));
        out.extend(l.zp);
        out.extend(l.zc);
        out.extend(l.zic);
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

/// The bodies' constants, base to tip.
fn links(model: &ChainModel) -> Vec<Link> {
    let mut parent = Matrix3::identity();
    model
        .bodies
        .iter()
        .map(|b| {
            let l = Link::of(b, &parent);
            parent = axis_frame(&b.axis);
            l
        })
        .collect()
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

/// Row `m` of M times Rz(q), given sin q and cos q.
#[inline(always)]
fn turned<T: Real>(m: &V3<T>, sn: T, cs: T) -> V3<T> {
    [m[0] * cs + m[1] * sn, m[1] * cs - m[0] * sn, m[2]]
}

/// What the articulated-body algorithm's first pass leaves for the others, per body, in world
/// coordinates about the world's origin: the joint's motion subspace S = (s_a; s_l), the
/// velocity-product acceleration c = v × S q̇, the bias force p = v ×* I v, and the rigid
/// body's inertia by its parts (m c and A; B = m [c]×, C = m 1).
#[derive(Clone, Copy, Default)]
struct Pass1<T> {
    sa: V3<T>,
    sl: V3<T>,
    ca: V3<T>,
    cl: V3<T>,
    pa: V3<T>,
    pl: V3<T>,
    mc: V3<T>,
    a: Sym3<T>,
}

/// What the second pass leaves for the third: U = I^A S, 1/D and u.
#[derive(Clone, Copy, Default)]
struct Pass2<T> {
    ut: V3<T>,
    ub: V3<T>,
    dinv: T,
    u: T,
}

impl<const N: usize> Chain<N> {
    /// q̈ by the articulated-body algorithm (Featherstone, RBDA Table 7.1), in world
    /// coordinates about the world's origin, as Pinocchio computes it: an articulated inertia
    /// is added to its parent's as it is, with no change of frame, and each joint turns about
    /// its axis frame's z, so that its rotation is one sine and cosine. The armature is on
    /// each joint's articulated inertia, damping and friction in the joint force.
    #[inline(always)]
    pub fn articulated_body<T: Real>(
        &self,
        q: &[T; N],
        qdot: &[T; N],
        tau: &[T; N],
        tau_d: &[T; N],
    ) -> [T; N] {
        let z = T::splat(0.0);
        let one = T::splat(1.0);
        let u_net = self.net_force(qdot, tau, tau_d);
        // Written body by body and read back (ArrayVec: no N-long zeroing per call).
        let mut p1 = ArrayVec::<Pass1<T>, N>::new();
        // The parent's axis frame (rotation into world coordinates, origin) and velocity.
        let mut or = [[one, z, z], [z, one, z], [z, z, one]];
        let mut op = [z; 3];
        let mut w = [z; 3];
        let mut vo = [z; 3];
        for i in 0..self.n {
            let l = &self.links[i];
            let zr: M3<T> = [splat3(&l.zr[0]), splat3(&l.zr[1]), splat3(&l.zr[2])];
            let m = mm(&or, &zr);
            let mut o = add(&op, &mv(&or, &splat3(&l.zp)));
            let (r, sa, sl);
            if l.revolute {
                // R = M Rz(q).
                let (sn, cs) = q[i].sin_cos();
                r = [
                    turned(&m[0], sn, cs),
                    turned(&m[1], sn, cs),
                    turned(&m[2], sn, cs),
                ];
                sa = [m[0][2], m[1][2], m[2][2]];
                sl = cross(&o, &sa);
            } else {
                r = m;
                sa = [z; 3];
                sl = [m[0][2], m[1][2], m[2][2]];
                o = add(&o, &scale(&sl, q[i]));
            }
            // v = v_parent + S q̇, c = v × S q̇ with (ω, v) × (ω', v') = (ω × ω', ω × v' + v × ω').
            let (ja, jl) = (scale(&sa, qdot[i]), scale(&sl, qdot[i]));
            w = add(&w, &ja);
            vo = add(&vo, &jl);
            let ca = cross(&w, &ja);
            let cl = add(&cross(&w, &jl), &cross(&vo, &ja));
            let com = add(&o, &mv(&r, &splat3(&l.zc)));
            let zic = &l.zic;
            let zic: Sym3<T> = [
                T::splat(zic[0]),
                T::splat(zic[1]),
                T::splat(zic[2]),
                T::splat(zic[3]),
                T::splat(zic[4]),
                T::splat(zic[5]),
            ];
            let ic = sym_rotated(&r, &zic);
            let y = SymInertia::rigid(T::splat(l.mass), &com, &ic);
            let (ha, hl) = y.times(&w, &vo);
            // p = v ×* h with (ω, v) ×* (n, f) = (ω × n + v × f, ω × f).
            p1.push(Pass1 {
                sa,
                sl,
                ca,
                cl,
                pa: add(&cross(&w, &ha), &cross(&vo, &hl)),
                pl: cross(&w, &hl),
                mc: [y.b[2][1], y.b[0][2], y.b[1][0]],
                a: y.a,
            });
            or = r;
            op = o;
        }
        // I^A = I + the child's I^a, p^A = p + the child's p^a; U = I^A S, D = Sᵀ U + a,
        // u = τ − Sᵀ p^A; I^a = I^A − U Uᵀ / D, p^a = p^A + I^a c + U u / D.
        // Written tip to base: p2[n − 1 − i] is body i's.
        let mut p2 = ArrayVec::<Pass2<T>, N>::new();
        let mut ia = SymInertia::<T>::default();
        for i in (0..self.n).rev() {
            let l = &self.links[i];
            let b = &p1[i];
            let m = T::splat(l.mass);
            let mc = b.mc;
            let rigid = SymInertia {
                a: b.a,
                b: [[z, -mc[2], mc[1]], [mc[2], z, -mc[0]], [-mc[1], mc[0], z]],
                c: [m, m, m, z, z, z],
            };
            // ia becomes I^A in place, then I^a.
            ia.add_to(&rigid);
            // p^A: the child's p^a is in p1[i] already.
            let (ta, tl) = (b.pa, b.pl);
            let (ut, ub) = ia.times(&b.sa, &b.sl);
            let (d, ui) = if l.revolute {
                (
                    dot(&b.sa, &ut) + dot(&b.sl, &ub),
                    u_net[i] - dot(&b.sa, &ta) - dot(&b.sl, &tl),
                )
            } else {
                (dot(&b.sl, &ub), u_net[i] - dot(&b.sl, &tl))
            };
            let dinv = one / (d + T::splat(l.armature));
            p2.push(Pass2 {
                ut,
                ub,
                dinv,
                u: ui,
            });
            if i > 0 {
                ia.less_outer(&ut, &ub, dinv);
                let (xa, xl) = ia.times(&b.ca, &b.cl);
                let k = ui * dinv;
                let pa = add(&add(&ta, &xa), &scale(&ut, k));
                let pl = add(&add(&tl, &xl), &scale(&ub, k));
                let parent = &mut p1[i - 1];
                parent.pa = add(&parent.pa, &pa);
                parent.pl = add(&parent.pl, &pl);
            }
        }
        // a = a_parent + c, q̈ = (u − Uᵀ a) / D, a += S q̈; the base accelerates at −gravity.
        let mut aa = [z; 3];
        let mut al = [z, z, T::splat(self.gravity)];
        let mut qddot = [z; N];
        for i in 0..self.n {
            let (b, c) = (&p1[i], &p2[self.n - 1 - i]);
            aa = add(&aa, &b.ca);
            al = add(&al, &b.cl);
            let qdd = (c.u - dot(&c.ut, &aa) - dot(&c.ub, &al)) * c.dinv;
            aa = add(&aa, &scale(&b.sa, qdd));
            al = add(&al, &scale(&b.sl, qdd));
            qddot[i] = qdd;
        }
        qddot
    }
}
