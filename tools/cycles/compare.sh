#!/usr/bin/env bash
# The Cycles comparison (issue 6): our renders against Blender Cycles (CPU) at the same size, for
# the material grid under one directional light, the material grid in the white furnace, and the
# dragon under the courtyard map (the last two with energy compensation off and on).
# Writes docs/img/cycles_*.png and docs/img/cycles_results.json, then FLIP (tools/cycles/flip.py,
# NVIDIA's flip-evaluator) into the same JSON and the table of docs/IBL.md. Not in CI: at 512²
# and 128 samples about 25 min on 2 shared cores the first time (the grid under one light is
# most of it), a minute once Cycles' renders are cached.
#
#   tools/cycles/compare.sh            # or: make cycles
#   SAMPLES=64 SIZE=128 tools/cycles/compare.sh   (defaults: 256 samples, 512 × 512)
#   SCENES=ao SAMPLES=128 WORK=/tmp/pbrcl_ao tools/cycles/compare.sh   (the courtyard dragon
#       without AO, with ours' SSAO and with vertex AO, reusing dragon_env's cached Cycles
#       renders; WORK, default /tmp/pbrcl_cycles, is where the image pairs for flip.py go)
#   SCENES=grid SAMPLES=128 tools/cycles/compare.sh   (the directional-light grid rows only,
#       keeping the other rows of the JSON; PBRCL=target/debug/pbrcl skips the release build)
# Cycles renders are cached in tools/cycles/cache (git-ignored), keyed by scene, size, samples
# and compare.py's Cycles setup: a rerun after a change on our side takes seconds.
set -euo pipefail
cd "$(dirname "$0")/../.."
command -v blender >/dev/null || { echo "compare.sh: needs Blender (apt-get install blender blender-data python3-numpy)" >&2; exit 2; }
blender -b --factory-startup --python-expr "import numpy" >/dev/null 2>&1 \
  || { echo "compare.sh: Blender's Python lacks numpy (apt-get install python3-numpy)" >&2; exit 2; }
PYTHON=${PYTHON:-python3}
"$PYTHON" -c "import flip_evaluator, numpy" 2>/dev/null \
  || { echo "compare.sh: $PYTHON lacks FLIP (pip install flip-evaluator numpy, or set PYTHON=)" >&2; exit 2; }
if [ -z "${PBRCL:-}" ]; then cargo build --release --quiet; fi
PBRCL=${PBRCL:-target/release/pbrcl}
SAMPLES=${SAMPLES:-256}
SIZE=${SIZE:-512}
SCENES=${SCENES:-all}
WORK=${WORK:-/tmp/pbrcl_cycles}
case "$SCENES" in all) rm -f docs/img/cycles_results.json ;; grid|gltf|shadows|ao) ;; *) echo "compare.sh: SCENES=$SCENES: use all, grid, gltf, shadows or ao" >&2; exit 2 ;; esac
run() { blender -b --factory-startup -P tools/cycles/compare.py -- "$@" --samples "$SAMPLES" --pbrcl "$PBRCL" --work "$WORK" 2>&1 | grep -E "^RESULT|error|fix" || true; }
grid() { run assets/scenes/material_grid.toml --single-light --width "$SIZE" --height "$SIZE" "$@"; }
# The material grid under one directional light: the thesis' model, then the [settings] options
# that close the gap to Principled BSDF one at a time (docs/IBL.md, "FLIP against the goal"),
# against Cycles with GI, without, and without GI with single-scatter GGX. Cycles renders each
# reference once (tools/cycles/cache); the variants cost seconds.
BURLEY_COMP=(--ours 'diffuse="burley"' --ours energy_compensation=true)
# glTF (issue 21, item 8): the same files through Blender's own glTF importer. The sphere grid
# as Blender's exporter writes it (tools/cycles/make_sphere_grid.py) under the grid's key light,
# and the textured showcase under its own sun and spot; direct light only and with GI, ours
# with the defaults and with the [settings] that close the OBJ grid's gap most.
gltf_rows() {
  local g=(assets/scenes/gltf_sphere_grid.toml --single-light --width "$SIZE" --height "$SIZE")
  local s=(assets/scenes/gltf_showcase.toml --width "$SIZE" --height "$SIZE")
  run "${g[@]}" --name gltf_grid_sun
  run "${g[@]}" --name gltf_grid_sun_burley_comp --no-image "${BURLEY_COMP[@]}"
  run "${g[@]}" --name gltf_grid_sun_direct --direct-only
  run "${g[@]}" --name gltf_grid_sun_direct_burley_comp --direct-only --no-image "${BURLEY_COMP[@]}"
  run "${s[@]}" --name gltf_showcase
  run "${s[@]}" --name gltf_showcase_direct --direct-only
  run "${s[@]}" --name gltf_showcase_direct_burley_comp --direct-only --no-image "${BURLEY_COMP[@]}"
}
# Shadows and a ground (issue 25, item 4): the dragon under one sun and the material grid under
# one spot, both casting onto a shadow-catching ground (ours `ground = "shadow"`, Cycles' shadow
# catcher on the same plane), nothing else lighting them; direct light only first (the targets),
# then with GI (Cycles' catcher plane still bounces light onto the objects; ours does not).
shadow_rows() {
  local dr=(assets/scenes/sun_ground_dragon.toml --width "$SIZE" --height "$SIZE")
  local gr=(assets/scenes/spot_ground_grid.toml --width "$SIZE" --height "$SIZE")
  run "${dr[@]}" --name shadow_dragon_sun_direct --direct-only
  run "${gr[@]}" --name shadow_grid_spot_direct --direct-only
  run "${gr[@]}" --name shadow_grid_spot_direct_burley_comp --direct-only --no-image "${BURLEY_COMP[@]}"
  run "${dr[@]}" --name shadow_dragon_sun
  run "${gr[@]}" --name shadow_grid_spot
}
# Ambient occlusion (issue 25, items 2 and 4): the dragon under the courtyard map with ours'
# screen-space AO (`[settings] ao = "ssao"`) and with per-vertex AO traced in OpenCL
# (`render --vertex-ao 64`), against the same cached Cycles renders as dragon_env.
ao_rows() {
  local d=(assets/env/dragon_env.toml --compensation both --width "$SIZE" --height "$SIZE")
  [ "$SCENES" = all ] || run "${d[@]}" --name dragon_env  # the row without AO, for its FLIP map
  run "${d[@]}" --name dragon_env_ssao --ours 'ao="ssao"'
  run "${d[@]}" --name dragon_env_vertex_ao --no-image --ours-flag=--vertex-ao=64
  run "${d[@]}" --name dragon_env_ssao_vertex_ao --no-image --ours 'ao="ssao"' --ours-flag=--vertex-ao=64
  # Against Cycles without GI (no inter-reflection to brighten the coils), the occlusion alone.
  run "${d[@]}" --name dragon_env_direct_ssao --direct-only --no-image --ours 'ao="ssao"'
  run "${d[@]}" --name dragon_env_direct_vertex_ao --direct-only --no-image --ours-flag=--vertex-ao=64
}
if [ "$SCENES" = ao ]; then
  ao_rows
  # The FLIP map of the SSAO row shows where the rest of the gap is; the grid's cells as the
  # shadows run writes them (flip.py rewrites every per-sphere table between its markers).
  "$PYTHON" tools/cycles/flip.py --work "$WORK" --cells grid_sun_direct,grid_sun_direct_burley_comp,grid_sun_direct_ggx_burley,shadow_dragon_sun_direct,shadow_grid_spot_direct,dragon_env_comp_on,dragon_env_ssao_comp_on
  echo "wrote the AO rows of docs/img/cycles_results.json, their PNGs and the tables in docs/IBL.md"
  exit 0
