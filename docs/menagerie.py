"""The numbers and the figure of docs/menagerie.md: MuJoCo Menagerie's Franka Panda
(tests/data/mjcf/panda_nohand.xml, Menagerie's file without its meshes), its shipped position
gains against gains tuned per joint by the PSO (the `position` law, then PD and RISE), each
scored by rise-pso and rolled out inside MuJoCo (rise_pso.mujoco.rollout) with the file's own
integrator (implicit) and timestep (2 ms).

The task: T = 5 s from q_d(0), q_d the robot's default sinusoids inside the joint ranges, the
file's force ranges as torque limits, the file's damping and armature; rise-pso integrates with
implicitfast (the file's `implicit` read as implicitfast) at the file's 2 ms, and samples the
law once per step as MuJoCo steps it. MuJoCo rolls out the file as it is: joint limits on.

Needs the rise_pso package and mujoco, numpy and matplotlib (python/ci.sh installs them). Run
from the repository root:  python docs/menagerie.py [--small]   (about 20 s on 2 cores;
--small: a quick check of the script, not the documented numbers). Writes the table as
Markdown on stdout, docs/figures/menagerie-panda.csv and docs/figures/menagerie-panda.png.
"""

import argparse
import json
import pathlib
import platform

import numpy as np

import rise_pso
from rise_pso.mujoco import rollout

ROOT = pathlib.Path(__file__).resolve().parents[1]
PANDA = ROOT / "tests" / "data" / "mjcf" / "panda_nohand.xml"
FIGURES = ROOT / "docs" / "figures"


def config(kind, horizon):
    return {
        "robot": {"mjcf": str(PANDA)},
        "scenario": {"horizon": horizon, "start": "trajectory"},
        # The position law is the file's actuators, evaluated once per step under implicitfast
        # as MuJoCo evaluates them; the others are motor torques sampled once per step.
        "controller": {"kind": kind, "per_joint": True, "torque_limit": "file",
                       **({} if kind == "position" else {"sample_period": 0.002}),
                       **({"anti_windup": "conditional"} if kind == "rise" else {}),
                       # A box that holds the gains the file ships (kp up to 4500, kv up to 450).
                       **({"position": {"lower": [0.0, 0.0], "upper": [5000.0, 500.0]}}
                          if kind == "position" else {})},
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--small", action="store_true")
    a = ap.parse_args()
    horizon = 1.0 if a.small else 5.0
    particles, iterations = (8, 3) if a.small else (64, 100)
    rows, runs = [], {}
    for label, kind in [("shipped", "position"), ("position, tuned", "position"), ("PD, tuned", "pd"),
                        ("RISE, tuned", "rise")]:
        tuned = rise_pso.tune(config=config(kind, horizon), backend="cpu", seed=1,
                              particles=particles, iterations=1 if label == "shipped" else iterations)
        if label == "shipped":
            # The tune's record with its gains replaced by the file's own (kp_j, kv_j).
            ev = rise_pso.Evaluator(mjcf=PANDA, shipped=True, backend="cpu")
            names = list(tuned["gains"].keys())
            tuned["gains"] = dict(zip(names, map(float, ev.shipped_gains)))
        r = rollout(tuned)
        runs[label] = r
        rows.append((label, tuned["gains"], r))
    print(f"rise-pso {rise_pso.__version__}, {platform.processor() or platform.machine()}, "
          f"MuJoCo's integrator {rows[0][2]['integrator']['mujoco']} at {rows[0][2]['timestep']} s; "
          f"rise-pso's {rows[0][2]['integrator']['rise_pso']}\n")
    print("| gains | MRSE rise-pso | MRSE MuJoCo | max error MuJoCo | rms tau MuJoCo | tv tau MuJoCo |")
    print("|---|---|---|---|---|---|")
    for label, _, r in rows:
        p, m = r["rise_pso"], r["mujoco"]
        print(f"| {label} | {p['mrse']:.5f} | {m['mrse']:.5f} | {m['max_e']:.4f} | {m['rms_tau']:.2f} | "
              f"{m['tv_tau']:.1f} |")
    print("\nPer joint, MuJoCo: mean |e1_j| [mrad]")
    print("| gains | " + " | ".join(f"j{j + 1}" for j in range(7)) + " |")
    print("|---|" + "---|" * 7)
    for label, _, r in rows:
        print(f"| {label} | " + " | ".join(f"{1e3 * x:.2f}" for x in r["mujoco"]["per_joint"]["mrse"]) + " |")
    print("\nmax |q_MuJoCo - q_rise-pso| [rad], and MuJoCo's notes")
    for label, _, r in rows:
        print(f"- {label}: {r['max_q_difference']:.2e}; " + "; ".join(r["notes"]))
    print("\nGains")
    for label, g, _ in rows:
        print(f"- {label}: " + json.dumps({k: round(v, 3) for k, v in g.items()}))
    if a.small:
        return
    FIGURES.mkdir(exist_ok=True)
    t = rows[0][2]["t"]
    with open(FIGURES / "menagerie-panda.csv", "w") as f:
        f.write("t," + ",".join(f"e_{lbl.split(',')[0].lower()}_mujoco" for lbl, _, _ in rows) + "\n")
        norms = [np.linalg.norm(r["q_des"] - r["q_mujoco"], axis=1) for _, _, r in rows]
        for k in range(len(t)):
            f.write(f"{t[k]:.4f}," + ",".join(f"{n[k]:.6e}" for n in norms) + "\n")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    for (label, _, r), n in zip(rows, norms):
        ax.plot(t, n, label=f"{label} (MRSE {r['mujoco']['mrse']:.4f})")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("||q_d - q|| in MuJoCo [rad]")
    ax.set_yscale("log")
    ax.set_title("Menagerie's Panda in MuJoCo (implicit, 2 ms): shipped and tuned gains")
    ax.legend()
    fig.tight_layout()
    fig.savefig(FIGURES / "menagerie-panda.png", dpi=110)


if __name__ == "__main__":
    main()
