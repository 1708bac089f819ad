"""docs/export.md: Menagerie's Panda (tests/data/mjcf/panda_nohand.xml) tuned per joint with PD
and with the `position` law, each exported to all three formats, each export checked against
the simulation that tuned it:

- c: compiled with `cc -std=c99 -Wall -Wextra -pedantic -Werror` into tests/export/replay.c
  and fed `rise-pso simulate`'s samples; the largest relative difference of its torques;
- ros2-control: parsed as YAML, its keys against ros2_controllers 6.9.0's parameter
  definition (the copy in python/tests/test_export.py), its gains against the tune's;
- mjcf: loaded into MuJoCo (PyPI `mujoco`), RK4 at the sample period, ctrl = q_d (and q̇_d):
  the largest relative difference of q from `simulate`'s, and both MRSEs.

The c and ros2-control exports come from a tune with the torque held over each 2 ms sample (a
digital controller); the mjcf from a tune with the setpoint held (MuJoCo's actuators hold ctrl
over a step and evaluate their feedback at every stage). Writes docs/export/ (the configurations
and the six exports) and prints the tables of docs/export.md.

    python docs/export.py [--small]      # RISE_PSO_BIN: the CLI (default target/release/rise-pso)
"""

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import mujoco
import numpy as np
import yaml

import rise_pso

ROOT = Path(__file__).resolve().parent.parent
BIN = os.environ.get("RISE_PSO_BIN", str(ROOT / "target" / "release" / "rise-pso"))
PANDA = ROOT / "tests" / "data" / "mjcf" / "panda_nohand.xml"
OUT = ROOT / "docs" / "export"
SMALL = "--small" in sys.argv
sys.path.insert(0, str(ROOT / "python" / "tests"))
from test_export import JTC_GAIN_KEYS, JTC_KEYS, mujoco_run  # noqa: E402


# PD in its default box (Kp in [0, 1000], Kd in [0, 100]); the position law in a box that holds
# the gains the file ships (kp up to 4500, kv up to 450), as docs/menagerie.md tunes them.
BOX = {"pd": {}, "position": {"position": {"lower": [0.0, 0.0], "upper": [5000.0, 500.0]}}}


def config(kind, hold):
    return {
        "robot": {"mjcf": "../../tests/data/mjcf/panda_nohand.xml"},
        "scenario": {"horizon": 0.5 if SMALL else 5.0, "dt": 0.002, "integrator": "rk4", "start": "trajectory"},
        "controller": {"kind": kind, "per_joint": True, "sample_period": 0.002, "hold": hold, **BOX[kind]},
        "pso": {"particles": 8 if SMALL else 48, "iterations": 5 if SMALL else 60},
    }


