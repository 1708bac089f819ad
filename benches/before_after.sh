#!/usr/bin/env bash
# benches/before_after.sh BIN_BEFORE BIN_AFTER [BIN ...]
#
# `rise-pso bench` on every backend (CPU f64 on all threads and on one, CPU f32, the GPU
# adapter in f32 and f64 where wgpu finds one), for each binary given, interleaved: ROUNDS
# rounds (default 3), each running every binary on every backend once; prints the fastest
# particle-steps/s of each (binary, backend). What a change to a kernel or its loop reports.
#
#   git worktree add /tmp/before HEAD~1 && (cd /tmp/before && cargo build --release)
#   benches/before_after.sh /tmp/before/target/release/rise-pso target/release/rise-pso
#
# EXTRA adds flags to every `bench`, e.g. a URDF robot's configuration:
#   EXTRA="--config panda.toml" PARTICLES=256 STEPS=1000 benches/before_after.sh BIN1 BIN2
set -euo pipefail
if [ $# -lt 2 ]; then
    echo "usage: $0 BIN_BEFORE BIN_AFTER [BIN ...]" >&2
    exit 2
fi
rounds=${ROUNDS:-3}
size=(--particles "${PARTICLES:-2000}" --steps "${STEPS:-10000}")
read -r -a extra <<<"${EXTRA:-}"
size+=("${extra[@]}")
backends=("cpu f64:--backend cpu" "cpu f64 1 thread:--backend cpu --threads 1"
    "cpu f32:--backend cpu --precision f32")
if "$1" devices 2>/dev/null | tail -n +2 | grep -q .; then
    backends+=("gpu f32:--backend gpu --precision f32")
    if "$1" devices 2>/dev/null | awk 'NR > 1 && / yes /' | grep -q .; then
        backends+=("gpu f64:--backend gpu --precision f64")
    fi
fi
declare -A best
for r in $(seq "$rounds"); do
    for b in "${backends[@]}"; do
        name=${b%%:*}
        flags=${b#*:}
        for bin in "$@"; do
            # A binary that cannot run a backend (an older one without the CPU's f32 path, which
            # ran f64 instead) gets no figure: the JSON must name the precision asked for.
            want=f64
            case $flags in *f32*) want=f32 ;; esac
            # shellcheck disable=SC2086
            v=$("$bin" bench $flags "${size[@]}" --quiet --format json 2>/dev/null |
                python3 -c 'import json,sys; j=json.load(sys.stdin); print(j["particle_steps_per_second"] if j["precision"] == sys.argv[1] else "nan")' "$want" || echo nan)
            key="$name|$bin"
            if [ -z "${best[$key]:-}" ] || python3 -c "import sys; sys.exit(not float('$v') > float('${best[$key]}'))"; then
                best[$key]=$v
            fi
        done
    done
done
echo "fastest of $rounds interleaved rounds, ${size[*]}, particle-steps/s; $(lscpu | sed -n 's/^Model name: *//p') ($(nproc) threads)"
i=0
for bin in "$@"; do i=$((i + 1)); echo "  [$i] $bin ($("$bin" --version))"; done
printf '%-18s' backend
i=0
for _ in "$@"; do i=$((i + 1)); printf ' %14s' "[$i]"; done
printf ' %10s\n' 'last/[1]'
for b in "${backends[@]}"; do
    name=${b%%:*}
    printf '%-18s' "$name"
    for bin in "$@"; do printf ' %14s' "$(python3 -c "v = float('${best[$name|$bin]}'); print('-' if v != v else f'{v:.4e}')")"; done
    printf ' %10s\n' "$(python3 -c "a, b = float('${best[$name|$1]}'), float('${best[$name|${*: -1}]}'); print('-' if a != a or b != b else f'{b / a:.3f}')")"
done
