#!/usr/bin/env bash
# Issue 13 (one device chain): the redesign must leave outputs and kernel times as they were.
# On the GPU machine, with two stripped release binaries carried — the merged tree's
# (PBRCL, default target/release/pbrcl) and main before it (PBRCL_BASE, e.g.
# target/release/pbrcl-base) — plus ".gl" and "assets/big/dragon_vrip.ply.gz":
#   PBRCL_BASE=target/release/pbrcl-base bash scripts/device/chain-ab.sh
# 1. `smooth` on the GPU, both layouts, float32 and float64, pinned: outputs compared byte
#    for byte (cmp) between the two binaries.
# 2. Kernels alone (`bench frame --no-render`), both layouts, A B A B: the medians of the
#    Laplacian and normals from CL events, per binary, side by side in $OUT/ab.txt.
set -uo pipefail
[ -f .gl/prepare.sh ] && source .gl/prepare.sh
NEW=${PBRCL:-target/release/pbrcl}
BASE=${PBRCL_BASE:?set PBRCL_BASE to main\'s binary}
OUT=${OUT:-results}/chain-ab
mkdir -p "$OUT"
DRAGON=assets/big/dragon_vrip.ply.gz
[ -f "$DRAGON" ] || DRAGON=assets/dragon_23k.obj
fail=0
{
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader 2>/dev/null
for args in "--layout csr" "--layout ring" "--layout csr --precision f64" "--layout ring --precision f64" "--pin-boundary" "--weights distance --normals angle"; do
  tag=$(echo "$args" | tr -c 'a-z0-9' '_')
  for which in base new; do
    b=$BASE; [ $which = new ] && b=$NEW
    $b smooth "$DRAGON" -n 100 --device gpu $args -o "$OUT/${which}_${tag}.ply" > "$OUT/${which}_${tag}.txt" 2>&1 \
      || { echo "FAIL: $which smooth $args"; fail=1; }
  done
  if cmp -s "$OUT/base_${tag}.ply" "$OUT/new_${tag}.ply"; then echo "same bytes: smooth $args"
  else echo "DIFFERENT: smooth $args"; fail=1; fi
done
for round in 1 2; do
  for which in base new; do
    b=$BASE; [ $which = new ] && b=$NEW
    for layout in csr ring; do
      $b bench frame "$DRAGON" --device gpu --no-render --layout $layout --frames 300 --warmup 30 \
        --out "$OUT/frame_${which}_${layout}_${round}" > "$OUT/frame_${which}_${layout}_${round}.txt" 2>&1 \
        || { echo "FAIL: $which bench frame $layout"; fail=1; }
      echo "round $round $which $layout: $(grep -E 'without rendering|device state' "$OUT/frame_${which}_${layout}_${round}.txt" | tr -s ' ' | tr '\n' ';')"
    done
  done
done | tee "$OUT/ab.txt"
echo "chain-ab.sh: fail=$fail"
exit $fail
} 2>&1 | tee "$OUT/log.txt"
exit "${PIPESTATUS[0]}"
