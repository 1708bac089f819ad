#!/usr/bin/env bash
# A change to the chain's kernel, before and after: benches/before_after.sh (every backend,
# interleaved rounds, the fastest of each) for the Panda (7 joints), the UR5 (6) and the paper's
# arm as a URDF (3) from tests/data/urdf, armature 0.1, as benches/urdf/backends.sh sets them up.
#   bash benches/urdf/before_after.sh BIN_BEFORE BIN_AFTER [OUT_DIR]
#                                     (env: ROUNDS=3, PARTICLES=256, STEPS=1000)
set -eu
REPO="$(cd "$(dirname "$0")/../.." && pwd)"
[ $# -ge 2 ] || { echo "usage: $0 BIN_BEFORE BIN_AFTER [OUT_DIR]" >&2; exit 2; }
OUT="${3:-$(mktemp -d)}"
mkdir -p "$OUT"
for r in panda ur5 paper_arm; do
  tip=()
  [ "$r" = panda ] && tip=(--tip panda_hand)
  "$2" config --print-default --urdf "$REPO/tests/data/urdf/$r.urdf" "${tip[@]}" >"$OUT/$r.toml"
  sed -i -E 's/^armature = .*/armature = 0.1/' "$OUT/$r.toml"
done
for r in panda ur5 paper_arm; do
  echo "== $r"
  EXTRA="--config $OUT/$r.toml" PARTICLES="${PARTICLES:-256}" STEPS="${STEPS:-1000}" \
    bash "$REPO/benches/before_after.sh" "$1" "$2"
done | tee "$OUT/before_after.txt"
