#!/bin/bash
# The numbers and figures of docs/controllers.md (and the summary table of docs/usage.md):
# RISE, SMC-sat, SMC and PD tuned alike (10 PSO runs each, seeds 1..10, the paper's PSO
# settings: 20 particles, 50 iterations; CPU backend) on the paper's idealized arm and on
# configs/real-arm-1ms.toml (1 kHz sampled controller, 50 N m limits, sensor noise), from both
# starts; then RISE with alpha1 tuned as a fourth gain (as the sliding modes tune their lambda),
# and the real arm with a weight of 1e-5 on the chattering index tv_tau in the cost. Every run's
# compare.txt is printed; the figures and CSVs of the four main cases go to
# docs/figures/controllers-*. About 5-6 minutes on 2 vCPUs of an AMD EPYC.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
out=${1:-target/controllers}
bin=./target/release/rise-pso
rm -rf "$out"
mkdir -p "$out" docs/figures
SECONDS=0
# The real arm with a weight on the chattering index.
cat configs/real-arm-1ms.toml - > "$out/real-arm-1ms-tv.toml" <<'EOF'

[cost]
tv_tau = 1e-5
EOF
cfg_of() {
    case $1 in
        paper) ;;
        real-arm-1ms) echo --config configs/real-arm-1ms.toml ;;
        real-arm-1ms-tv) echo --config "$out/real-arm-1ms-tv.toml" ;;
    esac
}
for arm in paper real-arm-1ms; do
    for start in zero trajectory; do
        name=$arm-$start
        echo "== $arm, start $start: every controller, 10 runs, seeds 1..10"
        # shellcheck disable=SC2046
        "$bin" --quiet compare --backend cpu $(cfg_of "$arm") --start "$start" --runs 10 \
            --seed 1 --out "$out/$name" > /dev/null
        cat "$out/$name/compare.txt"
        for fig in torque mrse-tv; do
            cp "$out/$name/fig-$fig.png" "docs/figures/controllers-$name-$fig.png"
        done
        cp "$out/$name/compare.csv" "docs/figures/controllers-$name.csv"
        echo
        echo "== $arm, start $start: RISE with alpha1 tuned in [0.1, 30]"
        # shellcheck disable=SC2046
        "$bin" --quiet compare --backend cpu $(cfg_of "$arm") --start "$start" --runs 10 \
            --seed 1 --controllers rise --tune-alpha1
        echo
    done
done
for start in zero trajectory; do
    echo "== real-arm-1ms with cost = MRSE + 1e-5 tv_tau, start $start: every controller"
    # shellcheck disable=SC2046
    "$bin" --quiet compare --backend cpu $(cfg_of real-arm-1ms-tv) --start "$start" --runs 10 \
        --seed 1 --out "$out/real-arm-1ms-tv-$start" > /dev/null
    cat "$out/real-arm-1ms-tv-$start/compare.txt"
    echo
done
echo "took ${SECONDS} s on $(nproc) CPUs"
