#!/usr/bin/env python3
"""What f32 on the GPU means for the PSO: the same seeds tuned on the CPU (f64) and on the GPU
in f32 (plain, and with --verify-best), and the f32-tuned gains evaluated afterwards on the f64
CPU reference.

    cargo build --release
    python3 docs/f32_pso.py [--runs 32] [--seed 7]

For the paper's three gains (alpha1 = 5) and for four gains (--tune-alpha1), each from the zero
and the trajectory start, runs `rise-pso study --runs R` once with `--backend cpu` and once with
`--backend gpu` (f32, the default adapter) and once with `--backend gpu --verify-best`, then
`evaluate --backend cpu` on every f32 run's best gains. Prints, per case, the CPU-tuned median
cost; over the seeds the relative difference between the f64 cost of the f32-tuned gains and
the CPU-tuned cost (negative: the f32 swarm ended better) as median / best / worst and how
many seeds end better / the same / worse; and for plain f32, (the run's own cost - the f64
cost of its gains) / the f64 cost, lowest / highest.
"""

import argparse
import json
import os
import subprocess
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "target", "release", "rise-pso")


def run(args):
    return subprocess.run([BIN] + args, check=True, capture_output=True, text=True, cwd=ROOT).stdout


def study(tmp, name, backend, case, runs, seed):
    out = os.path.join(tmp, name)
    run(["study", "--quiet", "--backend", backend, "--runs", str(runs), "--seed", str(seed), "--out", out] + case)
    with open(os.path.join(out, "runs.jsonl")) as f:
        rows = sorted((json.loads(l) for l in f), key=lambda r: r["run"])
    cost = np.array([np.inf if r["best_cost"] is None else r["best_cost"] for r in rows])
    return [r["best"] for r in rows], cost


def f64_costs(tmp, best, case):
    path = os.path.join(tmp, "best.csv")
    with open(path, "w") as f:
        f.write("ks,beta1,alpha2" + (",alpha1" if len(best[0]) == 4 else "") + "\n")
        for b in best:
            f.write(",".join(repr(float(x)) for x in b) + "\n")
    scenario = [a for a in case if a != "--tune-alpha1"]
    text = run(["evaluate", "--quiet", "--backend", "cpu", "--gains-file", path] + scenario)
    return np.array([float(l.rsplit(",", 1)[1]) for l in text.strip().splitlines()[1:]])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=32)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()
    cases = [
        ("3 gains, zero", ["--start", "zero"]),
        ("3 gains, trajectory", ["--start", "trajectory"]),
        ("alpha1 tuned, zero", ["--start", "zero", "--tune-alpha1"]),
        ("alpha1 tuned, trajectory", ["--start", "trajectory", "--tune-alpha1"]),
    ]
    print(f"{args.runs} seeds from {args.seed}; relative differences are (f64 cost of f32-tuned gains - CPU-tuned cost) / CPU-tuned cost")
    print("| case | CPU-tuned: median cost | f32: difference | better / same / worse | own cost vs f64 | f32 --verify-best: difference | better / same / worse |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    tie = 1e-9
    with tempfile.TemporaryDirectory() as tmp:
        for k, (label, case) in enumerate(cases):
            _, cpu = study(tmp, f"cpu{k}", "cpu", case, args.runs, args.seed)
            cells = []
            for name, extra in [("gpu", []), ("verified", ["--verify-best"])]:
                best, f32 = study(tmp, f"{name}{k}", "gpu", case + extra, args.runs, args.seed)
                f64 = f64_costs(tmp, best, case)
                rel = (f64 - cpu) / cpu
                cells.append(f"{np.median(rel):+.1e} / {rel.min():+.1e} / {rel.max():+.1e}")
                cells.append(f"{(rel < -tie).sum()} / {(np.abs(rel) <= tie).sum()} / {(rel > tie).sum()}")
                if not extra:
                    own = (f32 - f64) / f64
                    cells.append(f"{own.min():+.1e} / {own.max():+.1e}")
            print(f"| {label} | {np.median(cpu):.6e} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
