//! The recursive Newton–Euler algorithm in body coordinates ([`Chain::inverse_dynamics`]),
//! and what it gives column by column: M(q) + diag(a) ([`Chain::mass_matrix`]), h(q, q̇)
//! ([`Chain::bias`]) and the lightest mode of M ([`Chain::lightest_mode`]).

use super::Chain;
use crate::model::real::Real;
use crate::model::spatial::{add, cross, dot, mm, mtv, mv, scale, splat3, sub, Inertia6, M3, V3};

impl<const N: usize> Chain<N> {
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
