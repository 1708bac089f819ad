#!/usr/bin/env python3
"""Throughput of rise-pso's backends beside the NumPy and JAX peers, all in one run.

    cargo build --release
    pip install numpy jax matplotlib     # CPU jaxlib; matplotlib only for the plot
    python3 benches/peers/run_all.py [--quick] [--out benches/results]

Runs, on this machine, in this order:
  three rounds of, each after its own warm-up (each figure: the fastest of its three rounds,
  so that every side is timed in the same stretches of this shared machine's noise):
    rise-pso bench --backend cpu          2000 x 10000, f64 (--check in the first round)
    rise-pso bench --backend cpu          20000 x 2000, f64 and f32 (the shader's arithmetic)
    rise-pso bench --backend gpu          20000 x 2000, f32 and f64 (if wgpu finds an adapter)
    jax_rise.py                           2000 x 10000 f64 and 20000 x 2000 f32, closed-form solve
  numpy_rise.py bench                     2000 x 1000, f64 (NumPy is slow: fewer steps, same per-step work)
  the paper's workload                    rise-pso tune --backend cpu (20 particles x 50 iterations x 10000 steps)
  a scaling sweep                         rise-pso bench at 1e2 .. 1e6 particles x 100 steps, cpu f64,
                                          cpu f32 and gpu f32
                                          (fastest of 3 each)
and writes OUT/throughput.json, OUT/scaling.csv, OUT/scaling.png (with matplotlib) and a
markdown summary on stdout. Every figure is particle-steps per second: one RK4 step of one
closed loop, fitness included; the scenario is bench's default (start on the trajectory,
alpha1 = 1), in which no gain set of the paper's box diverges.
"""

import argparse
import json
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = os.path.join(ROOT, "target", "release", "rise-pso")
PEERS = os.path.join(ROOT, "benches", "peers")
ROUNDS = 3  # timed rounds per figure (fastest kept); numpy_rise.py runs once
FLOPS_PER_PARTICLE_STEP = 1504  # src/sim/mod.rs, counted by the test flops_per_particle_step
# The shader's deviation form, counted in its IR by tests/shader_flops.rs (src/eval/gpu/mod.rs).
SHADER_FLOPS = {"f32": 1773, "f64": 2001}


def flops_per_step(r):
    """The kernel's own operations per particle-step: the shader's for gpu, the reference's else."""
    # The CPU's f32 path is the shader's arithmetic, operation for operation (src/sim_f32).
    if r["backend"] == "gpu" or r["precision"] == "f32":
        return SHADER_FLOPS[r["precision"]]
    return FLOPS_PER_PARTICLE_STEP


def run_json(cmd):
    print("$ " + " ".join(cmd), file=sys.stderr, flush=True)
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=ROOT).stdout
    return json.loads(out.strip().splitlines()[-1])


def has_gpu():
    out = subprocess.run([BIN, "devices", "--format", "json"], capture_output=True, text=True).stdout
    adapters = json.loads(out or "[]")
    return adapters, any(a["f64"] for a in adapters)


