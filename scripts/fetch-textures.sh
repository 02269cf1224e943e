#!/usr/bin/env bash
# Fetches a real PBR-textured model for assets/scenes/textured.toml into assets/big/qt3d/
# (git-ignored): Debian's qt3d5-examples ships Allegorithmic's material sphere (CC-BY-4.0)
# and metal/roughness texture sets (Qt examples, LGPL-3 or GPL-2; see the package's
# /usr/share/doc/qt3d5-examples/copyright). Needs no root: `apt-get download` + `dpkg -x`.
set -euo pipefail
cd "$(dirname "$0")/.."
dest=assets/big/qt3d
src=usr/lib/x86_64-linux-gnu/qt5/examples/qt3d/exampleresources/assets
if [ -f "$dest/material-sphere.obj" ]; then
  echo "fetch-textures: $dest already there"
  exit 0
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
(cd "$tmp" && apt-get download qt3d5-examples >/dev/null)
dpkg -x "$tmp"/qt3d5-examples_*.deb "$tmp/x"
mkdir -p "$dest"
cp "$tmp/x/$src/obj/material-sphere.obj" "$dest/"
for set in copper_brushed ceramic_tiles_brown_tomato; do
  cp -r "$tmp/x/$src/textures/$set" "$dest/"
done
cp "$tmp/x/usr/share/doc/qt3d5-examples/copyright" "$dest/COPYRIGHT.debian"
ls -la "$dest"
