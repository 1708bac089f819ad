#!/bin/bash
# The robust study of docs/urdf.md: the 7-joint Panda (tests/data/urdf/panda.urdf, tip
# panda_hand, armature 0.1, the URDF's effort limits as torque limits, the default trajectory,
# T = 2 s, dt = 1 ms), RISE with per-joint gains (21), tuned by PSO (24 particles x 30
# iterations) for the nominal arm and for the mean+1std over 8 training plants (payloads of
# 0 to 3 kg, masses and inertias within 10 %), 30 seeds, then every tuned gain set evaluated on
# 16 held-out plants (payloads of 0 to 3.5 kg, masses and inertias within 15 %, another seed).
# On the CPU's f32 path, the fastest backend of a machine without a GPU. Writes robust.json,
# heldout.csv and heldout-cdf.{svg,png} into OUT (default: a temporary folder).
#   bash docs/urdf_robust_study.sh [OUT]        (env: BACKEND="--backend cpu --precision f32")
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=./target/release/rise-pso
out=${1:-$(mktemp -d)}
mkdir -p "$out"
echo "== machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(nproc) CPUs"
printf '[robot]\nurdf = "%s"\ntip = "panda_hand"\narmature = 0.1\n[scenario]\nhorizon = 2.0\n[controller]\nper_joint = true\ntorque_limit = "urdf"\n' \
  "$PWD/tests/data/urdf/panda.urdf" >"$out/panda.toml"
printf 'aggregate = "mean+1std"\ninclude_nominal = true\n[sample]\ncount = 7\nseed = 1\nmass = 0.1\ninertia = 0.1\npayload = [0.0, 3.0]\n' >"$out/train.toml"
printf 'include_nominal = false\n[sample]\ncount = 16\nseed = 1001\nmass = 0.15\ninertia = 0.15\npayload = [0.0, 3.5]\n' >"$out/test.toml"
# shellcheck disable=SC2086
/usr/bin/time -f "== wall time %e s" "$bin" --quiet robust --config "$out/panda.toml" --uncertainty "$out/train.toml" \
  --test "$out/test.toml" --runs 30 --particles 24 --iterations 30 --seed 1 ${BACKEND:---backend cpu --precision f32} \
  --out "$out" --format json >"$out/summary.json"
python3 - "$out/robust.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
print("backend", r.get("backend"), r.get("precision"), r.get("adapter"))
for m in r["methods"]:
    s = {k: v for k, v in m.items() if not isinstance(v, (list, dict))}
    print(s)
PY
echo "== output in $out"
