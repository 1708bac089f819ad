#!/usr/bin/env python3
"""An independent NumPy implementation of the paper's closed loop, vectorized over particles.

Written from the paper (Section II-V), not from the Rust code: M(q) is built as a matrix and
solved with numpy.linalg.solve, the trigonometry is evaluated directly (no angle-sum
identities), and the reference trajectory is written out in closed form.

Two uses:
  reference  python3 benches/peers/numpy_rise.py reference --sets 48 --seed 11 --out tests/data/mrse_numpy.json
             MRSE of random gain sets (diverging ones included) for start in {zero, trajectory}
             x alpha1 in {1, 5}; the Rust tests check the CPU backend against this file.
  bench      python3 benches/peers/numpy_rise.py bench --particles 2000 --steps 2000
             particle-steps per second of this loop (the NumPy peer of `rise-pso bench`).
"""

import argparse
import json
import sys
import time

import numpy as np

M = np.array([1.2, 1.5, 3.0])
A = np.array([0.5, 0.4, 0.3])
IO = np.array([43.33e-3, 25.08e-3, 32.67e-3])
G = 9.81
BOUND = 1e6  # divergence bound on every state component

m1, m2, m3 = M
a1, a2, a3 = A
d1 = 0.5 * ((0.25 * m1 + m2 + m3) * a1**2 + IO[0])
d2 = 0.5 * ((0.25 * m2 + m3) * a2**2 + IO[1])
d3 = 0.5 * ((0.25 * m3) * a3**2 + IO[2])
d4 = (0.5 * m2 + m3) * a1 * a2
d5 = 0.5 * m3 * a1 * a3
d6 = 0.5 * m3 * a2 * a3


def desired(t):
    qd = np.array([np.sin(t), np.cos(t), np.sin(t + np.pi / 3)])
    dqd = np.array([np.cos(t), -np.sin(t), np.cos(t + np.pi / 3)])
    return qd, dqd


def disturbance(t):
    return np.array([0.2 * np.sin(2 * t), 0.1 * np.cos(2 * t), 0.1 * np.sin(t)])


def accel(q, dq, tau, taud, dtype):
    """q, dq, tau: (P, 3). Returns qdd from M qdd + C dq + G + taud = tau."""
    q1, q2, q3 = q[:, 0], q[:, 1], q[:, 2]
    w1, w2, w3 = dq[:, 0], dq[:, 1], dq[:, 2]
    c1 = np.cos(q1)
    c2, s2 = np.cos(q2), np.sin(q2)
    c3, s3 = np.cos(q3), np.sin(q3)
    c23, s23 = np.cos(q2 + q3), np.sin(q2 + q3)
    c12 = np.cos(q1 + q2)
    c123 = np.cos(q1 + q2 + q3)
    P = q.shape[0]
    Mm = np.empty((P, 3, 3), dtype=dtype)
    Mm[:, 0, 0] = 2 * (d1 + d2 + d3) + 2 * d4 * c2 + 2 * d5 * c23 + 2 * d6 * c3
    Mm[:, 0, 1] = 2 * (d2 + d3) + d4 * c2 + d5 * c23 + 2 * d6 * c3
    Mm[:, 0, 2] = 2 * d3 + d5 * c23 + d6 * c3
    Mm[:, 1, 0] = Mm[:, 0, 1]
    Mm[:, 1, 1] = 2 * (d2 + d3) + 2 * d6 * c3
    Mm[:, 1, 2] = 2 * d3 + d6 * c3
    Mm[:, 2, 0] = Mm[:, 0, 2]
    Mm[:, 2, 1] = Mm[:, 1, 2]
    Mm[:, 2, 2] = 2 * d3
    C11 = -w2 * d4 * s2 - d5 * s23 * (w2 + w3) - d6 * s3 * w3
    C12 = -d4 * s2 * (w1 + w2) - d5 * s23 * (w1 + w2 + w3) - d6 * s3 * w3
    C13 = -(d5 * s23 + d6 * s3) * (w1 + w2 + w3)
    C21 = (d4 * s2 + d5 * s23) * w1 - d6 * s3 * w3
    C22 = -d6 * s3 * w3
    C23 = -d6 * s3 * (w1 + w2 + w3)
    C31 = d5 * s23 * w1 + d6 * s3 * (w1 + w2)
    C32 = d6 * s3 * (w1 + w2)
    Cdq = np.stack(
        [C11 * w1 + C12 * w2 + C13 * w3, C21 * w1 + C22 * w2 + C23 * w3, C31 * w1 + C32 * w2],
        axis=1,
    )
    g1 = 0.5 * a1 * c1 * m1 * G + (a1 * c1 + 0.5 * a2 * c12) * m2 * G + (a1 * c1 + a2 * c12 + 0.5 * a3 * c123) * m3 * G
    g2 = 0.5 * a2 * c12 * m2 * G + (a2 * c12 + 0.5 * a3 * c123) * m3 * G
    g3 = 0.5 * a3 * c123 * m3 * G
    Gv = np.stack([g1, g2, g3], axis=1)
    rhs = tau - Cdq - Gv - taud[None, :]
    return np.linalg.solve(Mm, rhs[:, :, None])[:, :, 0]


