#!/usr/bin/env bash
# A URDF robot on every backend of this machine, in one run: `rise-pso bench` of the Panda
# (7 joints), the UR5 (6) and the paper's arm as a URDF (3) from tests/data/urdf, armature 0.1,
# dt = 1 ms, the URDF's effort limits, on the CPU in f64 and f32 (1 thread and every thread) and
# the GPU kernel in f64 and f32 (lavapipe where there is no GPU), ROUNDS interleaved rounds,
# the fastest of each reported. Then the GPU's scaling with the batch for the Panda.
#   bash benches/urdf/backends.sh [OUT_DIR]     (env: ROUNDS=3, PARTICLES=256, STEPS=1000,
#                                                BATCHES="64 256 1024 4096", GPU=1)
set -eu
REPO="$(cd "$(dirname "$0")/../.." && pwd)"
B="${RISE_PSO:-$REPO/target/release/rise-pso}"
OUT="${1:-$(mktemp -d)}"
ROUNDS="${ROUNDS:-3}"
PARTICLES="${PARTICLES:-256}"
STEPS="${STEPS:-1000}"
BATCHES="${BATCHES:-64 256 1024 4096}"
GPU="${GPU:-1}"
mkdir -p "$OUT"
for r in panda ur5 paper_arm; do
  tip=()
  [ "$r" = panda ] && tip=(--tip panda_hand)
  "$B" config --print-default --urdf "$REPO/tests/data/urdf/$r.urdf" "${tip[@]}" >"$OUT/$r.toml"
  sed -i -E 's/^armature = .*/armature = 0.1/' "$OUT/$r.toml"
done
backends=("cpu --threads 1" "cpu" "cpu --threads 1 --precision f32" "cpu --precision f32")
[ "$GPU" = 1 ] && backends+=("gpu --precision f64" "gpu --precision f32")
rate() { sed -n 's/.*"particle_steps_per_second": *\([0-9.e+-]*\).*/\1/p' | head -1; }
echo "| robot | backend | device | particle-steps/s (fastest of $ROUNDS) |" >"$OUT/table.md"
echo "|---|---|---|---|" >>"$OUT/table.md"
declare -A best dev
for round in $(seq "$ROUNDS"); do
  for r in panda ur5 paper_arm; do
    for be in "${backends[@]}"; do
      # shellcheck disable=SC2086
      j="$("$B" bench --config "$OUT/$r.toml" --backend $be --particles "$PARTICLES" --steps "$STEPS" --format json)"
      echo "$j" >>"$OUT/raw.jsonl"
      v="$(echo "$j" | rate)"
      k="$r|$be"
      dev[$k]="$(echo "$j" | sed -n 's/.*"adapter": *"\([^"]*\)".*/\1/p' | head -1)"
      if [ -z "${best[$k]:-}" ] || awk "BEGIN{exit !($v > ${best[$k]})}"; then best[$k]=$v; fi
    done
  done
done
for r in panda ur5 paper_arm; do
  for be in "${backends[@]}"; do
    k="$r|$be"
    echo "| $r | $be | ${dev[$k]} | ${best[$k]} |" >>"$OUT/table.md"
  done
done
if [ "$GPU" = 1 ]; then
  echo >>"$OUT/table.md"
  echo "| Panda batch | gpu f64 | gpu f32 | cpu f64 (every thread) |" >>"$OUT/table.md"
  echo "|---|---|---|---|" >>"$OUT/table.md"
  for p in $BATCHES; do
    row="| $p"
    for be in "gpu --precision f64" "gpu --precision f32" "cpu"; do
      # shellcheck disable=SC2086
      row="$row | $("$B" bench --config "$OUT/panda.toml" --backend $be --particles "$p" --steps 200 --format json | rate)"
    done
    echo "$row |" >>"$OUT/table.md"
  done
fi
cat "$OUT/table.md"
