#!/usr/bin/env bash
# Issue 7's full benchmark set on the GPU machine (see ../shared/device/README.md):
# the §6.1 frame table (EGL, auto interop: external-memory on NVIDIA, host-copy compared),
# the variants (chart points), the ladder 5k … 7M, memory. Records (JSON + CSV) go to $OUT.
# Build here (`cargo build --release`; if the carry is over 64 MiB, strip it:
# `strip -o target/release/pbrcl.s target/release/pbrcl && mv target/release/pbrcl.s target/release/pbrcl`),
# then run there with carry [".gl", "target/release/pbrcl", "assets/big/dragon_vrip.ply.gz"]
# and the command `bash scripts/device/bench.sh`. Afterwards, here:
#   pbrcl chart <fetched $OUT> results -o docs/img     # the per-device chart next to PoCL's
set -uo pipefail
source .gl/prepare.sh
B=${PBRCL:-target/release/pbrcl}
OUT=${OUT:-results}
mkdir -p "$OUT"
DRAGON=assets/big/dragon_vrip.ply.gz
export PBRCL_COMMIT=${PBRCL_COMMIT:-$(git describe --always --dirty --abbrev=12 2>/dev/null || echo unknown)}
fail=0
step() { echo "== $*"; "$@" || { echo "FAIL: $*"; fail=1; }; }
{
nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.sm,clocks.mem --format=csv,noheader
# 1. The §6.1 table: the 437k dragon and the 3.6M-class rung (1.75M and 7M bracket it).
for lv in 0 1 2; do
  for ib in auto host-copy; do
    d="$OUT/frame_l${lv}_${ib}"
    step $B bench frame $DRAGON --subdivide $lv --device gpu --gl egl --interop $ib --frames 300 --warmup 30 --out "$d"
  done
done
# 2. Variants on the 655k noisy sphere and on the 1.75M dragon (work-group sweep included).
step $B bench variants sphere:8 --device gpu --out "$OUT/variants_sphere8"
step $B bench variants $DRAGON --subdivide 1 --device gpu --out "$OUT/variants_dragon1750k"
# 3. The ladder 5k … 7M + noisy spheres (the 5k/23k/100k rungs come with the repository or
#    are skipped with a message if assets/big lacks them).
step $B bench ladder --device gpu --out "$OUT/ladder"
# 4. Memory: device bytes per vertex of each layout, host peak RSS for the 7M mesh.
step $B bench memory --device gpu --out "$OUT/memory"
# 5. The thesis' kernel table, for continuity with earlier runs.
step $B bench kernels $DRAGON --subdivide 2 --device gpu --work-group 128
echo "bench.sh: fail=$fail"
exit $fail
} 2>&1 | tee "$OUT/bench_log.txt"
exit "${PIPESTATUS[0]}"
