#!/usr/bin/env bash
# Issue 11's whole-process targets on the GPU machine, and a stage table (read … write) for the
# 437k, 1.75M and 7M dragons. Records (JSON + CSV + the log) go to $OUT.
#   * `smooth -n 100` on the 1.75M dragon, whole process: target ≤ 1.0 s
#   * `render --smooth 1` on the 7M dragon, start to PNG: target ≤ 2.5 s
# Build here (`cargo build --release`; strip it if the carry is over 64 MiB:
# `strip -o target/release/pbrcl.s target/release/pbrcl && mv target/release/pbrcl.s target/release/pbrcl`),
# then run there with carry [".gl", "target/release/pbrcl", "assets/big/dragon_vrip.ply.gz"]
# and the command `bash scripts/device/e2e.sh`. Copy the fetched $OUT to
# docs/results/<device>-<date>/e2e/.
#
# The subdivided dragons are made there (`pbrcl mesh subdivide`), as PLY when this binary
# writes PLY from the extension, else as OBJ (then the read stage is the OBJ parser's).
# Whole-process wall times come from `pbrcl bench e2e` (child processes, median of 5 after a
# warm-up) and, for cross-checking, /usr/bin/time -v of one run.
set -uo pipefail
source .gl/prepare.sh
B=${PBRCL:-target/release/pbrcl}
OUT=${OUT:-results}
RUNS=${RUNS:-5}
mkdir -p "$OUT"
DRAGON=assets/big/dragon_vrip.ply.gz
TMP=${TMPDIR:-/tmp}/pbrcl_e2e
mkdir -p "$TMP"
export PBRCL_COMMIT=${PBRCL_COMMIT:-$(git describe --always --dirty --abbrev=12 2>/dev/null || echo unknown)}
fail=0
step() { echo "== $*"; "$@" || { echo "FAIL: $*"; fail=1; }; }
# A subdivided dragon at $1 levels: PLY if it round-trips through this binary, else OBJ.
dragon() {
  local lv=$1 ply="$TMP/dragon_l$1.ply" obj="$TMP/dragon_l$1.obj"
  if [ "$lv" = 0 ]; then echo "$DRAGON"; return; fi
  if [ -s "$ply" ] || { $B mesh subdivide "$DRAGON" --levels "$lv" -o "$ply" >/dev/null 2>&1 \
        && $B smooth "$ply" -n 1 --device gpu >/dev/null 2>&1; }; then echo "$ply"; return; fi
  rm -f "$ply"
  [ -s "$obj" ] || $B mesh subdivide "$DRAGON" --levels "$lv" -o "$obj" >/dev/null
  echo "$obj"
}
{
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader
nproc
D0=$(dragon 0); D1=$(dragon 1); D2=$(dragon 2)
ls -l "$D0" "$D1" "$D2"
# 1. The stage table: smooth -n 100 (and -n 10) with --json, each dragon; written output as
#    PLY when the binary can, else OBJ, so the write stage is measured too.
for d in "$D0" "$D1" "$D2"; do
  base=$(basename "$d"); base=${base%%.*}
  for n in 100 10; do
    out="$TMP/out_${base}.ply"
    $B smooth "$d" -n 1 --device gpu -o "$out" >/dev/null 2>&1 || out="$TMP/out_${base}.obj"
    step $B bench e2e --runs "$RUNS" --out "$OUT/smooth_${base}_n${n}" \
      --cmd "smooth $d -n $n --device gpu --json -o $out"
  done
done
# 2. The 1.75M target: smooth -n 100 whole process (also without writing, to separate it).
step $B bench e2e --runs "$RUNS" --out "$OUT/target_smooth_1750k" \
  --cmd "smooth $D1 -n 100 --device gpu --json" \
  --cmd "smooth $D1 -n 100 --device gpu --json -o $TMP/out_target.obj"
# 3. The 7M target: render --smooth 1, start to PNG (and without smoothing, for its share).
step $B bench e2e --runs "$RUNS" --out "$OUT/target_render_7m" \
  --cmd "render $D2 --smooth 1 --device gpu --gl egl -o $TMP/r7m_smooth.png" \
  --cmd "render $D2 --device gpu --gl egl -o $TMP/r7m_plain.png"
RUST_LOG=info $B render "$D2" --smooth 1 --device gpu --gl egl -o "$TMP/r7m_log.png" 2>&1 | tail -20
# 4. Program build: PoCL/NVIDIA caches. Program-build ms of a first run after clearing
#    NVIDIA's compute cache, then of a second run (the stage table's program column).
( export CUDA_CACHE_PATH="$TMP/nvcache"; rm -rf "$CUDA_CACHE_PATH"
  for k in 1 2; do $B smooth "$D0" -n 1 --device gpu --json | grep -E '"(context|program_build)_ms"'; done )
# 5. One run under /usr/bin/time -v, for the OS's own figure.
command -v /usr/bin/time >/dev/null && /usr/bin/time -v $B smooth "$D1" -n 100 --device gpu -o "$TMP/out_time.obj" 2>&1 | grep -E "Elapsed|Maximum resident|stages"
echo "e2e.sh: fail=$fail"
exit $fail
} 2>&1 | tee "$OUT/e2e_log.txt"
exit "${PIPESTATUS[0]}"
