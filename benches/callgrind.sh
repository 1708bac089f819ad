#!/usr/bin/env bash
# benches/callgrind.sh BIN [BIN ...]
#
# Instructions executed (valgrind's callgrind, whole process) by `rise-pso bench` on one CPU
# thread, 64 gain sets x 500 steps, for each binary: the paper's arm (MRSE alone, with a
# tv_tau weight, the real arm of configs/real-arm-1ms.toml with a tv_tau weight) in f64 and f32,
# and the paper's arm as a URDF (tests/data/urdf/paper_arm.urdf) in f64 and f32. What a kernel or
# loop change reports where the wall clock is noisy. Needs valgrind.
set -euo pipefail
cd "$(dirname "$0")/.."
t=$(mktemp -d)
trap 'rm -rf "$t"' EXIT
printf '[cost]\nmrse = 1.0\ntv_tau = 1e-5\n' >"$t/tv.toml"
{ cat configs/real-arm-1ms.toml; printf '\n[cost]\ntv_tau = 1e-5\n'; } >"$t/real-tv.toml"
"$1" config --print-default --urdf tests/data/urdf/paper_arm.urdf >"$t/arm.toml"
{ cat "$t/arm.toml"; printf '\n[cost]\nmrse = 1.0\ntv_tau = 1e-5\n'; } >"$t/arm-tv.toml"
cases=("paper f64:--backend cpu" "paper f64 tv:--backend cpu --config $t/tv.toml"
    "real-arm tv f64:--backend cpu --config $t/real-tv.toml"
    "paper f32:--backend cpu --precision f32"
    "real-arm tv f32:--backend cpu --precision f32 --config $t/real-tv.toml"
    "urdf arm f64:--backend cpu --config $t/arm.toml"
    "urdf arm f64 tv:--backend cpu --config $t/arm-tv.toml"
    "urdf arm f32 tv:--backend cpu --precision f32 --config $t/arm-tv.toml")
for b in "$@"; do
    for c in "${cases[@]}"; do
        name=${c%%:*}
        read -r -a flags <<<"${c#*:}"
        n=$(valgrind --tool=callgrind --callgrind-out-file=/dev/null "$b" bench "${flags[@]}" \
            --threads 1 --particles 64 --steps 500 --quiet 2>&1 |
            sed -n 's/.*Collected : \([0-9]*\).*/\1/p')
        printf '%s | %s | %s\n' "$b" "$name" "$n"
    done
done
