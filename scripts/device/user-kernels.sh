#!/usr/bin/env bash
# User kernels (issue 12) on the GPU machine: `render --kernel` through external-memory and
# host-copy (the PNGs must match: the field reaches GL the same way through both), the NaN
# guard through external-memory (exit 1, the last good image written), and `bench frame
# --kernel` beside the Taubin phases. Writes under $RES (default docs/results/user-kernels-gpu).
# Here: cargo build --release; strip -o .carry/pbrcl target/release/pbrcl; ../shared/device/fetch-debs.sh (.gl)
# There: carry [".gl", ".carry"] (kernels/ and assets/bunny.obj are tracked), `bash scripts/device/user-kernels.sh`.
set -uo pipefail
source .gl/prepare.sh >/dev/null 2>&1
B=${PBRCL:-.carry/pbrcl}
RES=${RES:-docs/results/user-kernels-gpu}
K=kernels/examples
mkdir -p "$RES"
{
date -u; nvidia-smi --query-gpu=name,driver_version --format=csv,noheader 2>/dev/null
$B info 2>&1 | head -n 20
for interop in external-memory host-copy; do
  echo "== render --kernel mean_curvature, $interop"
  RUST_LOG=info $B render assets/bunny.obj --device gpu --gl egl --interop $interop \
    --kernel $K/mean_curvature.cl --param cotangent=1 --field-range 0,2 \
    --width 960 --height 540 -o "$RES/mc_$interop.png"; echo "rc=$?"
  echo "== render --kernel heat (300 frames), $interop"
  $B render assets/bunny.obj --device gpu --gl egl --interop $interop \
    --kernel $K/heat.cl --param seed=0 --param rate=0.9 --frames 300 --field-range 0,0.3 \
    --width 960 --height 540 -o "$RES/heat_$interop.png"; echo "rc=$?"
done
echo "== PNGs external-memory vs host-copy (cmp: identical bytes?)"
cmp "$RES/mc_external-memory.png" "$RES/mc_host-copy.png" && echo "mean_curvature: identical"
cmp "$RES/heat_external-memory.png" "$RES/heat_host-copy.png" && echo "heat: identical"
echo "== NaN guard through external-memory (want rc=1, 'NaN or Inf at vertex 3', image written)"
printf '__kernel void k(__global float4* positions, const uint frame) {\n  if (frame == 1 && get_global_id(0) == 3) positions[3].x = 0.0f / 0.0f;\n}\n' > /tmp/nan.cl
$B render assets/bunny.obj --device gpu --gl egl --interop external-memory --kernel /tmp/nan.cl \
  --frames 3 -o "$RES/nan_external-memory.png"; echo "rc=$?"; ls -l "$RES/nan_external-memory.png"
echo "== bench frame --kernel (sphere:7, 1080p), auto interop"
timeout 120 $B bench frame sphere:7 --device gpu --gl egl --frames 150 --warmup 20 \
  --kernel $K/heat.cl --param seed=0 --param rate=0.5 --out "$RES/frame_heat" | tail -n 30
timeout 120 $B bench frame sphere:7 --device gpu --gl egl --frames 150 --warmup 20 \
  --kernel $K/mean_curvature.cl --param cotangent=1 --out "$RES/frame_curvature" | tail -n 8
} 2>&1 | tee "$RES/log.txt"
