//! The articulated-body algorithm in world coordinates ([`Chain::articulated_body`]), which
//! the chain's `Dynamics` impl (in the parent module) runs.

use arrayvec::ArrayVec;

use super::Chain;
use crate::model::real::Real;
use crate::model::spatial::{
    add, cross, dot, mm, mv, scale, splat3, sym_rotated, Sym3, SymInertia, M3, V3,
};

impl<const N: usize> Chain<N> {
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
    /// each joint's articulated inertia, damping and friction in the joint force. `extra`
    /// (an implicit step's h·(b + kv)) is added to the armature; None adds nothing, not even
    /// a zero.
    #[inline(always)]
    pub fn articulated_body<T: Real>(
        &self,
        q: &[T; N],
        qdot: &[T; N],
        tau: &[T; N],
        tau_d: &[T; N],
        extra: Option<&[T; N]>,
    ) -> [T; N] {
        let u_net = self.net_force(qdot, tau, tau_d);
        // Written body by body and read back (ArrayVec: no N-long zeroing per call).
        let mut p1 = ArrayVec::<Pass1<T>, N>::new();
        self.velocities(q, qdot, &mut p1);
        // Written tip to base: p2[n − 1 − i] is body i's.
        let mut p2 = ArrayVec::<Pass2<T>, N>::new();
        self.articulated_inertias(&u_net, extra, &mut p1, &mut p2);
        self.accelerations(&p1, &p2)
    }

    /// The first pass, base to tip: each body's frame, motion subspace, velocity-product
    /// acceleration, bias force and rigid inertia, into `p1`.
    #[inline(always)]
    fn velocities<T: Real>(&self, q: &[T; N], qdot: &[T; N], p1: &mut ArrayVec<Pass1<T>, N>) {
        let z = T::splat(0.0);
        let one = T::splat(1.0);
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
    }

    /// The second pass, tip to base: I^A = I + the child's I^a, p^A = p + the child's p^a;
    /// U = I^A S, D = Sᵀ U + a, u = τ − Sᵀ p^A; I^a = I^A − U Uᵀ / D, p^a = p^A + I^a c +
    /// U u / D, added to the parent's p in `p1`. U, 1/D and u into `p2`, tip first.
    #[inline(always)]
    fn articulated_inertias<T: Real>(
        &self,
        u_net: &[T; N],
        extra: Option<&[T; N]>,
        p1: &mut ArrayVec<Pass1<T>, N>,
        p2: &mut ArrayVec<Pass2<T>, N>,
    ) {
        let z = T::splat(0.0);
        let one = T::splat(1.0);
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
            let armature = match extra {
                None => T::splat(l.armature),
                Some(e) => T::splat(l.armature) + e[i],
            };
            let dinv = one / (d + armature);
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
    }

    /// The third pass, base to tip: a = a_parent + c, q̈ = (u − Uᵀ a) / D, a += S q̈; the
    /// base accelerates at −gravity.
    #[inline(always)]
    fn accelerations<T: Real>(&self, p1: &[Pass1<T>], p2: &[Pass2<T>]) -> [T; N] {
        let z = T::splat(0.0);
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
