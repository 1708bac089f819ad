#!/usr/bin/env bash
# CI: the library docs build without a warning (broken or private intra-doc links, bare URLs,
# missing docs...), and examples/own_optimizer.rs runs and finds a finite MRSE.
set -euo pipefail
cd "$(dirname "$0")/.."

RUSTDOCFLAGS="-D warnings" cargo doc --no-deps

out=$(cargo run --release --quiet --example own_optimizer)
printf '%s\n' "$out"
# The line `best MRSE: 1.806029e-1`; a diverged search would print inf (or NaN).
mrse=$(printf '%s\n' "$out" | sed -n 's/^best MRSE: //p')
if ! [[ $mrse =~ ^[0-9]+(\.[0-9]+)?(e-?[0-9]+)?$ ]]; then
  echo "docs: own_optimizer printed no finite MRSE (got '${mrse}')" >&2
  exit 1
fi
echo "docs: ok (own_optimizer's best MRSE ${mrse})"
