#!/bin/bash
# The walk-through of docs/urdf.md: RISE tuned for the 7-joint Panda of example-robot-data
# (tip panda_hand, fingers locked, armature 0.1, the URDF's effort limits, the default
# trajectory, T = 10 s, dt = 1 ms) on the CPU reference, shared gains (3) against per-joint
# gains (21), seed 7; each best gain set simulated, and the figure of |e1_j(t)| per joint
# (docs/figures/urdf-panda-tracking.png). Needs example-robot-data and matplotlib in $PY's
# environment (default python3), e.g.
#   python3 -m venv /tmp/erd && /tmp/erd/bin/pip install example-robot-data matplotlib
#   PY=/tmp/erd/bin/python docs/urdf_walkthrough.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=./target/release/rise-pso
py=${PY:-python3}
robots=$("$py" -c 'import importlib.metadata as m, pathlib
d = m.distribution("example-robot-data")
print(next(pathlib.Path(d.locate_file("")).glob("cmeel.prefix/share/example-robot-data/robots")))')
panda=$robots/panda_description/urdf/panda.urdf
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "== machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(nproc) CPUs"
printf '[robot]\nurdf = "%s"\ntip = "panda_hand"\narmature = 0.1\n' "$panda" >"$tmp/panda.toml"
echo "== shared gains (ks, beta1, alpha2): 32 particles x 40 iterations"
"$bin" --quiet tune --backend cpu --config "$tmp/panda.toml" --particles 32 --iterations 40 \
    --seed 7 --format json >"$tmp/shared.json"
echo "== per-joint gains (ks_1..ks_7, beta1_1..beta1_7, alpha2_1..alpha2_7): 64 particles x 60 iterations"
"$bin" --quiet tune --backend cpu --config "$tmp/panda.toml" --per-joint --particles 64 \
    --iterations 60 --seed 7 --format json >"$tmp/per-joint.json"
for run in shared per-joint; do
    flag=()
    [ "$run" = shared ] || flag=(--per-joint)
    gains=$("$py" -c 'import json, sys
r = json.load(open(sys.argv[1]))
names = [f"{g}_{j}" for g in ("ks", "beta1", "alpha2") for j in range(1, 8)] if sys.argv[2] == "per-joint" else ["ks", "beta1", "alpha2"]
print(",".join(repr(r["gains"][n]) for n in names))' "$tmp/$run.json" "$run")
    echo "== $run: best gains $gains"
    "$py" -c 'import json, sys; r = json.load(open(sys.argv[1])); print("best cost (MRSE) %.6g, evaluations %d" % (r["best_cost"], r["evaluations"])); print("metrics", {k: round(v, 6) for k, v in r["metrics"].items()})' "$tmp/$run.json"
    "$bin" simulate --config "$tmp/panda.toml" "${flag[@]}" --gains "$gains" --out "$tmp/$run" 2>&1
done
"$py" docs/urdf_figure.py "$tmp/shared/trajectory.csv" "$tmp/per-joint/trajectory.csv" \
    docs/figures/urdf-panda-tracking.png
