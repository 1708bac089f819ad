#!/usr/bin/env python3
"""The JAX peer of `rise-pso bench`: the paper's closed loop under jit + vmap.

Written from the paper like numpy_rise.py: RK4 on x = [q, q̇, ν], the printed M, C q̇ and G,
a closed-form 3x3 solve (or jnp.linalg.solve with --solve linalg), sgn(0) = 0, MRSE over t_i = i·dt, i = 1..N, and the same divergence rule
(a state component beyond 1e6 in magnitude, or not finite, freezes the run at +inf). One
vmap over particles inside one jit; the time loop is lax.fori_loop.

  python3 benches/peers/jax_rise.py --particles 2000 --steps 10000 --precision f64
  python3 benches/peers/jax_rise.py --particles 20000 --steps 2000 --precision f32

Prints one JSON line like `rise-pso bench --format json`. The same gain sets as rise-pso's
bench are not needed for a throughput figure; these are uniform in [0, 30]^3 (numpy seed 1),
with the bench's default scenario: start on the trajectory, alpha1 = 1.
"""

import argparse
import json
import sys
import time

import numpy as np

M1, M2, M3 = 1.2, 1.5, 3.0
A1, A2, A3 = 0.5, 0.4, 0.3
IO = (43.33e-3, 25.08e-3, 32.67e-3)
G = 9.81
BOUND = 1e6