def bench(backend, particles, steps, precision="f32", check=True, repeat=1):
    cmd = [BIN, "bench", "--backend", backend, "--particles", str(particles), "--steps", str(steps), "--format", "json"]
    if repeat > 1:
        cmd += ["--repeat", str(repeat)]
    if backend == "gpu" or precision == "f32":
        cmd += ["--precision", precision]
    if check:
        cmd.append("--check")
    return run_json(cmd)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=os.path.join(ROOT, "benches", "results"))
    ap.add_argument("--quick", action="store_true", help="smaller sizes (a smoke run, not for docs/performance.md)")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    q = 10 if args.quick else 1

    adapters, f64 = has_gpu()
    # Every side: the fastest of ROUNDS rounds, one timed run each after a warm-up. The rounds
    # interleave the sides, so that a slow stretch of this shared machine slows all of them
    # and does not decide a ratio.
    jobs = [lambda first: bench("cpu", 2000, 10000 // q, "f64", check=first),
            lambda first: bench("cpu", 20000 // q, 2000, "f64", check=False),
            lambda first: bench("cpu", 20000 // q, 2000, "f32", check=first)]
    if adapters:
        jobs.append(lambda first: bench("gpu", 20000 // q, 2000, "f32", check=first))
        if f64:
            jobs.append(lambda first: bench("gpu", 20000 // q, 2000, "f64", check=first))
    for prec, particles, steps in [("f64", 2000, 10000 // q), ("f32", 20000 // q, 2000)]:
        jobs.append(lambda first, prec=prec, particles=particles, steps=steps: run_json(
            [sys.executable, os.path.join(PEERS, "jax_rise.py"), "--particles", str(particles),
             "--steps", str(steps), "--precision", prec]))
    rows = [None] * len(jobs)
    for round in range(ROUNDS):
        for i, job in enumerate(jobs):
            r = job(round == 0)
            if rows[i] is None:
                rows[i] = r
            elif r["particle_steps_per_second"] > rows[i]["particle_steps_per_second"]:
                r["check"] = rows[i].get("check")
                rows[i] = r
    rows.insert(len(rows) - 2, run_json([sys.executable, os.path.join(PEERS, "numpy_rise.py"), "bench", "--particles", "2000", "--steps", str(1000 // q)]))

    # The paper's whole workload, process start included.
    t0 = time.perf_counter()
    subprocess.run([BIN, "tune", "--backend", "cpu", "--format", "json"], check=True, capture_output=True)
    paper_seconds = time.perf_counter() - t0

    sweep = []
    for p in [100, 1000, 10000, 100000, 1000000]:
        # Fastest of 3: the small batches take well under a millisecond.
        sweep.append(bench("cpu", p // q if p > 100 else p, 100, "f64", check=False, repeat=3))
        sweep.append(bench("cpu", p // q if p > 100 else p, 100, "f32", check=False, repeat=3))
        if adapters:
            sweep.append(bench("gpu", p // q if p > 100 else p, 100, "f32", check=False, repeat=3))

    doc = {"rows": rows, "paper_workload_seconds": paper_seconds, "sweep": sweep, "adapters": adapters}
    with open(os.path.join(args.out, "throughput.json.tmp"), "w") as fh:
        json.dump(doc, fh, indent=1)
    os.replace(os.path.join(args.out, "throughput.json.tmp"), os.path.join(args.out, "throughput.json"))
    with open(os.path.join(args.out, "scaling.csv.tmp"), "w") as fh:
        fh.write("backend,precision,particles,steps,seconds,particle_steps_per_second\n")
        for r in sweep:
            fh.write(f"{r['backend']},{r['precision']},{r['particles']},{r['steps']},{r['seconds']},{r['particle_steps_per_second']}\n")
    os.replace(os.path.join(args.out, "scaling.csv.tmp"), os.path.join(args.out, "scaling.csv"))

    jax = {r["precision"]: r["particle_steps_per_second"] for r in rows if r["backend"].startswith("jax")}
    print("| backend | precision | device | particles x steps | particle-steps/s | vs JAX same precision | GFLOP/s (the kernel's flops/step) | check |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        ps = r["particle_steps_per_second"]
        ratio = ps / jax[r["precision"]] if r["precision"] in jax else float("nan")
        chk = r.get("check")
        chk = f"max rel diff {chk['max_rel_diff']:.1e}, {chk['verdict_mismatches']} verdict mismatches" if chk else ""
        print(
            f"| {r['backend']} | {r['precision']} | {r.get('adapter', '')} | {r['particles']} x {r['steps']} | {ps:.3e} | {ratio:.1f}x | {ps * flops_per_step(r) / 1e9:.1f} ({flops_per_step(r)}) | {chk} |"
        )
    print(f"\npaper workload (20 x 50 x 10000, cpu, process start included): {paper_seconds:.2f} s\n")
    print("| particles | " + " | ".join(sorted({f"{r['backend']} {r['precision']}" for r in sweep})) + " |")
    keys = sorted({f"{r['backend']} {r['precision']}" for r in sweep})
    print("| --- | " + " | ".join("---" for _ in keys) + " |")
    for p in sorted({r["particles"] for r in sweep}):
        cells = []
        for k in keys:
            m = [r for r in sweep if r["particles"] == p and f"{r['backend']} {r['precision']}" == k]
            cells.append(f"{m[0]['particle_steps_per_second']:.3e}" if m else "")
        print(f"| {p} | " + " | ".join(cells) + " |")

    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("(matplotlib not installed: no scaling.png)", file=sys.stderr)
        return
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
    for k in keys:
        pts = sorted((r["particles"], r["particle_steps_per_second"]) for r in sweep if f"{r['backend']} {r['precision']}" == k)
        ax.loglog([p for p, _ in pts], [v for _, v in pts], marker="o", label=k)
    ax.set_xlabel("particles (gain sets) per batch")
    ax.set_ylabel("particle-steps per second")
    ax.set_title("rise-pso bench, 100 steps per particle")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "scaling.png"))


if __name__ == "__main__":
    main()
