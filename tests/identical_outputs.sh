#!/usr/bin/env bash
# tests/identical_outputs.sh BASE_REV
#
# Checks that the command line behaves byte for byte as it did at BASE_REV: builds BASE_REV
# (release) in a temporary `git worktree` and the current working tree, runs the same
# commands with both binaries (paper, tune, study, merge, evaluate, simulate, config, robust,
# bench, devices, a few refused inputs, and --help of every subcommand), and `cmp`s their
# stdout, stderr, exit status and every file they write. Exits non-zero on any difference.
# A refactor check run by hand, not by CI; it takes a few minutes.
#
#   tests/identical_outputs.sh d818fe1
#
# Environment:
#   BASE_TARGET_DIR   CARGO_TARGET_DIR of the BASE_REV build (default: a new temporary one,
#                     a cold build). To reuse a warm build, point it at a copy of target/:
#                       cp -a target /tmp/target-base
#                       BASE_TARGET_DIR=/tmp/target-base tests/identical_outputs.sh d818fe1
#   BASE_BIN          a release rise-pso already built at BASE_REV (skips that build).
#   CARGO_TARGET_DIR  the current tree's build, as cargo reads it (default: target/).
#   KEEP=1            keep the temporary directory with both sides' outputs.
set -euo pipefail

if [ $# -ne 1 ]; then
    echo "usage: $0 BASE_REV" >&2
    exit 2
fi
base_rev=$(git rev-parse --verify "$1^{commit}")
root=$(git rev-parse --show-toplevel)
tmp=$(mktemp -d "${TMPDIR:-/tmp}/identical-outputs.XXXXXX")
worktree="$tmp/base-src"

cleanup() {
    git -C "$root" worktree remove --force "$worktree" >/dev/null 2>&1 || true
    if [ "${KEEP:-0}" = 1 ]; then
        echo "outputs kept in $tmp" >&2
    else
        rm -rf "$tmp"
    fi
}
trap cleanup EXIT

# Both binaries, copied out of their target directories under the same name (clap's usage
# lines print the name the binary was run by).
echo "== building $base_rev" >&2
mkdir -p "$tmp/bin-base" "$tmp/bin-cur"
if [ -n "${BASE_BIN:-}" ]; then
    cp "$BASE_BIN" "$tmp/bin-base/rise-pso"
else
    git -C "$root" worktree add --quiet --detach "$worktree" "$base_rev"
    base_target=${BASE_TARGET_DIR:-$tmp/base-target}
    (cd "$worktree" && CARGO_TARGET_DIR="$base_target" cargo build --release --quiet --bin rise-pso)
    cp "$base_target/release/rise-pso" "$tmp/bin-base/rise-pso"
fi
echo "== building the working tree" >&2
cur_target=${CARGO_TARGET_DIR:-$root/target}
(cd "$root" && cargo build --release --quiet --bin rise-pso)
cp "$cur_target/release/rise-pso" "$tmp/bin-cur/rise-pso"

# Inputs both sides read, from the working tree.
train="$root/configs/uncertainty-train.toml"
heldout="$tmp/heldout.toml"
printf '[sample]\ncount = 3\nseed = 77\nmass = 0.2\npayload = [0.0, 0.5]\n' >"$heldout"
printf 'ks,beta1,alpha2\n1,2,3\n30,30,30\n20,5,10\n' >"$tmp/gains.csv"
real="$root/configs/real-arm-1ms.toml"
# Continuous control with limits (no anti-windup) and a cost with effort and chattering.
limited="$tmp/limited.toml"
printf '[controller]\ntorque_limit = [40.0, 30.0, 20.0]\n[cost]\nrms_tau = 1e-4\ntv_tau = 1e-5\n' >"$limited"
# Random gain sets across and beyond the boxes (diverging ones included).
awk 'BEGIN { srand(11); print "ks,beta1,alpha2"; for (i = 0; i < 40; i++) printf "%.6g,%.6g,%.6g\n", 40*rand(), 40*rand(), 40*rand() }' >"$tmp/random.csv"

cases=0
# run NAME ARGS...: runs both binaries with ARGS in a fresh directory $tmp/SIDE/NAME (so
# relative --out paths and the messages that name them are the same on both sides) and keeps
# their stdout, stderr and exit status there. With FILTER set to a sed script, stdout is
# passed through it first (to drop timings).
run() {
    local name=$1
    shift
    cases=$((cases + 1))
    for side in base cur; do
        local dir="$tmp/$side/$name"
        mkdir -p "$dir"
        local rc=0
        (cd "$dir" && "$tmp/bin-$side/rise-pso" "$@" >stdout 2>stderr) || rc=$?
        echo "$rc" >"$dir/rc"
        if [ -n "${FILTER:-}" ]; then
            sed -E -e "$FILTER" "$dir/stdout" >"$dir/stdout.filtered"
            rm "$dir/stdout"
        fi
    done
}

# A second command in the directory of an earlier one (e.g. merge of a study's --out).
run_in() {
    local name=$1 prefix=$2
    shift 2
    cases=$((cases + 1))
    for side in base cur; do
        local dir="$tmp/$side/$name"
        local rc=0
        (cd "$dir" && "$tmp/bin-$side/rise-pso" "$@" >"$prefix.stdout" 2>"$prefix.stderr") || rc=$?
        echo "$rc" >"$dir/$prefix.rc"
    done
}

echo "== running" >&2
# The paper: JSON, text, and every file of --out (the figures included).
run paper-json paper --seed 7 --format json --backend cpu
run paper-text paper --seed 7 --backend cpu
run paper-out paper --seed 7 --backend cpu --out out

# One PSO.
small=(--particles 8 --iterations 5 --horizon 1)
run tune-json tune --backend cpu --format json "${small[@]}"
run tune-text tune --backend cpu "${small[@]}"
run tune-alpha1 tune --backend cpu --tune-alpha1 --start trajectory "${small[@]}"
run tune-robust tune --backend cpu --uncertainty "$train" --aggregate mean+1std "${small[@]}"

# A study, its --out files, a sweep, and merge of the study's directory.
study=(--backend cpu --runs 3 --particles 6 --iterations 4 --horizon 1)
run study-json study "${study[@]}" --format json
run study-text study "${study[@]}"
run study-out study "${study[@]}" --format json --out out
run_in study-out merge-text merge out
run_in study-out merge-json merge out --format json --out merged
run_in study-out refused-existing study "${study[@]}" --out out
run_in study-out resume study "${study[@]}" --out out --resume
run study-sweep-json study "${study[@]}" --sweep alpha1=1,2 --sweep start=zero,trajectory --format json
run study-sweep-text study "${study[@]}" --sweep horizon=0.5,1 --out sweep

# evaluate and simulate.
run evaluate evaluate --backend cpu --gains 1,2,3 --gains 30,30,30
run evaluate-file evaluate --backend cpu --gains-file "$tmp/gains.csv" --horizon 1
run evaluate-alpha1 evaluate --backend cpu --gains 1,2,3,4 --gains 30,30,30 --horizon 1
run evaluate-robust evaluate --backend cpu --gains 1,2,3 --gains 20,5,10 --uncertainty "$train" --aggregate worst --horizon 1
run evaluate-per-plant evaluate --backend cpu --gains 1,2,3 --uncertainty "$heldout" --per-plant --horizon 1
run simulate simulate --gains 10,10,10 --horizon 0.5
run simulate-out simulate --gains 10,10,10 --horizon 0.5 --out out
run simulate-plant simulate --gains 10,10,10 --horizon 0.5 --uncertainty "$heldout" --plant 2

# The real arm and the other controllers: limits, anti-windup, sampled control with noise,
# metrics and a weighted cost, each kind continuous and sampled.
run real-evaluate evaluate --backend cpu --config "$real" --gains-file "$tmp/random.csv" --horizon 1 --metrics
run real-limited evaluate --backend cpu --config "$limited" --gains-file "$tmp/random.csv" --horizon 1 --metrics
run real-simulate simulate --config "$real" --gains 10,10,10 --horizon 0.5
run real-tune tune --backend cpu --config "$real" --format json "${small[@]}"
for kind in pd smc smc-sat; do
    run "kind-$kind" tune --backend cpu --controller "$kind" --format json "${small[@]}"
    run "kind-$kind-real" tune --backend cpu --controller "$kind" --config "$real" --format json "${small[@]}"
    run "kind-$kind-limited" tune --backend cpu --controller "$kind" --config "$limited" --format json "${small[@]}"
    run "kind-$kind-simulate" simulate --controller "$kind" --config "$real" --gains 20,5,1 --horizon 0.5
done
run compare compare --backend cpu --runs 2 --particles 6 --iterations 3 --horizon 0.5 --out out
run compare-real compare --backend cpu --config "$real" --runs 2 --particles 6 --iterations 3 --horizon 0.5 --format json

# The CPU's f32 path, and the shaders on the software adapter (lavapipe) in f32 and f64 where
# wgpu finds one: the same gain sets, the paper's loop and the real arm.
for prec in f32 f64; do
    for be in cpu gpu; do
        [ "$be/$prec" = cpu/f64 ] && continue
        run "$be-$prec-evaluate" evaluate --backend "$be" --precision "$prec" --gains-file "$tmp/random.csv" --horizon 1
        run "$be-$prec-real" evaluate --backend "$be" --precision "$prec" --config "$real" --gains-file "$tmp/random.csv" --horizon 1 --metrics
        run "$be-$prec-tune" tune --backend "$be" --precision "$prec" --format json "${small[@]}"
        run "$be-$prec-kind" tune --backend "$be" --precision "$prec" --controller smc-sat --config "$limited" --format json "${small[@]}"
    done
done

# config, robust, bench (its timings dropped), devices.
run config config --print-default
run robust robust --backend cpu --uncertainty "$train" --aggregate mean+1std --test "$heldout" \
    --runs 2 --particles 6 --iterations 4 --horizon 1 --start trajectory --out out
run robust-json robust --backend cpu --uncertainty "$train" --test "$heldout" \
    --runs 2 --particles 6 --iterations 4 --horizon 1 --start trajectory --format json
FILTER='s/"seconds":[^,]*,//; s/"particle_steps_per_second":[^,]*,//' \
    run bench-json bench --backend cpu --particles 64 --steps 200 --check --format json
FILTER='s/in [0-9.]+ s = [0-9.e+-]+ particle-steps\/s/in T s = R particle-steps\/s/' \
    run bench-text bench --backend cpu --particles 64 --steps 200 --check
run devices-json devices --format json
run devices-text devices

# A robot from a URDF file (the paper's arm as a chain; per-joint gains; a training and a
# held-out set of its plants): the same commands.
arm="$root/tests/data/urdf/paper_arm.urdf"
utrain="$root/configs/uncertainty-urdf-train.toml"
utest="$root/configs/uncertainty-urdf-test.toml"
run urdf-tune tune --backend cpu --urdf "$arm" --format json "${small[@]}"
run urdf-tune-text tune --backend cpu --urdf "$arm" "${small[@]}"
run urdf-tune-f32 tune --backend cpu --precision f32 --urdf "$arm" --format json "${small[@]}"
run urdf-tune-per-joint tune --backend cpu --urdf "$arm" --per-joint --format json "${small[@]}"
run urdf-tune-robust tune --backend cpu --urdf "$arm" --uncertainty "$utrain" --format json "${small[@]}"
run urdf-study study --backend cpu --urdf "$arm" --runs 3 --particles 6 --iterations 3 --horizon 0.5 --format json --out out
run urdf-sweep study --backend cpu --urdf "$arm" --runs 2 --particles 6 --iterations 3 --horizon 0.5 --sweep alpha1=1,2 --sweep torque_limit=50,100 --format json
run urdf-evaluate evaluate --backend cpu --urdf "$arm" --gains 1,2,3 --gains 30,30,30 --metrics --horizon 1
run urdf-evaluate-robust evaluate --backend cpu --urdf "$arm" --uncertainty "$utrain" --gains 1,2,3 --per-plant --horizon 1
run urdf-evaluate-per-joint evaluate --backend cpu --urdf "$arm" --per-joint --gains 1,2,3,4,5,6,7,8,9 --horizon 1
run urdf-simulate simulate --urdf "$arm" --gains 10,10,10 --horizon 0.5
run urdf-simulate-plant simulate --urdf "$arm" --uncertainty "$utrain" --plant 2 --gains 10,10,10 --horizon 0.5
run urdf-compare compare --backend cpu --urdf "$arm" --runs 2 --particles 6 --iterations 3 --horizon 0.5 --test "$utest" --format json --out out
run urdf-robust robust --backend cpu --urdf "$arm" --uncertainty "$utrain" --test "$utest" --runs 2 --particles 6 --iterations 3 --horizon 0.5 --format json
run urdf-robot robot --urdf "$arm" --format json
run urdf-config config --print-default --urdf "$root/tests/data/urdf/panda.urdf" --tip panda_link8
FILTER='s/"seconds":[^,]*,//; s/"particle_steps_per_second":[^,]*,//' \
    run urdf-bench bench --backend cpu --urdf "$arm" --particles 64 --steps 200 --check --format json
run urdf-refused-real-arm bench --backend cpu --urdf "$arm" --real-arm
run urdf-refused-plant simulate --urdf "$arm" --gains 1,2,3 --plant 0

# Refused inputs: the message and the exit status.
run refused-no-gains evaluate --backend cpu
run refused-per-plant evaluate --backend cpu --gains 1,2,3 --per-plant
run refused-bad-gains evaluate --backend cpu --gains 1,2
run refused-config config
run refused-runs study --backend cpu --runs 0
run refused-sweep study --backend cpu --runs 1 --sweep nope=1
run refused-bench bench --backend cpu --particles 0
run refused-robust robust --backend cpu --test "$heldout"
run refused-flag tune --no-such-flag
run refused-plant simulate --gains 1,2,3 --plant 0
run no-subcommand

# Help and version.
run help --help
run version --version
for sub in evaluate simulate tune paper config devices bench study merge robust compare help; do
    run "help-$sub" "$sub" --help
done
run help-short tune -h

# Compare: the same files on both sides, each byte-identical. A study folder's `lock` names
# the process that held it (pid, host), different on every run: not compared.
echo "== comparing" >&2
status=0
files=0
while IFS= read -r -d '' f; do
    rel=${f#"$tmp/base/"}
    files=$((files + 1))
    if [ ! -f "$tmp/cur/$rel" ]; then
        echo "only in $base_rev: $rel"
        status=1
    elif ! cmp -s "$f" "$tmp/cur/$rel"; then
        echo "differs: $rel"
        cmp "$f" "$tmp/cur/$rel" || true
        status=1
    fi
done < <(find "$tmp/base" -type f ! -name lock -print0 | sort -z)
while IFS= read -r -d '' f; do
    rel=${f#"$tmp/cur/"}
    if [ ! -f "$tmp/base/$rel" ]; then
        echo "only in the working tree: $rel"
        status=1
    fi
done < <(find "$tmp/cur" -type f ! -name lock -print0 | sort -z)

if [ $status -eq 0 ]; then
    echo "identical: $cases commands, $files files (stdout, stderr, exit status, outputs) against $base_rev"
else
    echo "DIFFERENCES against $base_rev (KEEP=1 keeps both sides' outputs)"
fi
exit $status
