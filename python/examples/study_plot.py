"""A study of many independent PSO runs, and its median best cost per iteration as a figure.

rise_pso.study returns what `rise-pso study --format json` prints: the summary, with the median
and the 10 % / 90 % quantiles of the best cost after each iteration over the runs.

    python study_plot.py                  # 32 runs at the paper's sizes; writes study-median.png
    python study_plot.py --small          # seconds (also RISE_PSO_EXAMPLE_SMALL=1)
    python study_plot.py --png fig.png
"""

import argparse
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import rise_pso  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--small", action="store_true", default=os.environ.get("RISE_PSO_EXAMPLE_SMALL") == "1")
    p.add_argument("--backend", default="auto")
    p.add_argument("--png", default="study-median.png")
    a = p.parse_args()
    sizes = dict(runs=4, particles=8, iterations=5, horizon=0.5) if a.small else dict(runs=32)

    s = rise_pso.study(seed=1, backend=a.backend, **sizes)
    inf = float("inf")
    fill = lambda v: [inf if x is None else x for x in v]  # noqa: E731 - null = every run diverged
    median, q10, q90 = fill(s["median_history"]), fill(s["q10_history"]), fill(s["q90_history"])
    k = range(1, len(median) + 1)

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.fill_between(k, q10, q90, alpha=0.3, label="10-90 %")
    ax.plot(k, median, label="median")
    ax.set_yscale("log")
    ax.set_xlabel("iteration")
    ax.set_ylabel("best MRSE so far")
    ax.set_title(f"{s['runs']} PSO runs: best {s['best']:.4g}, median {s['median']:.4g}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(a.png, dpi=100)
    print(f"{s['runs']} runs, median final MRSE {s['median']:.6g}; wrote {a.png}")


if __name__ == "__main__":
    main()
