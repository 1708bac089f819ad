"""What the Python binding costs over the engine: Evaluator.evaluate against `rise-pso bench` on
the same backend, sizes and steps, in one run.

    python python/benches/overhead.py [--steps 1000] [--repeat 3] [--rounds 3] [--backend cpu]

Both sides use bench's scenario (start on the trajectory, alpha1 = 1: no gain set of the box
diverges, so every particle-step is work) and gain sets uniform in [0, 30]^3, and report the
fastest of --repeat timed calls after a warm-up; --rounds alternates the two sides that many
times and keeps each side's fastest, so that a busy machine slows both alike. The Python figure includes everything a call
costs (array conversion, releasing the GIL, the result array); bench times the evaluation
alone. Last, the fixed cost of one call: P = 1 and one step (horizon = dt).
"""

import argparse
import json
import os
import pathlib
import platform
import subprocess
import time

import numpy as np

import rise_pso

REPO = pathlib.Path(__file__).resolve().parents[2]


def cli_bench(exe, backend, particles, steps, repeat):
    out = subprocess.run(
        [str(exe), "--quiet", "bench", "--backend", backend, "--particles", str(particles),
         "--steps", str(steps), "--repeat", str(repeat), "--format", "json"],
        capture_output=True, text=True, check=True,
    ).stdout
    return json.loads(out)


def fastest(f, repeat):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--backend", default="cpu")
    p.add_argument("--sizes", default="20,2000,20000")
    p.add_argument("--calls", type=int, default=2000, help="calls timed for the fixed cost")
    a = p.parse_args()
    exe = pathlib.Path(os.environ.get("RISE_PSO_BIN", REPO / "target" / "release" / "rise-pso"))
    dt = 0.001
    ev = rise_pso.Evaluator(start="trajectory", alpha1=1.0, horizon=a.steps * dt, dt=dt, backend=a.backend)
    print(f"rise_pso {rise_pso.__version__}, Python {platform.python_version()}, numpy {np.__version__}; "
          f"{ev.backend} {ev.precision} on {ev.device}; {a.steps} steps per gain set, fastest of {a.rounds} x {a.repeat}")
    print(f"{'gain sets':>10} {'python [s]':>11} {'python [steps/s]':>17} {'bench [s]':>10} {'bench [steps/s]':>16} {'python/bench':>13}")
    rng = np.random.default_rng(1)
    for n in map(int, a.sizes.split(",")):
        gains = rng.uniform(0.0, 30.0, size=(n, 3))
        ev.evaluate(gains[: min(n, 64)])  # warm-up, as bench's
        secs, bench_secs = float("inf"), float("inf")
        for _ in range(a.rounds):
            secs = min(secs, fastest(lambda: ev.evaluate(gains), a.repeat))
            bench_secs = min(bench_secs, cli_bench(exe, a.backend, n, a.steps, a.repeat)["seconds"])
        rate, bench_rate = n * a.steps / secs, n * a.steps / bench_secs
        print(f"{n:>10} {secs:>11.4g} {rate:>17.4e} {bench_secs:>10.4g} {bench_rate:>16.4e} {rate / bench_rate:>13.3f}")

    one = rise_pso.Evaluator(start="trajectory", alpha1=1.0, horizon=dt, dt=dt, backend=a.backend)
    g = np.array([[25.32, 16.7, 29.3]])
    for _ in range(100):
        one.evaluate(g)
    per_call, bench_call = float("inf"), float("inf")
    for _ in range(a.rounds):
        t0 = time.perf_counter()
        for _ in range(a.calls):
            one.evaluate(g)
        per_call = min(per_call, (time.perf_counter() - t0) / a.calls)
        bench_call = min(bench_call, cli_bench(exe, a.backend, 1, 1, 50)["seconds"])
    print(f"fixed cost per call (P = 1, 1 step): python {per_call * 1e6:.1f} us (mean of {a.calls} calls, "
          f"best of {a.rounds} rounds), bench {bench_call * 1e6:.1f} us (fastest of {a.rounds} x 50)")


if __name__ == "__main__":
    main()
