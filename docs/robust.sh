#!/bin/bash
# The nominal-vs-robust comparison of docs/robust.md: three `rise-pso robust` runs (CPU backend, seeds
# 7..16, training set configs/uncertainty-train.toml, held-out set configs/uncertainty-test.toml)
# and the figure docs/figures/heldout-cdf.png. About 3 minutes on a 2-core machine.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
out=${1:-target/robust}
run() {
    local name=$1; shift
    ./target/release/rise-pso --quiet robust --backend cpu --runs 10 \
        --uncertainty configs/uncertainty-train.toml --test configs/uncertainty-test.toml \
        --out "$out/$name" "$@"
    echo
}
run zero-alpha1 --start zero --tune-alpha1
run trajectory-alpha1 --start trajectory --tune-alpha1
run trajectory --start trajectory
cp "$out/zero-alpha1/heldout-cdf.png" docs/figures/heldout-cdf.png
