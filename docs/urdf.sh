#!/bin/bash
# The numbers of docs/urdf.md: what rise-pso reads from the URDFs of example-robot-data (Panda,
# UR5), RISE's stiffness warning without armature, and RISE tuned for each arm with an armature
# of 0.1 on the CPU reference (shared gains, the URDF's effort limits, the default trajectory),
# with the wall time of each tune, and the particle-steps/s of each on one thread (bench). Needs the PyPI package example-robot-data in $PY's
# environment (default python3), e.g.
#   python3 -m venv /tmp/erd && /tmp/erd/bin/pip install example-robot-data
#   PY=/tmp/erd/bin/python docs/urdf.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=./target/release/rise-pso
py=${PY:-python3}
robots=$("$py" -c 'import importlib.metadata as m, pathlib
d = m.distribution("example-robot-data")
print(next(pathlib.Path(d.locate_file("")).glob("cmeel.prefix/share/example-robot-data/robots")))')
panda=$robots/panda_description/urdf/panda.urdf
ur5=$robots/ur_description/urdf/ur5_robot.urdf
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "== machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(nproc) CPUs"
for arm in "panda:$panda:panda_hand" "ur5:$ur5:"; do
    IFS=: read -r name urdf tip <<<"$arm"
    tipflag=()
    [ -z "$tip" ] || tipflag=(--tip "$tip")
    echo "== $name: as read, no armature"
    "$bin" robot --urdf "$urdf" "${tipflag[@]}"
    printf '[robot]\nurdf = "%s"\narmature = 0.1\n' "$urdf" >"$tmp/$name.toml"
    echo "== $name: armature 0.1"
    "$bin" robot --config "$tmp/$name.toml" "${tipflag[@]}" | tail -n 1
    echo "== $name: RISE tuned, armature 0.1, 32 particles x 20 iterations, T = 10 s, dt = 1 ms"
    start=$(date +%s.%N)
    "$bin" --quiet tune --backend cpu --config "$tmp/$name.toml" "${tipflag[@]}" \
        --particles 32 --iterations 20 --seed 7 | head -n 4
    end=$(date +%s.%N)
    python3 -c "import sys; a, b = map(float, sys.argv[1:]); print(f'wall time {b - a:.1f} s')" "$start" "$end"
done
echo "== particle-steps/s on one thread, 256 gain sets x 2000 steps, armature 0.1 (bench)"
for arm in "panda:$panda:panda_hand" "ur5:$ur5:"; do
    IFS=: read -r name urdf tip <<<"$arm"
    tipflag=()
    [ -z "$tip" ] || tipflag=(--tip "$tip")
    echo -n "$name: "
    "$bin" bench --backend cpu --threads 1 --config "$tmp/$name.toml" "${tipflag[@]}" \
        --particles 256 --steps 2000
done
echo -n "paper arm as URDF (tests/data/urdf/paper_arm.urdf): "
"$bin" bench --backend cpu --threads 1 --urdf tests/data/urdf/paper_arm.urdf --particles 256 --steps 2000
echo -n "paper arm, closed form, same start and alpha1: "
"$bin" bench --backend cpu --threads 1 --start zero --alpha1 5 --particles 256 --steps 2000
