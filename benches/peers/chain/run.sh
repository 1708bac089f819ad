#!/usr/bin/env bash
# rise-pso against two peers running the same closed loop on URDF robots: Pinocchio (C++,
# pinocchio_rise.cpp) and MuJoCo MJX (mjx_rise.py), for the Panda (7 joints, fingers locked),
# the UR5 (6) and the paper's 3-link arm as a URDF (3); armature 0.1, dt = 1 ms, T = 2 s (2000
# RK4 steps), the default desired trajectory and torque limits (the URDF's efforts) of
# `rise-pso config --print-default --urdf`.
#
#   bash benches/peers/chain/run.sh            # everything (about 15 min on 2 vCPUs)
#   SKIP_MJX=1 bash benches/peers/chain/run.sh # rise-pso and Pinocchio only (a few minutes)
#
# 1. Correctness first: the MRSE of CHECK_GAINS from `rise-pso evaluate` (f64 CPU reference)
#    against pinocchio_rise's (must agree to CHECK_TOL, default 1e-9 relative) and MJX's
#    (variant "stage", RK4 around mjx.forward with the law at every stage: same tolerance;
#    variant "held", MuJoCo's own RK4 with the torque held over the step: reported, not
#    checked). The script stops with an error on a disagreement.
# 2. Throughput, 1 thread (taskset -c $CORE): `rise-pso bench --backend cpu --threads 1`, in f64
#    and in f32 (P gain
#    sets from its ChaCha8 stream in [0,30]^3) and pinocchio_rise (P gain sets of its own
#    stream in the same box), fastest of ROUNDS interleaved rounds; MJX in one process per
#    robot (its jit compiles once per batch size, ~50 s), fastest of MJX_REPEAT calls of
#    MJX_STEPS steps per batch size in MJX_BATCHES after a compiling call, before the rounds of
#    the others (not interleaved: a process per round would recompile).
# A markdown table goes to stdout and $OUT/results.md; every JSON to $OUT.
#
# Environment: OUT (/tmp/peers-chain-run), RISE_PSO (/tmp/rise-pso-peers/rise-pso), PINVENV
# (/tmp/pinvenv), MJXVENV (/tmp/mjxvenv; made with pip if missing), P (256), ROUNDS (3), CORE
# (0), MJX_BATCHES (64,256), MJX_REPEAT (2), MJX_STEPS (200),
# SKIP_MJX, REUSE_MJX (1: keep the MJX JSON files already in $OUT), ROBOTS ("panda ur5 paper_arm"), CHECK_GAINS, CHECK_TOL, PIN_BIN (a built
# pinocchio_rise; default: build.sh into $OUT/build).
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/../../.." && pwd)"
OUT="${OUT:-/tmp/peers-chain-run}"
RISE_PSO="${RISE_PSO:-/tmp/rise-pso-peers/rise-pso}"
PINVENV="${PINVENV:-/tmp/pinvenv}"
MJXVENV="${MJXVENV:-/tmp/mjxvenv}"
P="${P:-256}"
ROUNDS="${ROUNDS:-3}"
CORE="${CORE:-0}"
STEPS=2000
DT=0.001
ARMATURE=0.1
MJX_BATCHES="${MJX_BATCHES:-64,256}"
MJX_REPEAT="${MJX_REPEAT:-2}"
MJX_STEPS="${MJX_STEPS:-200}"
SKIP_MJX="${SKIP_MJX:-0}"
ROBOTS="${ROBOTS:-panda ur5 paper_arm}"
CHECK_GAINS="${CHECK_GAINS:-10,1,5 20,5,10 2,0.5,3 30,30,30}"
CHECK_TOL="${CHECK_TOL:-1e-9}"
mkdir -p "$OUT"

[ -x "$RISE_PSO" ] || { echo "run.sh: no rise-pso binary at $RISE_PSO" >&2; exit 1; }
PIN_BIN="${PIN_BIN:-}"
if [ -z "$PIN_BIN" ]; then
  PIN_BIN="$OUT/build/pinocchio_rise"
  [ -x "$PIN_BIN" ] || bash "$HERE/build.sh" "$OUT/build" >/dev/null
fi
if [ "$SKIP_MJX" != 1 ] && [ ! -x "$MJXVENV/bin/python" ]; then
  python3 -m venv "$MJXVENV"
  "$MJXVENV/bin/pip" install -q mujoco-mjx jax numpy
fi
ERD="$("$PINVENV/bin/python" -c 'import sys, pathlib; print(pathlib.Path(sys.prefix, "lib", "python%d.%d" % sys.version_info[:2], "site-packages", "cmeel.prefix", "share", "example-robot-data", "robots"))')"

