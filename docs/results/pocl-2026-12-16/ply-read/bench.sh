#!/usr/bin/env bash
# A/B of the binary PLY body reader (issue 11 item 3): `smooth -n 1 --json` read_ms on the
# 1.75M and 7M dragons, and the whole process of `mesh convert` on the 1.75M one.
# Usage: bench.sh A_BINARY B_BINARY [RUNS=5]   (meshes in /tmp/big: see README.md)
# Runs alternate A B A B …; prints the raw values and medians on stdout.
set -euo pipefail
A=$1 B=$2 N=${3:-5}
med() { python3 -c 'import sys,statistics as s; v=[float(x) for x in sys.argv[1:]]; print(f"{s.median(v):.3f} (min {min(v):.3f}, max {max(v):.3f})")' "$@"; }
read_ms() { "$1" smooth "$2" -n 1 --json 2>/dev/null | python3 -c 'import json,sys; print(json.load(sys.stdin)["stages"]["read_ms"])'; }
for mesh in /tmp/big/d1.ply /tmp/big/d2.ply; do
  ra=() rb=()
  read_ms "$A" "$mesh" >/dev/null # warm the page cache
  for _ in $(seq "$N"); do ra+=("$(read_ms "$A" "$mesh")"); rb+=("$(read_ms "$B" "$mesh")"); done
  echo "smooth $mesh -n 1 --json read_ms  A: ${ra[*]}"
  echo "smooth $mesh -n 1 --json read_ms  B: ${rb[*]}"
  echo "  median A $(med "${ra[@]}")  B $(med "${rb[@]}")"
done
wa=() wb=() ca=() cb=()
for _ in $(seq "$N"); do
  for x in A B; do
    bin=${!x}
    /usr/bin/time -o /tmp/ply-read-time.txt -f "%e %U %S" "$bin" mesh convert /tmp/big/d1.ply -o /tmp/x.ply >/dev/null 2>&1
    read -r w u s </tmp/ply-read-time.txt
    c=$(python3 -c "print($u+$s)")
    if [ $x = A ]; then wa+=("$w"); ca+=("$c"); else wb+=("$w"); cb+=("$c"); fi
  done
done
echo "mesh convert /tmp/big/d1.ply -o /tmp/x.ply wall s  A: ${wa[*]}"
echo "mesh convert /tmp/big/d1.ply -o /tmp/x.ply wall s  B: ${wb[*]}"
echo "  median wall A $(med "${wa[@]}")  B $(med "${wb[@]}")"
echo "  median cpu  A $(med "${ca[@]}")  B $(med "${cb[@]}")"
