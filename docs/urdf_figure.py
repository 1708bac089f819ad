"""The figure of docs/urdf.md's walk-through: |e1_j(t)| of every joint of two recorded runs
(`rise-pso simulate --out`), shared against per-joint gains, and each joint's RMS error.

    python docs/urdf_figure.py shared.csv per-joint.csv out.png
"""

import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["t"]) for r in rows])
    n = sum(1 for k in rows[0] if k.startswith("e1_"))
    e = np.array([[float(r[f"e1_{j}"]) for j in range(1, n + 1)] for r in rows])
    return t, e


def main(shared, per_joint, out):
    runs = [("shared gains", *read(shared)), ("per-joint gains", *read(per_joint))]
    n = runs[0][2].shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.6 * n), sharex=True)
    for j, ax in enumerate(axes):
        for label, t, e in runs:
            ax.semilogy(t, np.abs(e[:, j]) + 1e-12, label=label, lw=0.8)
        ax.set_ylabel(f"|e1_{j + 1}| [rad]")
        ax.set_ylim(1e-6, 2)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Panda (7 joints, armature 0.1): tracking error per joint, RISE tuned by PSO")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    for label, t, e in runs:
        rms = np.sqrt(np.mean(e[1:] ** 2, axis=0))
        print(f"{label}: RMS e1 per joint [rad]: " + ", ".join(f"{x:.3g}" for x in rms))


if __name__ == "__main__":
    main(*sys.argv[1:4])
