#!/usr/bin/env bash
# One study of R runs against R sequential tune runs, same backend and settings (docs/performance.md's
# "one study beats sequential runs" figure). From the repository root, after
# `cargo build --release`:  bash benches/peers/study_vs_tunes.sh [gpu|cpu] [R]
set -eu
backend=${1:-gpu}
runs=${2:-32}
B=target/release/rise-pso
S="--particles 20 --iterations 50 --horizon 2 --quiet"
t0=$(date +%s.%N)
$B study --backend "$backend" --runs "$runs" --seed 1 $S > /dev/null 2>&1
t1=$(date +%s.%N)
for i in $(seq 1 "$runs"); do $B tune --backend "$backend" --seed "$i" $S > /dev/null 2>&1; done
t2=$(date +%s.%N)
python3 -c "s=$t1-$t0; t=$t2-$t1; print(f'$backend: one study of $runs runs {s:.2f} s, $runs sequential tunes {t:.2f} s, ratio {t/s:.1f}x')"
