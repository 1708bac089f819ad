//! The bodies' constants as the algorithms and the shader read them: [`Link`], one per body,
//! in the joint frame and in the joint's axis frame ([`axis_frame`]), and the GPU's link
//! table ([`device_links`], [`DEVICE_LINK`] reals a body).

use nalgebra::{Matrix3, Vector3};

use super::{Body, ChainModel, JointKind};

/// One body of a [`Chain`](super::Chain), its constants as the kernel reads them.
#[derive(Clone, Copy, Debug)]
pub(super) struct Link {
    pub(super) revolute: bool,
    /// The unit axis s.
    pub(super) s: [f64; 3],
    /// The joint frame's orientation in the parent frame at q = 0 (rows).
    pub(super) ro: [[f64; 3]; 3],
    /// Its origin in the parent frame.
    pub(super) po: [f64; 3],
    /// The spatial inertia about the body origin: A = I_c + m(|c|²1 − c cᵀ), B = m [c]×, C = m 1.
    pub(super) ia: [[f64; 3]; 3],
    pub(super) ib: [[f64; 3]; 3],
    pub(super) mass: f64,
    pub(super) armature: f64,
    pub(super) damping: f64,
    pub(super) friction: f64,
    /// The same joint and body in the joint's *axis frame*, the joint frame turned so that
    /// its axis is z ([`axis_frame`]), as the articulated-body algorithm reads them: the axis
    /// frame's orientation at q = 0 in the parent's axis frame (rows), its origin there,
    /// the centre of mass and the inertia about it (upper triangle, [`Sym3`]).
    pub(super) zr: [[f64; 3]; 3],
    pub(super) zp: [f64; 3],
    pub(super) zc: [f64; 3],
    pub(super) zic: [f64; 6],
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
/// numbers [`Chain::articulated_body`](super::Chain::articulated_body) computes with, [`DEVICE_LINK`] per body, in the joint's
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
pub(super) fn links(model: &ChainModel) -> Vec<Link> {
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
