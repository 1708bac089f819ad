#!/usr/bin/env bash
# tests/gpu_identical.sh BASE_REV
#
# Checks that the GPU backend of the working tree (committed or not) gives the same output
# bits as the one of BASE_REV: builds both release binaries, runs
# `rise-pso evaluate --backend gpu` with each on the same gain sets and `cmp`s the CSVs.
# For a change that must not alter any arithmetic (a refactor of src/eval/gpu*); not run by
# CI, and it needs a GPU adapter (Mesa's lavapipe will do).
#
# Compared, each with both binaries:
#   - 3,000 gain sets (5 fixed corners, e.g. ks=0 beta1=30 alpha2=0, and 2,995 uniform in
#     [0,30]; at the default 10 s horizon some diverge) on the nominal plant, for every
#     --precision f32|f64 x --loops-per-invocation 1|4 x --start zero|trajectory;
#   - the first 300 of them on configs/uncertainty-test.toml's 200 plants with --per-plant
#     (f32 and f64), and aggregated (f32, one loop per invocation): several dispatches per
#     horizon and a refill of the reference tables.
#
# BASE_REV's tree is exported (git archive, no worktree) to a cache folder
# ($GPU_IDENTICAL_DIR, default ${TMPDIR:-/tmp}/rise-pso-gpu-identical) and built there, in a
# target folder seeded from this checkout's; the outputs are kept there too.
# Exit status: 0 when every pair is cmp-equal, 1 when one differs, 2 on a usage or build error.
set -euo pipefail

if [[ $# -ne 1 ]]; then
    echo "usage: $0 BASE_REV" >&2
    exit 2
fi
repo=$(git -C "$(dirname "$0")" rev-parse --show-toplevel)
base=$(git -C "$repo" rev-parse --verify "$1^{commit}") || exit 2
work=${GPU_IDENTICAL_DIR:-${TMPDIR:-/tmp}/rise-pso-gpu-identical}
target=${CARGO_TARGET_DIR:-$repo/target}
mkdir -p "$work"

# The base's sources, once per revision. git archive dates every file to the commit; touch
# them so that no build artifact looks newer than they are.
src="$work/src-$base"
if [[ ! -f "$src/Cargo.toml" ]]; then
    rm -rf "$src.tmp"
    mkdir -p "$src.tmp"
    git -C "$repo" archive "$base" | tar -x -C "$src.tmp"
    find "$src.tmp" -type f -exec touch {} +
    mv "$src.tmp" "$src"
fi

# The base builds in a target folder of its own: cargo names a path package's artifacts by
# its path relative to the workspace root, so in a shared target/ the two trees would share,
# and overwrite, one set. Seeded once with a copy of this checkout's release dependencies
# (the package's own artifacts left out) so that only rise-pso compiles.
base_target="$work/target"
if [[ ! -d "$base_target/release" && -d "$target/release" ]]; then
    mkdir -p "$base_target.tmp"
    cp -a "$target/release" "$base_target.tmp/"
    rm -rf "$base_target.tmp"/release/.fingerprint/rise-pso-* \
        "$base_target.tmp"/release/deps/*rise_pso* "$base_target.tmp"/release/rise-pso* \
        "$base_target.tmp"/release/librise_pso* "$base_target.tmp"/release/incremental
    mv "$base_target.tmp" "$base_target"
fi

build() { # build MANIFEST_DIR TARGET_DIR OUT_BIN
    (cd "$1" && CARGO_TARGET_DIR="$2" cargo build --release --locked --bin rise-pso) || exit 2
    cp "$2/release/rise-pso" "$3"
}
echo "building $base" >&2
build "$src" "$base_target" "$work/rise-pso-base"
echo "building the working tree" >&2
build "$repo" "$target" "$work/rise-pso-head"
if cmp -s "$work/rise-pso-base" "$work/rise-pso-head"; then
    echo "note: the two binaries are byte-identical" >&2
fi

# Gain sets: corners that diverge or sit on the bounds, then uniform draws (fixed seed).
gains="$work/gains.csv"
awk 'BEGIN {
    srand(20240611)
    print "ks,beta1,alpha2"
    print "0,30,0"; print "0,0,0"; print "30,30,30"; print "0,30,30"; print "30,0,0"
    for (i = 0; i < 2995; i++) printf "%.6f,%.6f,%.6f\n", 30 * rand(), 30 * rand(), 30 * rand()
}' >"$gains"
head -n 301 "$gains" >"$work/gains300.csv"
unc="$repo/configs/uncertainty-test.toml"

runs=()
for p in f32 f64; do
    for k in 1 4; do
        for s in zero trajectory; do
            runs+=("nominal-$p-lpi$k-$s|--gains-file $gains --precision $p --loops-per-invocation $k --start $s")
        done
    done
done
runs+=("unc-f32-per-plant|--gains-file $work/gains300.csv --uncertainty $unc --per-plant --precision f32")
runs+=("unc-f64-per-plant|--gains-file $work/gains300.csv --uncertainty $unc --per-plant --precision f64")
runs+=("unc-f32-lpi1-aggregate|--gains-file $work/gains300.csv --uncertainty $unc --precision f32 --loops-per-invocation 1")

status=0
for side in base head; do
    mkdir -p "$work/out/$side"
done
for r in "${runs[@]}"; do
    name=${r%%|*}
    read -r -a args <<<"${r#*|}"
    for side in base head; do
        "$work/rise-pso-$side" evaluate --backend gpu --quiet "${args[@]}" \
            >"$work/out/$side/$name.csv" 2>"$work/out/$side/$name.err" || {
            echo "FAIL $name: the $side binary exited non-zero (see $work/out/$side/$name.err)"
            status=1
            continue 2
        }
    done
    rows=$(($(wc -l <"$work/out/head/$name.csv") - 1))
    inf=$(grep -c ',inf$' "$work/out/head/$name.csv" || true)
    if cmp -s "$work/out/base/$name.csv" "$work/out/head/$name.csv"; then
        echo "same  $name ($rows rows, $inf inf)"
    else
        echo "DIFF  $name"
        status=1
    fi
done
if [[ $status -eq 0 ]]; then
    echo "all ${#runs[@]} outputs cmp-equal to $base"
fi
exit $status
