#!/usr/bin/env bash
# Render speed on the GPU machine (issue 16, item 1): `bench frame` (GL_TIME_ELAPSED and fps,
# 1920×1080, smoothing on, external-memory, ring layout) on the 1.75M and 7M dragon, the file's
# vertex/face order and a shuffled copy, each drawn in the vertex-cache order (what every command
# now draws) and in the file's face order (what they drew before). Targets: sorted and shuffled
# within 10 %; 7M ≥ 60 fps, 1.75M ≥ 200 fps with smoothing on.
#
# Here, first: cargo build --release; ../shared/device/fetch-debs.sh; bash scripts/device/fetch-viewer-debs.sh
# (for .xv/pbrcl.xz; or strip target/release/pbrcl into .carry/ and set PBRCL). There: carry
# [".gl", ".xv", "assets/big/dragon_vrip.ply.gz"], command `bash scripts/device/frame_render.sh`.
# Records: $OUT/frame_render/<mesh>_<order>_<draw>/frame.{json,csv}, a summary table in
# $OUT/frame_render/summary.txt, the log in $OUT/frame_render_log.txt.
set -uo pipefail
source .gl/prepare.sh
OUT=${OUT:-results}
R="$OUT/frame_render"
mkdir -p "$R"
if [ -n "${PBRCL:-}" ]; then B=$PBRCL; else xz -dc .xv/pbrcl.xz > /tmp/pbrcl && chmod +x /tmp/pbrcl && B=/tmp/pbrcl; fi
DRAGON=${DRAGON:-assets/big/dragon_vrip.ply.gz}
FRAMES=${FRAMES:-200}
fail=0
{
date -u
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader
for rung in "1 1750k" "2 7m"; do
  set -- $rung
  for order in sorted shuffled; do
    for draw in cache file; do
      name="${2}_${order}_${draw}"
      extra=(); [ $order = shuffled ] && extra=(--shuffle)
      echo "== $name"
      $B bench frame "$DRAGON" --subdivide "$1" "${extra[@]}" --index-order $draw \
        --device gpu --gl egl --interop auto --layout ring --width 1920 --height 1080 \
        --frames "$FRAMES" --warmup 30 --out "$R/$name" > "$R/$name.txt" 2>&1 \
        || { echo "FAIL: $name"; fail=1; }
      grep -E "backend|GL render|whole frame|fps|draw order|total compute" "$R/$name.txt"
    done
  done
done
# One line per run from the JSON records (no jq there: python3 if present, else grep).
if command -v python3 >/dev/null; then
  python3 - "$R" <<'EOF' | tee "$R/summary.txt"
import json, pathlib, sys
r = pathlib.Path(sys.argv[1])
print("| run | backend | ACMR | GL render on (ms) | frame on (ms) | fps on | fps off |")
print("| --- | --- | --- | --- | --- | --- | --- |")
for d in sorted(p for p in r.iterdir() if (p / "frame.json").exists()):
    j = json.loads((d / "frame.json").read_text())
    j = j[0] if isinstance(j, list) else j
    print(f"| {d.name} | {j.get('backend')} | {j['draw_order']['acmr']:.3f} | "
          f"{j['gl_render_on_ms']['median']:.3f} | {j['frame_on_ms']['median']:.3f} | "
          f"{j['fps_on']:.1f} | {j['fps_off']:.1f} |")
EOF
fi
echo "frame_render.sh: fail=$fail"
exit $fail
} 2>&1 | tee "$OUT/frame_render_log.txt"
exit "${PIPESTATUS[0]}"