def mrse(gains, start, alpha1, T=10.0, dt=1e-3, dtype=np.float64):
    """gains: (P, 3) array of (ks, beta1, alpha2). Returns (P,) MRSE, inf where diverged."""
    gains = np.asarray(gains, dtype=dtype)
    P = gains.shape[0]
    ks1 = gains[:, 0:1] + 1
    beta1 = gains[:, 1:2]
    alpha2 = gains[:, 2:3]
    N = int(round(T / dt))
    qd0, dqd0 = desired(0.0)
    if start == "zero":
        q = np.zeros((P, 3), dtype)
        dq = np.zeros((P, 3), dtype)
    else:
        q = np.tile(qd0, (P, 1)).astype(dtype)
        dq = np.tile(dqd0, (P, 1)).astype(dtype)
    nu = np.zeros((P, 3), dtype)
    e2_0 = (dqd0 - dq) + alpha1 * (qd0 - q)

    def f(t, q, dq, nu):
        qd, dqd = desired(t)
        e1 = qd[None, :] - q
        e2 = (dqd[None, :] - dq) + alpha1 * e1
        tau = ks1 * (e2 - e2_0) + nu
        qdd = accel(q, dq, tau, disturbance(t), dtype)
        dnu = ks1 * alpha2 * e2 + beta1 * np.sign(e2)
        return dq, qdd, dnu

    alive = np.ones(P, dtype=bool)
    total = np.zeros(P, dtype)
    h = dt
    with np.errstate(all="ignore"):
        for i in range(N):
            t = i * h
            k1 = f(t, q, dq, nu)
            k2 = f(t + h / 2, q + h / 2 * k1[0], dq + h / 2 * k1[1], nu + h / 2 * k1[2])
            k3 = f(t + h / 2, q + h / 2 * k2[0], dq + h / 2 * k2[1], nu + h / 2 * k2[2])
            k4 = f(t + h, q + h * k3[0], dq + h * k3[1], nu + h * k3[2])
            q = q + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            dq = dq + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            nu = nu + h / 6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
            # Diverged: a state component beyond BOUND in magnitude, or not finite (NaN fails <=).
            ok = (np.abs(q) <= BOUND).all(1) & (np.abs(dq) <= BOUND).all(1) & (np.abs(nu) <= BOUND).all(1)
            alive &= ok
            # Freeze diverged runs at a harmless state so they cannot poison the solve.
            q[~alive] = 0
            dq[~alive] = 0
            nu[~alive] = 0
            qd, _ = desired((i + 1) * h)
            total += np.where(alive, np.sqrt(((qd[None, :] - q) ** 2).sum(1)), 0)
            if not alive.any():
                break
    out = total / N
    out[~alive] = np.inf
    return out


