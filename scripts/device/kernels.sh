#!/usr/bin/env bash
# Kernel benchmarks and accuracy on the GPU machine (see ../shared/device/README.md).
# Build here (`cargo build --release`), fetch the loaders (`../shared/device/fetch-debs.sh`),
# then run this there with carry [".gl", "target/release/pbrcl", "assets/big/dragon_vrip.ply.gz"].
set -uo pipefail
source .gl/prepare.sh
B=${PBRCL:-target/release/pbrcl}
OUT=${OUT:-results}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader
$B info | tee "$OUT/info.txt"
$B info --json > "$OUT/info.json"
DRAGON=assets/big/dragon_vrip.ply.gz
echo "== accuracy on the GPU: 100 Taubin iterations vs the float64 reference"
for p in f32 f64; do
  $B smooth assets/dragon_23k.obj -n 100 --device gpu --precision $p --check | tail -4
  $B smooth $DRAGON -n 100 --device gpu --precision $p --check | tail -2
done
echo "== kernels, float32, work-group sweep"
for wg in 64 128 256 512; do
  $B bench kernels assets/dragon_23k.obj $DRAGON --subdivide 2 --device gpu --repeat 100 --work-group $wg | tee -a "$OUT/kernels_f32.txt"
done
$B bench kernels assets/dragon_23k.obj $DRAGON --subdivide 2 --device gpu --repeat 100 --work-group 256 --json > "$OUT/kernels_f32.json"
echo "== kernels, float64"
$B bench kernels assets/dragon_23k.obj $DRAGON --subdivide 2 --device gpu --repeat 100 --work-group 256 --precision f64 | tee "$OUT/kernels_f64.txt"
echo "== PoCL on the same machine (16 CPU cores)"
$B bench kernels $DRAGON --subdivide 1 --device pocl --repeat 10 | tee "$OUT/kernels_pocl.txt"