urdf_of() {
  case "$1" in
    panda) echo "$ERD/panda_description/urdf/panda.urdf" ;;
    ur5) echo "$ERD/ur_description/urdf/ur5_robot.urdf" ;;
    paper_arm) echo "$REPO/tests/data/urdf/paper_arm.urdf" ;;
    *) echo "run.sh: unknown robot $1" >&2; exit 1 ;;
  esac
}
tip_of() { case "$1" in panda) echo panda_hand ;; *) echo "" ;; esac; }

PIN1=(taskset -c "$CORE")
gains_flags=()
for g in $CHECK_GAINS; do gains_flags+=(--gains "$g"); done

# ---- configs and the correctness check ---------------------------------------------------
for r in $ROBOTS; do
  urdf="$(urdf_of "$r")"
  tip="$(tip_of "$r")"
  tipf=()
  [ -n "$tip" ] && tipf=(--tip "$tip")
  "$RISE_PSO" config --print-default --urdf "$urdf" "${tipf[@]}" >"$OUT/$r.toml"
  # The template's defaults are armature 0 and T = 10 s.
  sed -i -E "s/^armature = .*/armature = $ARMATURE/; s/^horizon = .*/horizon = 2.0/; s/^dt = .*/dt = $DT/" "$OUT/$r.toml"
  grep -q "^armature = $ARMATURE\$" "$OUT/$r.toml" && grep -q '^horizon = 2.0$' "$OUT/$r.toml" ||
    { echo "run.sh: could not set armature/horizon in $OUT/$r.toml" >&2; exit 1; }
  "$RISE_PSO" evaluate --quiet --config "$OUT/$r.toml" --backend cpu --threads 1 "${gains_flags[@]}" >"$OUT/$r.check.rise.csv"
  "$PIN_BIN" --urdf "$urdf" "${tipf[@]}" --armature "$ARMATURE" --dt "$DT" --steps "$STEPS" \
    "${gains_flags[@]}" --print-mrse 100 >"$OUT/$r.check.pin.json"
done

if [ "$SKIP_MJX" != 1 ]; then
  # MJX, one process per robot for the check (CHECK_GAINS, T = 2 s, both variants) and one for
  # the timings (variant stage, MJX_STEPS steps per call: its cost per step does not depend on
  # the horizon, and 2000 steps at P = 1024 would take minutes per call at MJX's ~2e4
  # particle-steps/s here). Each batch size compiles for about 50 s.
  ncheck=$(echo $CHECK_GAINS | wc -w)
  for r in $ROBOTS; do
    if [ "${REUSE_MJX:-0}" = 1 ] && [ -s "$OUT/$r.mjx.json" ] && [ -s "$OUT/$r.mjx-check.json" ]; then
      echo "run.sh: MJX $r: reusing $OUT/$r.mjx.json and $OUT/$r.mjx-check.json" >&2
      continue
    fi
    urdf="$(urdf_of "$r")"
    tip="$(tip_of "$r")"
    tipf=()
    [ -n "$tip" ] && tipf=(--tip "$tip")
    echo "run.sh: MJX $r check (stage and held RK4, T = 2 s)" >&2
    "${PIN1[@]}" "$MJXVENV/bin/python" "$HERE/mjx_rise.py" --urdf "$urdf" "${tipf[@]}" --armature "$ARMATURE" \
      --dt "$DT" --steps "$STEPS" --batch "$ncheck" --repeat 1 --variant both \
      "${gains_flags[@]}" --print-mrse "$ncheck" --threads 1 2> >(grep -v -i warp >&2) >"$OUT/$r.mjx-check.json"
    echo "run.sh: MJX $r timing (stage RK4, batches $MJX_BATCHES, $MJX_STEPS steps)" >&2
    "${PIN1[@]}" "$MJXVENV/bin/python" "$HERE/mjx_rise.py" --urdf "$urdf" "${tipf[@]}" --armature "$ARMATURE" \
      --dt "$DT" --steps "$MJX_STEPS" --batch "$MJX_BATCHES" --repeat "$MJX_REPEAT" --variant stage \
      --print-mrse 2 --threads 1 2> >(grep -v -i warp >&2) >"$OUT/$r.mjx.json"
  done
fi

python3 - "$OUT" "$CHECK_TOL" "$SKIP_MJX" $ROBOTS <<'EOF'
import csv, json, math, pathlib, sys
def load(p):
    return json.loads([l for l in open(p) if l.startswith("{")][-1])
out, tol, skip_mjx, robots = pathlib.Path(sys.argv[1]), float(sys.argv[2]), sys.argv[3] == "1", sys.argv[4:]
lines, bad = [], []
def rel(a, b):
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)):
        return 0.0 if a == b else math.inf
    return abs(a - b) / max(abs(b), 1e-300)
