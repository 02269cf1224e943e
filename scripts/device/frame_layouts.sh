#!/usr/bin/env bash
# The live path's layout choice on the GPU machine: `bench frame` with the component in the
# csr layout (the thesis', file order) and in the ring layout (the GL buffers renumbered in
# RCM order), on the same warm machine, at 437k / 1.75M / 3.6M (torus) / 7M: the measurement
# behind the live path's default layout (ring; docs/RESULTS.md §3). Carry and build as in
# scripts/device/interop.sh; run there with `PBRCL=.carry/pbrcl bash scripts/device/frame_layouts.sh`.
set -uo pipefail
source .gl/prepare.sh
B=${PBRCL:-target/release/pbrcl}
OUT=${OUT:-results}
mkdir -p "$OUT"
DRAGON=${DRAGON:-assets/big/dragon_vrip.ply.gz}
FRAMES=${FRAMES:-300}
fail=0
{
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader
# (mesh, subdivisions, record name): the dragon at 437k / 1.75M / 7M, and a 3.6M-vertex torus
# (the thesis' vertex count; 2400 × 1500 regular grid) for the 3.6M-class frame goal.
for rung in "$DRAGON 0 l0" "$DRAGON 1 l1" "torus:2400x1500 0 torus3600k" "$DRAGON 2 l2"; do
  set -- $rung
  for layout in csr ring; do
    echo "== bench frame: $1 subdivide $2, layout $layout"
    $B bench frame "$1" --subdivide "$2" --device gpu --gl egl --interop auto --layout $layout \
      --frames "$FRAMES" --warmup 30 --out "$OUT/frame_$3_$layout" 2>&1 | tail -25 \
      || { echo "FAIL: $1 subdivide $2 layout $layout"; fail=1; }
  done
done
echo "frame_layouts.sh: fail=$fail"
exit $fail
} 2>&1 | tee "$OUT/frame_layouts_log.txt"
exit "${PIPESTATUS[0]}"