def build(jnp, lax, steps, dt, alpha1, start, solve, coords="q"):
    d1 = 0.5 * ((0.25 * M1 + M2 + M3) * A1**2 + IO[0])
    d2 = 0.5 * ((0.25 * M2 + M3) * A2**2 + IO[1])
    d3 = 0.5 * ((0.25 * M3) * A3**2 + IO[2])
    d4 = (0.5 * M2 + M3) * A1 * A2
    d5 = 0.5 * M3 * A1 * A3
    d6 = 0.5 * M3 * A2 * A3

    def desired(t):
        qd = jnp.stack([jnp.sin(t), jnp.cos(t), jnp.sin(t + jnp.pi / 3)])
        dqd = jnp.stack([jnp.cos(t), -jnp.sin(t), jnp.cos(t + jnp.pi / 3)])
        return qd, dqd

    def desired_accel(t):
        return jnp.stack([-jnp.sin(t), -jnp.cos(t), -jnp.sin(t + jnp.pi / 3)])

    def disturbance(t):
        return jnp.stack([0.2 * jnp.sin(2 * t), 0.1 * jnp.cos(2 * t), 0.1 * jnp.sin(t)])

    def accel(q, w, tau, taud):
        c1 = jnp.cos(q[0])
        c2, s2 = jnp.cos(q[1]), jnp.sin(q[1])
        c3, s3 = jnp.cos(q[2]), jnp.sin(q[2])
        c23, s23 = jnp.cos(q[1] + q[2]), jnp.sin(q[1] + q[2])
        c12 = jnp.cos(q[0] + q[1])
        c123 = jnp.cos(q[0] + q[1] + q[2])
        m11 = 2 * (d1 + d2 + d3) + 2 * d4 * c2 + 2 * d5 * c23 + 2 * d6 * c3
        m12 = 2 * (d2 + d3) + d4 * c2 + d5 * c23 + 2 * d6 * c3
        m13 = 2 * d3 + d5 * c23 + d6 * c3
        m22 = 2 * (d2 + d3) + 2 * d6 * c3
        m23 = 2 * d3 + d6 * c3
        m33 = 2 * d3 * jnp.ones_like(c3)
        w1, w2, w3 = w[0], w[1], w[2]
        C11 = -w2 * d4 * s2 - d5 * s23 * (w2 + w3) - d6 * s3 * w3
        C12 = -d4 * s2 * (w1 + w2) - d5 * s23 * (w1 + w2 + w3) - d6 * s3 * w3
        C13 = -(d5 * s23 + d6 * s3) * (w1 + w2 + w3)
        C21 = (d4 * s2 + d5 * s23) * w1 - d6 * s3 * w3
        C22 = -d6 * s3 * w3
        C23 = -d6 * s3 * (w1 + w2 + w3)
        C31 = d5 * s23 * w1 + d6 * s3 * (w1 + w2)
        C32 = d6 * s3 * (w1 + w2)
        cdq = jnp.stack([C11 * w1 + C12 * w2 + C13 * w3, C21 * w1 + C22 * w2 + C23 * w3, C31 * w1 + C32 * w2])
        g1 = 0.5 * A1 * c1 * M1 * G + (A1 * c1 + 0.5 * A2 * c12) * M2 * G + (A1 * c1 + A2 * c12 + 0.5 * A3 * c123) * M3 * G
        g2 = 0.5 * A2 * c12 * M2 * G + (A2 * c12 + 0.5 * A3 * c123) * M3 * G
        g3 = 0.5 * A3 * c123 * M3 * G
        b = tau - cdq - jnp.stack([g1, g2, g3]) - taud
        if solve == "linalg":
            Mm = jnp.stack([jnp.stack([m11, m12, m13]), jnp.stack([m12, m22, m23]), jnp.stack([m13, m23, m33])])
            return jnp.linalg.solve(Mm, b)
        # Closed form: adjugate of the symmetric 3x3 M over its determinant.
        a11 = m22 * m33 - m23 * m23
        a12 = m13 * m23 - m12 * m33
        a13 = m12 * m23 - m13 * m22
        a22 = m11 * m33 - m13 * m13
        a23 = m12 * m13 - m11 * m23
        a33 = m11 * m22 - m12 * m12
        det = m11 * a11 + m12 * a12 + m13 * a13
        return jnp.stack([a11 * b[0] + a12 * b[1] + a13 * b[2], a12 * b[0] + a22 * b[1] + a23 * b[2], a13 * b[0] + a23 * b[1] + a33 * b[2]]) / det

    def one(gains):
        ks1, beta1, alpha2 = gains[0] + 1, gains[1], gains[2]
        qd0, dqd0 = desired(jnp.asarray(0.0, gains.dtype))
        if start == "zero":
            q0, w0 = jnp.zeros(3, gains.dtype), jnp.zeros(3, gains.dtype)
        else:
            q0, w0 = qd0, dqd0
        e2_0 = (dqd0 - w0) + alpha1 * (qd0 - q0)

        def f(t, x):
            q, w, nu = x[0:3], x[3:6], x[6:9]
            qd, dqd = desired(t)
            e1 = qd - q
            e2 = (dqd - w) + alpha1 * e1
            tau = ks1 * (e2 - e2_0) + nu
            return jnp.concatenate([w, accel(q, w, tau, disturbance(t)), ks1 * alpha2 * e2 + beta1 * jnp.sign(e2)])

        def f_error(t, x):
            # x = [e1, ė1, ν] with q = q_d − e1, q̇ = q̇_d − ė1: the same ODE in error coordinates.
            e1, de1, nu = x[0:3], x[3:6], x[6:9]
            qd, dqd = desired(t)
            e2 = de1 + alpha1 * e1
            tau = ks1 * (e2 - e2_0) + nu
            qddot = accel(qd - e1, dqd - de1, tau, disturbance(t))
            return jnp.concatenate([de1, desired_accel(t) - qddot, ks1 * alpha2 * e2 + beta1 * jnp.sign(e2)])

        def physical(t, x):
            # [q, q̇, ν] and e1 of a state in either coordinates.
            if coords == "q":
                return x, desired(t)[0] - x[0:3]
            qd, dqd = desired(t)
            return jnp.concatenate([qd - x[0:3], dqd - x[3:6], x[6:9]]), x[0:3]

        rhs = f if coords == "q" else f_error

        def body(i, carry):
            x, total, alive = carry
            t = i * dt
            k1 = rhs(t, x)
            k2 = rhs(t + dt / 2, x + dt / 2 * k1)
            k3 = rhs(t + dt / 2, x + dt / 2 * k2)
            k4 = rhs(t + dt, x + dt * k3)
            xn = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            xp, e1 = physical((i + 1) * dt, xn)
            ok = alive & jnp.all(jnp.abs(xp) <= BOUND)
            xn = jnp.where(ok, xn, x)
            total = total + jnp.where(ok, jnp.sqrt(jnp.sum(e1**2)), 0.0)
            return xn, total, ok

        if coords == "q":
            x0 = jnp.concatenate([q0, w0, jnp.zeros(3, gains.dtype)])
        else:
            x0 = jnp.concatenate([qd0 - q0, dqd0 - w0, jnp.zeros(3, gains.dtype)])
        _, total, alive = lax.fori_loop(0, steps, body, (x0, jnp.asarray(0.0, gains.dtype), jnp.asarray(True)))
        return jnp.where(alive, total / steps, jnp.inf)

    return one


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--particles", type=int, default=2000)
    ap.add_argument("--steps", type=int, default=10000)
    ap.add_argument("--precision", choices=["f32", "f64"], default="f64")
    ap.add_argument("--alpha1", type=float, default=1.0)
    ap.add_argument("--start", choices=["zero", "trajectory"], default="trajectory")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--solve", choices=["closed", "linalg"], default="closed", help="3x3 solve: closed form (default) or jnp.linalg.solve")
    ap.add_argument("--coords", choices=["q", "error"], default="q", help="integrate x = [q, q̇, ν] (default) or [e1, ė1, ν] with q = q_d − e1")
    ap.add_argument("--gains-file", help="CSV ks,beta1,alpha2: print their MRSE (CSV, inf = diverged) instead of timing")
    args = ap.parse_args()

    import jax

    if args.precision == "f64":
        jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    from jax import lax

    dtype = jnp.float64 if args.precision == "f64" else jnp.float32
    one = build(jnp, lax, args.steps, 1e-3, args.alpha1, args.start, args.solve, args.coords)
    run = jax.jit(jax.vmap(one))
    if args.gains_file:
        g = np.loadtxt(args.gains_file, delimiter=",", skiprows=1, ndmin=2)[:, :3]
        out = np.asarray(run(jnp.asarray(g, dtype)).block_until_ready(), dtype=np.float64)
        print("ks,beta1,alpha2,mrse")
        for row, m in zip(g, out):
            print(",".join(repr(float(x)) for x in (*row, m)))
        return
    gains = jnp.asarray(np.random.default_rng(1).uniform(0, 30, size=(args.particles, 3)), dtype)
    run(gains).block_until_ready()  # compile and warm up
    best = float("inf")
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        out = run(gains).block_until_ready()
        best = min(best, time.perf_counter() - t0)
    print(
        json.dumps(
            {
                "backend": f"jax ({args.solve} solve" + (", error coordinates)" if args.coords == "error" else ")"),
                "adapter": str(jax.devices()[0]),
                "precision": args.precision,
                "particles": args.particles,
                "steps": args.steps,
                "seconds": best,
                "particle_steps_per_second": args.particles * args.steps / best,
                "diverged": int(np.sum(~np.isfinite(np.asarray(out)))),
            }
        )
    )
    print(f"jax {args.precision}: median MRSE {float(np.median(np.asarray(out))):.6g}", file=sys.stderr)


if __name__ == "__main__":
    main()
