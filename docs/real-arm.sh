#!/bin/bash
# The numbers and the figure of docs/real-arm.md: the paper's gains and 10 PSO runs (seeds 1..10,
# the paper's PSO settings, CPU backend) on the idealized arm and on configs/real-arm-1ms.toml and
# configs/real-arm-5ms.toml (50 N m limits, conditional anti-windup, a sampled controller that
# measures with noise), from both starts; then a sweep of the tv_tau weight on the 1 ms arm (zero
# start, 5 runs per weight) whose trade-off figure and CSV go to docs/figures/real-arm-tradeoff.*.
# About 3 minutes on a 2-core machine.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
out=${1:-target/real-arm}
bin=./target/release/rise-pso
rm -rf "$out"
mkdir -p "$out"
for start in zero trajectory; do
    for arm in paper real-arm-1ms real-arm-5ms; do
        cfg=()
        [ "$arm" = paper ] || cfg=(--config "configs/$arm.toml")
        echo "== $arm, start $start: the paper's gains and the box corner"
        "$bin" evaluate --backend cpu "${cfg[@]}" --start "$start" --metrics \
            --gains 25.32,16.7,29.3 --gains 30,30,30
        echo "== $arm, start $start: 10 PSO runs, seeds 1..10"
        "$bin" --quiet study --backend cpu "${cfg[@]}" --start "$start" --runs 10 --seed 1 \
            --out "$out/$arm-$start" > "$out/$arm-$start.txt"
        grep -E "^ +(run|[0-9]+) " "$out/$arm-$start.txt" | head -11
        grep -E "runs \(|^best run" "$out/$arm-$start.txt"
        echo
    done
done
echo "== continuous control, 50 N m limits, zero start: without and with anti-windup"
printf '[controller]\ntorque_limit = [50.0, 50.0, 50.0]\n' > "$out/limit.toml"
printf 'anti_windup = "conditional"\n' | cat "$out/limit.toml" - > "$out/limit-aw.toml"
for c in limit limit-aw; do
    "$bin" evaluate --backend cpu --config "$out/$c.toml" --metrics --gains 25.32,16.7,29.3
done
echo
echo "== the tv_tau weight on the 1 ms arm, zero start: 5 runs per weight"
"$bin" --quiet study --backend cpu --config configs/real-arm-1ms.toml --runs 5 --seed 1 \
    --sweep tv_tau=0,1e-5,3e-5,1e-4,3e-4,1e-3 --out "$out/tradeoff"
cat "$out/tradeoff/tradeoff.csv"
mkdir -p docs/figures
for ext in png svg; do
    cp "$out/tradeoff/fig-tradeoff.$ext" "docs/figures/real-arm-tradeoff.$ext"
done
cp "$out/tradeoff/tradeoff.csv" docs/figures/real-arm-tradeoff.csv
