#!/usr/bin/env bash
# One device call of issue 26 item 4 (the GPU runs of a round, batched to fit one ≤ 9 min call):
# targets.sh (ignored tests, stage tables, the whole-process targets, 1080p frame tables, the
# interop probe), the two user-kernel scripts, and this round's features on the GPU:
# `compute` on the 1.75M dragon (heat, 100 frames) beside `smooth -n 100` of the same file,
# masked smoothing against plain (smooth --mask, both layouts, five A B pairs), and a glTF file
# through EGL (render and smooth of assets/gltf/bunny.glb). Each part has its
# own timeout, so one hang costs its part only. Everything goes under $OUT (default results/).
# Here: cargo build --release; mkdir -p .carry; strip -o .carry/pbrcl target/release/pbrcl;
#       scripts/device/ignored-tests.sh build; ../shared/device/fetch-debs.sh (.gl)
# There: carry [".gl", ".carry", "assets/big/dragon_vrip.ply.gz"], `bash scripts/device/round.sh`.
set -uo pipefail
OUT=${OUT:-results}
mkdir -p "$OUT"
B=${PBRCL:-$PWD/.carry/pbrcl}
# The binary's commit for the records (the device's git metadata is the last landed commit).
[ -n "${COMMIT:-}" ] && export PBRCL_COMMIT=$COMMIT
export PBRCL=$B
exec 3>&1  # part's own lines go to the log even when the command's output is redirected
part() { # name timeout_s command…
  local name=$1 t=$2; shift 2
  local s; s=$(date +%s%N)
  echo "== $name (timeout ${t}s)" >&3
  timeout "$t" "$@"; local rc=$?
  echo "-- $name: rc=$rc, $(( ($(date +%s%N) - s) / 1000000 )) ms (whole process)" >&3
}
{
date -u; echo "commit ${COMMIT:-$(git rev-parse --short HEAD 2>/dev/null || echo '?')}"
part targets 330 env RES="$OUT/targets" bash scripts/device/targets.sh > "$OUT/targets.out" 2>&1
tail -n 60 "$OUT/targets.out"
source .gl/prepare.sh >/dev/null 2>&1
T=/tmp/pbrcl_t; D1=$T/d1.ply
[ -s "$D1" ] || $B mesh subdivide assets/big/dragon_vrip.ply.gz --levels 1 -o "$D1"
mkdir -p "$OUT/compute"
for i in 1 2 3; do
  part "compute heat 100 frames, 1.75M, run $i" 60 \
    $B compute "$D1" --kernel kernels/examples/heat.cl --param seed=0 --param rate=0.5 --frames 100 --device gpu --json \
    -o $T/c.ply > "$OUT/compute/compute_heat_1750k_$i.json" 2> "$OUT/compute/compute_heat_1750k_$i.err"
  tail -n 1 "$OUT/compute/compute_heat_1750k_$i.err"
  part "smooth -n 100, 1.75M, run $i" 60 \
    $B smooth "$D1" -n 100 --device gpu --json -o $T/s.ply \
    > "$OUT/compute/smooth_1750k_$i.json" 2> "$OUT/compute/smooth_1750k_$i.err"
  tail -n 1 "$OUT/compute/smooth_1750k_$i.err"
done
# Masked smoothing against plain on the GPU (issue 22's second target, ≤ 1.10× an
# iteration): weights from feature_preserving.cl once, then A B A B in each layout.
mkdir -p "$OUT/masked"
W=$T/w.ply
part "weights for --mask (feature_preserving, 1.75M)" 60 $B compute "$D1" \
  --kernel kernels/examples/feature_preserving.cl --param threshold=0.17 --device gpu -o "$W" > /dev/null 2>&1
for layout in ring csr; do
  for i in 1 2 3 4 5; do
    for kind in plain mask; do
      extra=(); [ "$kind" = mask ] && extra=(--mask smooth_weight)
      timeout 60 $B smooth "$W" -n 100 --layout $layout --device gpu --json -o $T/m.ply "${extra[@]}" \
        > "$OUT/masked/${layout}_${kind}_$i.json" 2> "$OUT/masked/${layout}_${kind}_$i.err"
    done
  done
  grep -h ms_per_iteration "$OUT"/masked/${layout}_*.json | head -n 4
done
mkdir -p "$OUT/gltf"
part "render bunny.glb through EGL" 60 $B render assets/gltf/bunny.glb --device gpu --gl egl \
  --smooth 20 -o "$OUT/gltf/bunny_glb.png" > "$OUT/gltf/render.txt" 2>&1
tail -n 8 "$OUT/gltf/render.txt"
part "smooth bunny.glb → glb" 60 $B smooth assets/gltf/bunny.glb -n 50 --device gpu \
  -o $T/b.glb > "$OUT/gltf/smooth.txt" 2>&1
tail -n 8 "$OUT/gltf/smooth.txt"
part user-kernels 100 env RES="$OUT/user-kernels" bash scripts/device/user-kernels.sh > /dev/null 2>&1
part user-kernels-smoothing 100 env RES="$OUT/user-kernels-smoothing" \
  bash scripts/device/user-kernels-smoothing.sh > /dev/null 2>&1
date -u
} 2>&1 | tee "$OUT/round_log.txt"