for r in robots:
    want = [float(row["mrse"]) for row in csv.DictReader(open(out / f"{r}.check.rise.csv"))]
    pin = [x["mrse"] for x in load(out / f"{r}.check.pin.json")["first"]]
    peers = [("pinocchio", pin, True)]
    if not skip_mjx:
        for run in load(out / f"{r}.mjx-check.json")["runs"]:
            peers.append((f"mjx {run['variant']}", [x["mrse"] for x in run["first"]], run["variant"] == "stage"))
    for name, got, checked in peers:
        k = min(len(got), len(want))
        e = max(rel(got[i], want[i]) for i in range(k))
        lines.append(f"| {r} | {name} | {k} | {e:.2e} | {'checked' if checked else 'reported'} |")
        if checked and (k < len(want) or e > tol):
            bad.append(f"{r} {name}: max rel diff {e:.3e} over {k} gain sets (tol {tol:g})")
text = "| robot | peer | gain sets | max rel. MRSE diff vs rise-pso evaluate | |\n|---|---|---|---|---|\n" + "\n".join(lines) + "\n"
(out / "check.md").write_text(text)
print(text)
if bad:
    print("run.sh: MRSE CHECK FAILED:\n  " + "\n  ".join(bad), file=sys.stderr)
    sys.exit(1)
EOF

# ---- throughput: ROUNDS interleaved rounds of rise-pso and Pinocchio, 1 thread -------------
for round in $(seq 1 "$ROUNDS"); do
  for r in $ROBOTS; do
    urdf="$(urdf_of "$r")"
    tip="$(tip_of "$r")"
    tipf=()
    [ -n "$tip" ] && tipf=(--tip "$tip")
    "${PIN1[@]}" "$RISE_PSO" bench --quiet --config "$OUT/$r.toml" --backend cpu --threads 1 \
      --particles "$P" --steps "$STEPS" --format json >"$OUT/$r.rise.$round.json"
    "${PIN1[@]}" "$RISE_PSO" bench --quiet --config "$OUT/$r.toml" --backend cpu --precision f32 --threads 1 \
      --particles "$P" --steps "$STEPS" --format json >"$OUT/$r.rise32.$round.json"
    "${PIN1[@]}" "$PIN_BIN" --urdf "$urdf" "${tipf[@]}" --armature "$ARMATURE" --dt "$DT" --steps "$STEPS" \
      --particles "$P" --seed 1 --box 0,30 --threads 1 --print-mrse 2 >"$OUT/$r.pin.$round.json"
  done
done

python3 - "$OUT" "$ROUNDS" "$SKIP_MJX" $ROBOTS <<'EOF' | tee "$OUT/results.md"
import json, pathlib, sys
def load(p):
    return json.loads([l for l in open(p) if l.startswith("{")][-1])
out, rounds, skip_mjx, robots = pathlib.Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3] == "1", sys.argv[4:]
rows = []
for r in robots:
    rise = [load(out / f"{r}.rise.{k}.json") for k in range(1, rounds + 1)]
    rise32 = [load(out / f"{r}.rise32.{k}.json") for k in range(1, rounds + 1)]
    pin = [load(out / f"{r}.pin.{k}.json") for k in range(1, rounds + 1)]
    best_rise = max(x["particle_steps_per_second"] for x in rise)
    n = pin[0]["joints"]
    rows.append((r, n, f"rise-pso bench (cpu f64, P={rise[0]['particles']}, diverged {rise[0]['diverged']})", best_rise))
    rows.append((r, n, f"rise-pso bench (cpu f32, P={rise32[0]['particles']}, diverged {rise32[0]['diverged']})",
                 max(x["particle_steps_per_second"] for x in rise32)))
    rows.append((r, n, f"Pinocchio aba C++ (P={pin[0]['P']}, diverged {pin[0]['diverged']})",
                 max(x["particle_steps_per_second"] for x in pin)))
    if not skip_mjx:
        for run in load(out / f"{r}.mjx.json")["runs"]:
            rows.append((r, n, f"MJX {run['variant']} RK4 (vmap P={run['P']}, {load(out / f'{r}.mjx.json')['steps']} steps, diverged {run['diverged']})",
                         run["particle_steps_per_second"]))
    rows.append(None)
print("| robot | joints | peer | particle-steps/s (1 thread) | rise-pso f64 / peer | rise-pso f32 / peer |")
print("|---|---|---|---|---|---|")
bases = {}
for row in rows:
    if row is not None and row[2].startswith("rise-pso bench (cpu f"):
        bases.setdefault(row[0], {})[row[2][20:23]] = row[3]
for row in rows:
    if row is None:
        continue
    r, n, label, v = row
    base, base32 = bases[r]["f64"], bases[r]["f32"]
    print(f"| {r} | {n} | {label} | {v:,.0f} | {base / v:.2f} | {base32 / v:.2f} |")
EOF
