#!/usr/bin/env bash
# Mesh I/O timings on a machine with free cores (issue 11 item 3, issue 14): whole-command
# wall time of `pbrcl mesh convert` for read+write of OBJ and binary PLY, median of 5, on a
# generated 655k-vertex noisy sphere (and the 437k Stanford dragon when assets/big has it).
# Usage: scripts/device/mesh-io.sh [PBRCL] [BASE_PBRCL]   (BASE optional: main's binary, paired)
# Records: docs/results/mesh-io/<host>.txt
set -euo pipefail
NEW=${1:-target/release/pbrcl}
BASE=${2:-}
OUT=docs/results/mesh-io
mkdir -p "$OUT"
REC="$OUT/$(hostname -s).txt"
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
"$NEW" mesh generate noisy-sphere --level 8 -o "$W/s655k.obj" >/dev/null
"$NEW" mesh convert "$W/s655k.obj" -o "$W/s655k.ply" >/dev/null
INPUTS=("$W/s655k.obj" "$W/s655k.ply")
[ -f assets/big/dragon_vrip.ply.gz ] && INPUTS+=(assets/big/dragon_vrip.ply.gz)
median() { sort -n | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
run() { # bin in out
  for _ in 1 2 3 4 5; do
    /usr/bin/time -f "%e" "$1" mesh convert "$2" -o "$3" 2>&1 >/dev/null | tail -1
  done | median
}
{
  echo "# pbrcl mesh convert, whole command, median of 5 ($(date -u +%FT%TZ), $(nproc) cores, $(uname -n))"
  for in in "${INPUTS[@]}"; do
    for ext in obj ply; do
      line="$(basename "$in") -> .$ext: new $(run "$NEW" "$in" "$W/out.$ext") s"
      if [ -n "$BASE" ] && [ "$ext" = obj ]; then
        line+=", base $(run "$BASE" "$in" "$W/base.$ext") s"
      fi
      echo "$line"
    done
  done
} | tee "$REC"