fi
if [ "$SCENES" = shadows ]; then
  shadow_rows
  # The grid's cells too: flip.py rewrites every per-sphere table between its markers.
  "$PYTHON" tools/cycles/flip.py --work "$WORK" --cells grid_sun_direct,grid_sun_direct_burley_comp,grid_sun_direct_ggx_burley,shadow_dragon_sun_direct,shadow_grid_spot_direct
  "$PYTHON" tools/cycles/shadow_edge.py
  echo "wrote the shadow rows of docs/img/cycles_results.json, their PNGs and the tables in docs/IBL.md"
  exit 0
fi
if [ "$SCENES" = gltf ]; then
  gltf_rows
  "$PYTHON" tools/cycles/flip.py --work "$WORK" --cells grid_sun_direct,grid_sun_direct_burley_comp,grid_sun_direct_ggx_burley
  echo "wrote the glTF rows of docs/img/cycles_results.json, their PNGs and the tables in docs/IBL.md"
  exit 0
fi
grid --name grid_sun
grid --name grid_sun_burley_comp "${BURLEY_COMP[@]}"
grid --name grid_sun_direct --direct-only
grid --name grid_sun_direct_gltf --direct-only --no-image --ours 'metallic_blend="gltf"'
grid --name grid_sun_direct_comp --direct-only --no-image --ours energy_compensation=true
grid --name grid_sun_direct_gltf_comp --direct-only --no-image --ours 'metallic_blend="gltf"' --ours energy_compensation=true
grid --name grid_sun_direct_burley --direct-only --no-image --ours 'diffuse="burley"'
grid --name grid_sun_direct_burley_comp --direct-only "${BURLEY_COMP[@]}"
grid --name grid_sun_direct_ggx --direct-only --no-image --cycles-distribution GGX
grid --name grid_sun_direct_ggx_burley --direct-only --cycles-distribution GGX --ours 'diffuse="burley"'
CELLS=grid_sun_direct,grid_sun_direct_burley_comp,grid_sun_direct_ggx_burley
if [ "$SCENES" = grid ]; then
  "$PYTHON" tools/cycles/flip.py --work "$WORK" --cells "$CELLS"
  echo "wrote the grid rows of docs/img/cycles_results.json, their PNGs and the tables in docs/IBL.md"
  exit 0
fi
run assets/scenes/material_grid.toml --name grid_furnace --environment builtin:uniform --compensation both --width "$SIZE" --height "$SIZE"
run assets/scenes/material_grid.toml --name grid_furnace_gltf --environment builtin:uniform --compensation both --no-image --ours 'metallic_blend="gltf"' --width "$SIZE" --height "$SIZE"
run assets/env/dragon_env.toml --name dragon_env --compensation both --width "$SIZE" --height "$SIZE"
# The same with Cycles' global illumination off (max bounces 0): what GI accounts for.
run assets/scenes/material_grid.toml --name grid_furnace_direct --environment builtin:uniform --compensation both --direct-only --width "$SIZE" --height "$SIZE"
run assets/env/dragon_env.toml --name dragon_env_direct --compensation both --direct-only --width "$SIZE" --height "$SIZE"
gltf_rows
shadow_rows
ao_rows
CELLS=$CELLS,shadow_dragon_sun_direct,shadow_grid_spot_direct,dragon_env_comp_on,dragon_env_ssao_comp_on
test -s docs/img/cycles_results.json || { echo "compare.sh: no results written" >&2; exit 1; }
"$PYTHON" tools/cycles/flip.py --work "$WORK" --cells "$CELLS"
"$PYTHON" tools/cycles/shadow_edge.py
echo "wrote docs/img/cycles_results.json, docs/img/cycles_*.png and the table in docs/IBL.md"
