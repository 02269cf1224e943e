#!/usr/bin/env bash
# Makes the glTF test assets of assets/gltf/ and installs the two npm tools the tests use
# (into the git-ignored tools/gltf/node_modules):
#   - obj2gltf (Cesium): bunny.glb / bunny.gltf from our assets/bunny.obj with a small MTL,
#     i.e. glTF as a common exporter writes it;
#   - gltf-validator (Khronos): tools/gltf/validate.js runs it on every file (tests/gltf_io.rs).
# The hand-made edge cases come from scripts/make-gltf-assets.py (standard-library Python).
# Usage: scripts/make-gltf-assets.sh [--tools-only]
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v npm >/dev/null 2>&1 || ! command -v node >/dev/null 2>&1; then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends nodejs npm
fi
if [ ! -x tools/gltf/node_modules/.bin/obj2gltf ] || [ ! -d tools/gltf/node_modules/gltf-validator ]; then
  (cd tools/gltf && npm ci --no-audit --no-fund --loglevel=error)
fi
[ "${1:-}" = "--tools-only" ] && exit 0

out=assets/gltf
mkdir -p "$out"
python3 scripts/make-gltf-assets.py "$out"

# The bunny through obj2gltf, with a material so the glTF carries one (Kd, Pr, Pm: obj2gltf
# maps them to baseColorFactor, roughnessFactor, metallicFactor).
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
{ echo "mtllib bunny.mtl"; echo "usemtl clay"; cat assets/bunny.obj; } >"$tmp/bunny.obj"
printf 'newmtl clay\nKd 0.8 0.5 0.3\nPr 0.6\nPm 0.0\n' >"$tmp/bunny.mtl"
tools/gltf/node_modules/.bin/obj2gltf -i "$tmp/bunny.obj" -o "$out/bunny.glb" >/dev/null
tools/gltf/node_modules/.bin/obj2gltf -i "$tmp/bunny.obj" -o "$out/bunny.gltf" --separate >/dev/null

node tools/gltf/validate.js "$out"/*.gltf "$out"/*.glb >/dev/null && echo "assets/gltf: every file passes gltf-validator"
