#!/usr/bin/env bash
# One prepared script for a machine with a real GPU (e.g. an NVIDIA H100): the bench at 1e5,
# 1e6 and 1e7 particles with --check in f32 and f64, one against four closed loops per
# invocation at 1e6, the robust evaluation (62,500 gain sets x the
# 16 training plants = 1e6 closed loops), the Panda's chain kernel (7 joints), and the JAX peer on that GPU when a CUDA jaxlib is
# installed. Run from the repository root after `cargo build --release`:
#   bash benches/peers/gpu_check.sh | tee gpu_check.jsonl
set -u
B=target/release/rise-pso
$B devices
for p in 100000 1000000 10000000; do
  for prec in f32 f64; do
    timeout 300 $B bench --backend gpu --precision "$prec" --particles "$p" --steps 1000 --check --format json \
      || echo "{\"error\":\"bench gpu $prec $p failed or timed out\"}"
  done
done
# One against four closed loops per invocation (four is lavapipe's default; is it a GPU's?).
for lpi in 1 4; do
  for prec in f32 f64; do
    timeout 300 $B bench --backend gpu --precision "$prec" --particles 1000000 --steps 1000 \
      --loops-per-invocation "$lpi" --format json \
      || echo "{\"error\":\"bench gpu $prec lpi $lpi failed or timed out\"}"
  done
done
for prec in f32 f64; do
  timeout 300 $B bench --backend gpu --precision "$prec" --particles 62500 --steps 1000 \
    --uncertainty configs/uncertainty-train.toml --check --format json \
    || echo "{\"error\":\"robust bench gpu $prec failed or timed out\"}"
done
# A 7-joint arm (the Panda of tests/data/urdf, armature 0.1, its effort limits): the chain's
# kernel at 1e4 to 1e6 gain sets, f32 and f64 (goal on an H100: >= 1e9 particle-steps/s).
$B config --print-default --urdf tests/data/urdf/panda.urdf --tip panda_hand \
  | sed -E 's/^armature = .*/armature = 0.1/' >/tmp/gpu_check_panda.toml
for p in 10000 100000 1000000; do
  for prec in f32 f64; do
    timeout 300 $B bench --config /tmp/gpu_check_panda.toml --backend gpu --precision "$prec" \
      --particles "$p" --steps 1000 --format json \
      || echo "{\"error\":\"bench panda gpu $prec $p failed or timed out\"}"
  done
done
if python3 -c "import jax; assert jax.devices()[0].platform == 'gpu'" 2>/dev/null; then
  for prec in f32 f64; do
    timeout 300 python3 benches/peers/jax_rise.py --particles 1000000 --steps 1000 --precision "$prec" \
      || echo "{\"error\":\"jax $prec failed or timed out\"}"
  done
else
  echo '{"note":"no GPU jaxlib here: JAX peer skipped"}'
fi
