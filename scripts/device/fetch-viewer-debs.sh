#!/usr/bin/env bash
# Run HERE (not on the device), from the project's root, once per machine:
#   bash scripts/device/fetch-viewer-debs.sh
# Packs what `scripts/device/viewer.sh` needs on the GPU machine (which has no X server, no
# Mesa and no X client libraries) into .xv/ (git-ignored, one carry path):
#   .xv/x.tar.xz   Debian 12's Xvfb, xkbcomp + xkb-data, Mesa's swrast DRI driver (Xvfb's GLX
#                  needs a provider to start its GLX extension), the X client libraries winit
#                  and glutin open, and libGLX_mesa (a fallback to compare with), from
#                  `apt-get download` of the packages below, unpacked and re-packed with xz
#                  (docs, man pages and locales dropped) to stay under the 64 MiB carry limit.
#   .xv/pbrcl.xz   target/release/pbrcl, stripped and xz'd (build it first: cargo build --release).
# Base-system packages (glibc, libstdc++, zlib, …) are left out: Ubuntu 24.04 there has newer ones.
# Everything unpacks under /opt/pbrcl-x on the device (never over /), except xkbcomp, which
# Xvfb runs from its compiled-in /usr/bin (viewer.sh puts it there only if it is missing).
set -euo pipefail
cd "$(git rev-parse --show-toplevel)"
exclude=$(git rev-parse --git-path info/exclude)
grep -qx '/.xv/' "$exclude" 2>/dev/null || echo '/.xv/' >> "$exclude"
PKGS="xvfb xserver-common x11-xkb-utils xkb-data libxkbfile1
 libgl1-mesa-dri libglapi-mesa libllvm15 libz3-4 libxml2 libicu72 libedit2 libsensors5 libsensors-config
 libdrm2 libdrm-common libdrm-amdgpu1 libdrm-intel1 libdrm-nouveau2 libdrm-radeon1 libpciaccess0 libelf1
 libunwind8 libpixman-1-0 libxfont2 libfontenc1 libfreetype6 libpng16-16 libbrotli1 libbsd0 libmd0
 libgl1 libglx0 libglvnd0 libglx-mesa0 libexpat1
 libx11-6 libx11-data libx11-xcb1 libxau6 libxdmcp6 libxcb1 libxcb-dri2-0 libxcb-dri3-0 libxcb-glx0
 libxcb-present0 libxcb-randr0 libxcb-shm0 libxcb-sync1 libxcb-xfixes0 libxcb-xkb1 libxshmfence1
 libxcursor1 libxrender1 libxfixes3 libxrandr2 libxext6 libxi6 libxinerama1 libxxf86vm1
 libxkbcommon0 libxkbcommon-x11-0"
# x.tar.xz takes minutes (xz -9, needed to fit the carry limit): kept unless REDO=1.
if [ -s .xv/x.tar.xz ] && [ -z "${REDO:-}" ]; then
  echo "keeping .xv/x.tar.xz (REDO=1 rebuilds it)"
else
  o='-oAPT::Architecture=amd64 -oAPT::Architectures=amd64 -oDir::State::Lists=/tmp/amd64'
  mkdir -p /tmp/amd64/partial .xv
  apt-get $o update >/dev/null
  work=$(mktemp -d)
  trap 'rm -rf "$work"' EXIT
  (cd "$work" && apt-get $o download $PKGS 2>&1 | grep -v '^W:' || true)
  mkdir -p "$work/root"
  for f in "$work"/*.deb; do dpkg -x "$f" "$work/root"; done
  rm -rf "$work"/root/usr/share/{doc,man,locale,lintian,bug,info} "$work"/root/usr/lib/x86_64-linux-gnu/{vdpau,gbm}
  # The megadriver's hardlinks: Xvfb's GLX needs swrast (llvmpipe) only; keep the others as links.
  tar -C "$work/root" -cf - . | xz -T0 -9 > .xv/x.tar.xz
  ( cd "$work" && ls *.deb ) > .xv/packages.txt
fi
work=${work:-$(mktemp -d)}
trap 'rm -rf "$work"' EXIT
if [ -x target/release/pbrcl ]; then
  strip -o "$work/pbrcl" target/release/pbrcl && xz -T0 -9 -c "$work/pbrcl" > .xv/pbrcl.xz
else
    echo "no target/release/pbrcl: cargo build --release, then run this again" >&2
fi
du -b .xv/* | awk '{printf "%8.1f MiB  %s\n", $1 / 1048576, $2}'
du -cb .xv .gl assets/big/dragon_vrip.ply.gz 2>/dev/null | tail -1 \
  | awk '{printf "carry total with .gl and the 437k dragon: %.1f MiB (limit 64)\n", $1 / 1048576}'