def toml_of(cfg, path):
    lines = []
    for section, keys in cfg.items():
        sub = {k: v for k, v in keys.items() if isinstance(v, dict)}
        lines.append(f"[{section}]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in keys.items() if not isinstance(v, dict)]
        for name, t in sub.items():
            lines.append(f"[{section}.{name}]")
            lines += [f"{k} = {json.dumps(v)}" for k, v in t.items()]
    path.write_text("\n".join(lines) + "\n")


def rel_path(p, cwd):
    p = Path(p).resolve()
    return str(p.relative_to(cwd)) if p.is_relative_to(cwd) else str(p)


def cli(*args, cwd=ROOT):
    """The CLI run in `cwd`, paths given relative to it where they are inside it."""
    args = [rel_path(a, cwd) if isinstance(a, Path) else a for a in args]
    r = subprocess.run([BIN, *args], capture_output=True, text=True, cwd=cwd)
    if r.returncode != 0:
        sys.exit(f"rise-pso {' '.join(args)}: {r.stderr.strip()}")
    return r.stdout


def c_check(tmp, name, cfg_path, tuned_path, header):
    case = tmp / name
    case.mkdir()
    (case / "law.h").write_text(header.read_text())
    tuned = json.loads(tuned_path.read_text())
    gains = ",".join(repr(v) for v in tuned["gains"].values())
    (case / "t.csv").write_text(cli("simulate", "--config", cfg_path, "--gains", gains))
    exe = case / "replay"
    subprocess.run(["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror", "-I", str(case),
                    str(ROOT / "tests" / "export" / "replay.c"), "-o", str(exe), "-lm"], check=True)
    out = subprocess.run([str(exe), str(case / "t.csv"), "1"], capture_output=True, text=True, check=True)
    parts = out.stdout.split()
    return int(parts[1]), float(parts[3])


def yaml_check(text, tuned, kind):
    doc = yaml.safe_load(text)
    p = doc["joint_trajectory_controller"]["ros__parameters"]
    keys_ok = set(p) <= JTC_KEYS and all(set(g) <= JTC_GAIN_KEYS for g in p["gains"].values())
    second = "kd" if kind == "pd" else "kv"
    gains_ok = all(p["gains"][j]["p"] == tuned["gains"][f"kp_{k + 1}"]
                   and p["gains"][j]["d"] == tuned["gains"][f"{second}_{k + 1}"]
                   for k, j in enumerate(p["joints"]))
    return keys_ok, gains_ok, doc["controller_manager"]["ros__parameters"]["update_rate"]


def main():
    OUT.mkdir(exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        for kind in ("pd", "position"):
            done = {}
            for hold in ("torque", "setpoint"):
                cfg = config(kind, hold)
                cfg_path = OUT / f"panda-{kind}-{hold}.toml"
                toml_of(cfg, cfg_path)
                tuned_text = cli("tune", "--config", cfg_path, "--format", "json", "--seed", "1")
                # The tune results stay out of the repository: they name the robot's file by its
                # absolute path on this machine. The exports name them by their file name.
                tuned_path = tmp / f"panda-{kind}-{hold}.json"
                tuned_path.write_text(tuned_text)
                done[hold] = (cfg, cfg_path, tuned_path, json.loads(tuned_text))
            cfg, cfg_path, tuned_path, tuned = done["torque"]
            h = OUT / f"panda-{kind}.h"
            y = OUT / f"panda-{kind}.yaml"
            cli("export", tuned_path, "--format", "c", "--out", h, "--force", cwd=tmp)
            cli("export", tuned_path, "--format", "ros2-control", "--out", y, "--force", cwd=tmp)
            samples, c_rel = c_check(tmp, kind, cfg_path, tuned_path, h)
            keys_ok, gains_ok, rate = yaml_check(y.read_text(), tuned, kind)
            _, mcfg_path, mtuned_path, mtuned = done["setpoint"]
            x = OUT / f"panda-{kind}.xml"
            cli("export", mtuned_path, "--format", "mjcf", "--out", x, "--force", cwd=tmp)
            sim = rise_pso.Evaluator(config=str(mcfg_path), backend="cpu").simulate(list(mtuned["gains"].values()))
            joints = [j["name"] for j in mtuned["robot"]["joints"]]
            limits = [j["torque_limit"] for j in mtuned["robot"]["joints"]]
            q, clamped = mujoco_run(x, sim, 0.002, joints, limits)
            q_rel = float(np.max(np.abs(q - sim["q"])) / np.max(np.abs(sim["q"])))
            q1, _ = mujoco_run(x, sim, 0.002, joints, limits, one_step=True)
            q1_rel = float(np.max(np.abs(q1 - sim["q"])) / np.max(np.abs(sim["q"])))
            rows.append((kind, tuned, samples, c_rel, keys_ok, gains_ok, rate, mtuned, (q_rel, q1_rel), clamped, sim))
    print("| law | export | check | result |")
    print("|---|---|---|---|")
    for kind, tuned, samples, c_rel, keys_ok, gains_ok, rate, mtuned, q_rel, clamped, sim in rows:
        print(f"| {kind} | c (`panda-{kind}.h`) | replay of simulate's {samples} samples | "
              f"max relative difference of τ {c_rel:.1e} |")
        print(f"| {kind} | ros2-control (`panda-{kind}.yaml`) | keys ⊆ 6.9.0's definition, gains = the tune's | "
              f"{'yes' if keys_ok else 'NO'}, {'yes' if gains_ok else 'NO'}; update_rate {rate} Hz |")
        print(f"| {kind} | mjcf (`panda-{kind}.xml`) | MuJoCo RK4, ctrl = q_d{' and q̇_d' if kind == 'pd' else ''} | "
              f"max relative difference of q {q_rel[0]:.1e} over the run, {q_rel[1]:.1e} per step |")
    print()
    print("| law | hold | MRSE [rad] | best gains (kp; then kd or kv), per joint |")
    print("|---|---|---|---|")
    for kind, tuned, *_rest in rows:
        mtuned = _rest[5]
        for hold, t in (("torque", tuned), ("setpoint", mtuned)):
            g = t["gains"]
            kp = ", ".join(f"{g[f'kp_{j}']:.0f}" for j in range(1, 8))
            second = "kd" if kind == "pd" else "kv"
            kd = ", ".join(f"{g[f'{second}_{j}']:.1f}" for j in range(1, 8))
            print(f"| {kind} | {hold} | {t['metrics']['mrse']:.4g} | {kp}; {kd} |")


if __name__ == "__main__":
    main()