def reference(args):
    rng = np.random.default_rng(args.seed)
    n_box = args.sets - args.sets // 4
    box = rng.uniform(0, 30, size=(n_box, 3))
    # Low ks and beta1 with a high alpha2: the corner of the box where runs diverge.
    corner = np.column_stack(
        [
            rng.uniform(0, 1.0, args.sets - n_box),
            rng.uniform(0, 1.0, args.sets - n_box),
            rng.uniform(25, 30, args.sets - n_box),
        ]
    )
    gains = np.vstack([box, corner])
    values = {}
    for start in ["zero", "trajectory"]:
        for alpha1 in [1.0, 5.0]:
            t0 = time.time()
            v = mrse(gains, start, alpha1)
            key = f"{start}/alpha1={alpha1}"
            values[key] = [None if not np.isfinite(x) else float(x) for x in v]
            print(f"{key}: {np.sum(~np.isfinite(v))} diverged, {time.time() - t0:.1f} s", file=sys.stderr)
    doc = {
        "about": "MRSE of random gain sets from benches/peers/numpy_rise.py (independent NumPy f64 "
        "implementation, np.linalg.solve, classic RK4), same scenario as mrse_reference.json. "
        f"Made by: python3 benches/peers/numpy_rise.py reference --sets {args.sets} --seed {args.seed}. "
        "null = diverged (+inf).",
        "T": 10.0,
        "dt": 1e-3,
        "gains": gains.tolist(),
        "values": values,
    }
    with open(args.out + ".tmp", "w") as fh:
        json.dump(doc, fh, indent=1)
    import os

    os.replace(args.out + ".tmp", args.out)


def check(args):
    """Reproduces the shared reference file (a check of this script itself)."""
    ref = json.load(open(args.file))
    gains = np.array(ref["gains"])
    worst = 0.0
    for key, vals in ref["values"].items():
        start, a = key.split("/")
        start = "zero" if start == "zero" else "trajectory"
        v = mrse(gains, start, float(a.split("=")[1]))
        for x, y in zip(v, vals):
            if y is None:
                assert not np.isfinite(x), (key, x)
            else:
                worst = max(worst, abs(x - y) / abs(y))
    print(f"largest relative difference to {args.file}: {worst:.3e}")


def bench(args):
    dtype = np.float32 if args.precision == "f32" else np.float64
    rng = np.random.default_rng(1)
    gains = rng.uniform(0, 30, size=(args.particles, 3))
    T = args.steps * 1e-3
    mrse(gains[: min(16, args.particles)], "trajectory", 1.0, T=0.01, dtype=dtype)  # warm-up
    t0 = time.perf_counter()
    out = mrse(gains, "trajectory", 1.0, T=T, dtype=dtype)
    s = time.perf_counter() - t0
    print(
        json.dumps(
            {
                "backend": "numpy",
                "precision": args.precision,
                "particles": args.particles,
                "steps": args.steps,
                "seconds": s,
                "particle_steps_per_second": args.particles * args.steps / s,
            }
        )
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("reference")
    r.add_argument("--sets", type=int, default=48)
    r.add_argument("--seed", type=int, default=11)
    r.add_argument("--out", default="tests/data/mrse_numpy.json")
    c = sub.add_parser("check")
    c.add_argument("--file", default="tests/data/mrse_reference.json")
    b = sub.add_parser("bench")
    b.add_argument("--particles", type=int, default=2000)
    b.add_argument("--steps", type=int, default=2000)
    b.add_argument("--precision", choices=["f32", "f64"], default="f64")
    args = ap.parse_args()
    {"reference": reference, "check": check, "bench": bench}[args.cmd](args)


if __name__ == "__main__":
    main()
