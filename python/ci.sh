#!/usr/bin/env bash
# CI step for the Python package: a fresh virtual environment, `pip install ./python` with the
# test dependencies, the pytest suite (which compares the package with the CLI binary), and the
# examples at their small size. Run after `cargo test --release` (or `cargo build --release`),
# which builds the binary the tests compare against: $RISE_PSO_BIN, default
# target/release/rise-pso. The last line is pytest's summary line.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
export RISE_PSO_BIN="${RISE_PSO_BIN:-$root/target/release/rise-pso}"
case "$RISE_PSO_BIN" in /*) ;; *) RISE_PSO_BIN="$root/$RISE_PSO_BIN" ;; esac
if [ ! -x "$RISE_PSO_BIN" ]; then
  echo "python/ci.sh: $RISE_PSO_BIN is missing: run 'cargo build --release' first" >&2
  exit 1
fi

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
python3 -m venv "$tmp/venv"
py="$tmp/venv/bin/python"
echo "python/ci.sh: pip install ./python pytest numpy scipy pyswarms matplotlib pin==4.1.0 example-robot-data mujoco==4.2.0 pyyaml"
"$py" -m pip install --quiet --disable-pip-version-check ./python pytest numpy scipy pyswarms matplotlib pin==4.1.0 example-robot-data mujoco==4.2.0 pyyaml

# From the temporary folder, so that `import rise_pso` is the installed wheel.
cd "$tmp"
set +e
"$py" -m pytest -q -p no:cacheprovider "$root/python/tests" 2>&1 | tee "$tmp/pytest.log"
rc=${PIPESTATUS[0]}
set -e
summary=$(grep -E '^=*[ ]*[0-9]+ (passed|failed|error)|no tests ran' "$tmp/pytest.log" | tail -n 1 || true)
if [ "$rc" -eq 5 ]; then
  echo "python/ci.sh: pytest ran no test" >&2
  exit 1
fi
if [ "$rc" -ne 0 ]; then
  echo "python/ci.sh: pytest failed (exit $rc)" >&2
  exit "$rc"
fi

for example in "$root"/python/examples/*.py; do
  echo "python/ci.sh: $(basename "$example") --small"
  RISE_PSO_EXAMPLE_SMALL=1 "$py" "$example" --small --backend cpu
done
echo "$summary"
