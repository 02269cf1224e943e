#!/usr/bin/env bash
# Smoothing and user kernels on one chain (issue 12 leftovers) on the GPU machine:
# `render --smooth 60 --kernel mean_curvature.cl` through external-memory and host-copy (the
# PNGs must match), and `bench frame --kernel` (the kernels alone, then after Taubin on one
# chain, each stage timed) beside the Taubin phases. Writes under $RES (default
# docs/results/user-kernels-smoothing-gpu).
# Here: cargo build --release; strip -o .carry/pbrcl target/release/pbrcl; ../shared/device/fetch-debs.sh (.gl)
# There: carry [".gl", ".carry"] (kernels/, assets/ are tracked), `bash scripts/device/user-kernels-smoothing.sh`.
set -uo pipefail
source .gl/prepare.sh >/dev/null 2>&1
B=${PBRCL:-.carry/pbrcl}
RES=${RES:-docs/results/user-kernels-smoothing-gpu}
K=kernels/examples
mkdir -p "$RES"
{
date -u; nvidia-smi --query-gpu=name,driver_version --format=csv,noheader 2>/dev/null
for interop in external-memory host-copy; do
  echo "== render --smooth 60 --kernel mean_curvature, $interop"
  $B render assets/bunny.obj --device gpu --gl egl --interop $interop --smooth 60 \
    --kernel $K/mean_curvature.cl --param cotangent=0 \
    --width 960 --height 540 -o "$RES/smoothed_mc_$interop.png"; echo "rc=$?"
done
echo "== PNGs external-memory vs host-copy (cmp: identical bytes?)"
cmp "$RES/smoothed_mc_external-memory.png" "$RES/smoothed_mc_host-copy.png" && echo "smoothed mean_curvature: identical"
echo "== the scene: [[actor.compute]] + --smooth"
$B render assets/scenes/smoothing_and_kernels.toml --device gpu --gl egl --smooth 60 \
  --width 960 --height 540 -o "$RES/scene.png"; echo "rc=$?"
for mesh in assets/dragon_23k.obj sphere:7; do
  name=$(basename "$mesh" .obj); name=${name//:/_}
  echo "== bench frame $mesh: no kernel (the Taubin path alone)"
  timeout 150 $B bench frame $mesh --device gpu --gl egl --frames 150 --warmup 20 \
    --out "$RES/frame_$name" | tail -n 20
  echo "== bench frame $mesh --kernel mean_curvature (alone, then after Taubin)"
  timeout 150 $B bench frame $mesh --device gpu --gl egl --frames 150 --warmup 20 \
    --kernel $K/mean_curvature.cl --param cotangent=1 \
    --out "$RES/frame_curvature_$name" | tail -n 14
done
} 2>&1 | tee "$RES/log.txt"
