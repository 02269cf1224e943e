#!/usr/bin/env bash
# Peers side by side (issue 7, item 5): Open3D, PyMeshLab and trimesh Taubin smoothing next
# to `pbrcl smooth`, on the same mesh, the same cores, λ=0.5, μ=−0.53, 100 iterations.
#
#   bench/peers.sh [MESH.obj] [--iterations N] [--out DIR]
#   bench/peers.sh [MESH.obj] --e2e [--runs 5] [--only trimesh] [--iterations N] [--out DIR]
#
# --e2e: whole processes, each peer a child that loads, smooths and saves, paired A B A B
# against `pbrcl smooth IN -n N -o OUT` (peers_e2e.json/.csv). PEERS=trimesh installs only
# the peers named (comma-separated; default all three).
#
# Makes a virtualenv (default bench/.venv, or $PEERS_VENV) and pip-installs open3d, pymeshlab,
# trimesh and scipy from PyPI the first time (large downloads: ~700 MB), builds nothing else.
# With no mesh it generates the 655,362-vertex noisy sphere with `pbrcl mesh generate`.
# Prints one table: ms per iteration for each peer and for pbrcl (PoCL, uniform and distance
# weights), the ratios, and the single-core copy bandwidth floor; writes peers.json/.csv into
# --out (default results/).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
VENV=${PEERS_VENV:-bench/.venv}
PBRCL=${PBRCL:-target/release/pbrcl}
PY=${PYTHON:-python3}

if [ "${1:-}" = "--install-only" ]; then install_only=1; shift; else install_only=0; fi
if [ ! -x "$VENV/bin/python" ]; then
  "$PY" -m venv "$VENV"
fi
PEERS=${PEERS:-open3d,pymeshlab,trimesh}
if ! "$VENV/bin/python" -c "import ${PEERS}, scipy" 2>/dev/null; then
  "$VENV/bin/pip" install --quiet --upgrade pip
  "$VENV/bin/pip" install --quiet ${PEERS//,/ } scipy
fi
# Open3D's wheel links libusb-1.0 (Debian: libusb-1.0-0), which a bare machine lacks.
if [[ ,$PEERS, == *,open3d,* ]] && ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    apt-get install -y -q libusb-1.0-0 >/dev/null 2>&1 || { apt-get update -q >/dev/null && apt-get install -y -q libusb-1.0-0 >/dev/null; }
  else
    echo "peers: Open3D needs libusb-1.0 (apt-get install libusb-1.0-0)" >&2; exit 1
  fi
fi
[ "$install_only" = 1 ] && { echo "peers: installed into $VENV"; exit 0; }
[ -x "$PBRCL" ] || { echo "peers: $PBRCL missing; run 'cargo build --release'" >&2; exit 1; }
exec "$VENV/bin/python" bench/peers.py --pbrcl "$PBRCL" "$@"
