#!/usr/bin/env python3
"""The f32 shader's agreement with the f64 CPU reference beside that of plain JAX loops of the
same model (benches/peers/jax_rise.py), on the same gain sets: how the tail in docs/accuracy.md
("Other ways of computing the same MRSE") compares with other ways of computing the same MRSE.

    cargo build --release && pip install numpy jax
    python3 benches/peers/f32_tail.py [--sets 300] [--seed 2024] [--reference]

Columns, each against `rise-pso evaluate --backend cpu` (f64, RK4 on x = [q, q̇, ν]):
- rise-pso gpu f32: the shader on the default adapter;
- JAX f32, q: RK4 on x = [q, q̇, ν] in f32;
- JAX f32, error: RK4 on x = [e1, ė1, ν] (q = q_d − e1) in f32, the issue's second variant;
- JAX f64, error: the same error-coordinate loop in f64. It solves the same ODE with the same
  step but is a different discrete map (RK4's stage points differ at O(h²)), so it shows how
  far the MRSE moves under a change of discretization alone, without any rounding;
- CPU f64, dt/2: the reference itself with half the step (and so twice the samples of eq. 10):
  how far the MRSE at dt = 1e-3 is from a finer solution of the same ODE.

Gain sets: 3/4 uniform in the paper's box [0, 30]^3, 1/4 in its diverging corner (ks, beta1 in
[0, 1), alpha2 in [25, 30)), as in tests/gpu.rs (numpy's stream, not the test's ChaCha8 one);
with --reference, the 64 gain sets of tests/data/mrse_reference.json instead.
For start in {zero, trajectory} x alpha1 in {1, 5}, over the runs whose f64 MRSE is < 1, prints
the worst, 95th-percentile and median relative difference of each.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = os.path.join(ROOT, "target", "release", "rise-pso")
JAX = os.path.join(ROOT, "benches", "peers", "jax_rise.py")


def mrse(csv_text):
    rows = [l.split(",") for l in csv_text.strip().splitlines()[1:]]
    return np.array([float(r[-1]) for r in rows])


def gain_sets(args):
    if args.reference:
        with open(os.path.join(ROOT, "tests", "data", "mrse_reference.json")) as f:
            return np.array(json.load(f)["gains"], dtype=float)
    rng = np.random.default_rng(args.seed)
    g = rng.uniform(0, 30, size=(args.sets, 3))
    corner = np.arange(args.sets) % 4 == 3
    g[corner, 0:2] = rng.uniform(0, 1, size=(corner.sum(), 2))
    g[corner, 2] = rng.uniform(25, 30, size=corner.sum())
    return g


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sets", type=int, default=300)
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--reference", action="store_true", help="the 64 gain sets of tests/data/mrse_reference.json")
    args = ap.parse_args()
    g = gain_sets(args)
    with tempfile.NamedTemporaryFile("w", suffix=".csv", delete=False) as f:
        f.write("ks,beta1,alpha2\n")
        for row in g:
            f.write(",".join(repr(float(x)) for x in row) + "\n")
        path = f.name
    columns = ["rise-pso gpu f32", "JAX f32, q", "JAX f32, error", "JAX f64, error", "CPU f64, dt/2"]
    print(f"{len(g)} gain sets; each cell: worst / 95 % / median relative difference from the f64 CPU reference")
    print("| start, alpha1 | compared | " + " | ".join(columns) + " |")
    print("| --- | --- |" + " --- |" * len(columns))
    run = lambda cmd: subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=ROOT).stdout
    for start in ["zero", "trajectory"]:
        for alpha1 in [1.0, 5.0]:
            sc = ["--start", start, "--alpha1", str(alpha1)]
            jax = [sys.executable, JAX, "--steps", "10000", "--gains-file", path] + sc
            cpu = mrse(run([BIN, "evaluate", "--backend", "cpu", "--gains-file", path] + sc))
            others = [
                mrse(run([BIN, "evaluate", "--backend", "gpu", "--gains-file", path] + sc)),
                mrse(run(jax + ["--precision", "f32", "--coords", "q"])),
                mrse(run(jax + ["--precision", "f32", "--coords", "error"])),
                mrse(run(jax + ["--precision", "f64", "--coords", "error"])),
                mrse(run([BIN, "evaluate", "--backend", "cpu", "--gains-file", path, "--dt", "0.0005"] + sc)),
            ]
            ok = cpu < 1.0
            cells = []
            for other in others:
                rel = np.sort(np.abs((other[ok] - cpu[ok]) / cpu[ok]))
                rel = np.where(np.isfinite(rel), rel, np.inf)
                cells.append(f"{rel[-1]:.1e} / {rel[int(0.95 * len(rel))]:.1e} / {rel[len(rel) // 2]:.1e}")
            print(f"| {start}, {alpha1:g} | {ok.sum()} | " + " | ".join(cells) + " |", flush=True)
    os.unlink(path)


if __name__ == "__main__":
    main()
