#!/usr/bin/env bash
# Installs the Debian/Ubuntu packages pbrcl needs, only those missing. Used by `make run`,
# `make test` and .ci/run. Needs root or sudo for apt-get.
set -euo pipefail

packages=(
  # OpenCL: the ICD loader, headers for cl-sys, PoCL (CPU device), clinfo to look
  ocl-icd-libopencl1 ocl-icd-opencl-dev opencl-c-headers pocl-opencl-icd clinfo
  # OpenGL headless: EGL device platform (Mesa llvmpipe) and OSMesa
  libegl1 libegl-mesa0 libgl1 libglx-mesa0 libgl1-mesa-dri libgles2 libosmesa6
  # Vulkan: the loader and Mesa's lavapipe, so tests/interop_external_memory.rs runs the Vulkan
  # export half of the external-memory backend in CI (and asserts where Mesa 22.3's GL stops)
  libvulkan1 mesa-vulkan-drivers
  # the viewer under X (tests run it in Xvfb)
  libx11-6 libxcursor1 libxrandr2 libxi6 libxkbcommon0 libxkbcommon-x11-0 xvfb xauth
  # key presses into that window (tests/user_kernels_view.rs: the M key saves the mesh)
  xdotool
  # building the -sys crates
  pkg-config build-essential
  # OBJ edge cases for tests/bad_input.rs (/usr/share/assimp/models)
  assimp-testmodels
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if ((${#missing[@]})); then
  echo "pbrcl: installing ${missing[*]}"
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# The npm tools the glTF tests run (gltf-validator, obj2gltf), into tools/gltf/node_modules;
# the script installs Debian's nodejs + npm only when no npm is on the PATH (a NodeSource
# nodejs already brings its own npm, and Debian's npm package would conflict with it).
"$(dirname "$0")/make-gltf-assets.sh" --tools-only

if ! command -v cargo >/dev/null 2>&1; then
  for d in "$HOME/.cargo/bin" /usr/local/cargo/bin; do [ -x "$d/cargo" ] && export PATH="$d:$PATH"; done
fi
command -v cargo >/dev/null 2>&1 || {
  echo "pbrcl: Rust is missing: install it with rustup (https://rustup.rs), then rerun" >&2
  exit 1
}
