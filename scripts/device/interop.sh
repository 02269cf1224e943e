#!/usr/bin/env bash
# The external-memory interop backend on the GPU machine (see ../shared/device/README.md):
# zero-copy CL<->GL through Vulkan-exported memory, against host-copy and the kernels alone.
# Build here (`cargo build --release`; strip it under the 64 MiB carry limit:
# `mkdir -p .carry && strip -o .carry/pbrcl target/release/pbrcl`, `.carry/` git-excluded), fetch the
# loaders (`../shared/device/fetch-debs.sh`), then run there with
# carry [".gl", ".carry", "assets/big/dragon_vrip.ply.gz"] and the command
# `PBRCL=.carry/pbrcl bash scripts/device/interop.sh` (or carry target/release/pbrcl when it fits).
set -uo pipefail
source .gl/prepare.sh
B=${PBRCL:-target/release/pbrcl}
OUT=${OUT:-results}
mkdir -p "$OUT"
DRAGON=${DRAGON:-assets/big/dragon_vrip.ply.gz}
LOG="$OUT/interop_log.txt"
fail=0
{
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader
echo "== pbrcl info (interop part)"
$B info 2>&1 | grep -i -A12 "interop" | head -30

echo "== render --smooth 20 on EGL: external-memory, then host-copy"
for b in external-memory host-copy; do
  short=$([ $b = external-memory ] && echo em || echo hc)
  RUST_LOG=info $B render "$DRAGON" --smooth 20 --interop $b --gl egl --device gpu -o "$OUT/$short.png" 2>&1 \
    | grep -E "interop|actor|median|error|warning|\.png" || true
  [ -s "$OUT/$short.png" ] || { echo "FAIL: no $short.png"; fail=1; }
done
if cmp -s "$OUT/em.png" "$OUT/hc.png"; then echo "PNG files bytewise equal"; else echo "PNG files differ bytewise"; fi
$B interop-probe --compare-png "$OUT/em.png" "$OUT/hc.png" || fail=1

echo "== 200 frames through the component (acquire+release host time per frame, median)"
for b in external-memory host-copy; do
  RUST_LOG=info $B render "$DRAGON" --smooth 200 --interop $b --gl egl --device gpu \
    --width 320 --height 240 --samples 1 -o /tmp/$b-200.png 2>&1 | grep -E "median|error" || fail=1
done

echo "== interop-probe: GL buffers vs kernels alone (bit for bit), bare acquire/release cycles"
for layout in csr ring; do
  $B interop-probe "$DRAGON" --interop external-memory --layout $layout --frames 20 --cycles 500 \
    > "$OUT/probe_$layout.json" 2> "$OUT/probe_${layout}_err.txt" || { echo "FAIL: probe $layout"; fail=1; }
  cat "$OUT/probe_$layout.json"; echo; tail -5 "$OUT/probe_${layout}_err.txt"
done
echo "== done, fail=$fail"
exit $fail
} 2>&1 | tee "$LOG"
