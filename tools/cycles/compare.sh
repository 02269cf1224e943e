#!/usr/bin/env bash
# The Cycles comparison (issue 6): our renders against Blender Cycles (CPU) at the same size, for
# the material grid under one directional light, the material grid in the white furnace, and the
# dragon under the courtyard map (the last two with energy compensation off and on).
# Writes docs/img/cycles_*.png and docs/img/cycles_results.json, then FLIP (tools/cycles/flip.py,
# NVIDIA's flip-evaluator) into the same JSON and the table of docs/IBL.md. Not in CI: at 512²
# about 20 min on 2 cores.
#
#   tools/cycles/compare.sh            # or: make cycles
#   SAMPLES=64 SIZE=128 tools/cycles/compare.sh   (defaults: 256 samples, 512 × 512)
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
cargo build --release --quiet
SAMPLES=${SAMPLES:-256}
SIZE=${SIZE:-512}
rm -f docs/img/cycles_results.json
run() { blender -b --factory-startup -P tools/cycles/compare.py -- "$@" --samples "$SAMPLES" 2>&1 | grep -E "^RESULT|error" || true; }
run assets/scenes/material_grid.toml --name grid_sun --single-light --width "$SIZE" --height "$SIZE"
run assets/scenes/material_grid.toml --name grid_furnace --environment builtin:uniform --compensation both --width "$SIZE" --height "$SIZE"
run assets/env/dragon_env.toml --name dragon_env --compensation both --width "$SIZE" --height "$SIZE"
# The same with Cycles' global illumination off (max bounces 0): what GI accounts for.
run assets/scenes/material_grid.toml --name grid_sun_direct --single-light --direct-only --width "$SIZE" --height "$SIZE"
run assets/scenes/material_grid.toml --name grid_furnace_direct --environment builtin:uniform --compensation both --direct-only --width "$SIZE" --height "$SIZE"
run assets/env/dragon_env.toml --name dragon_env_direct --compensation both --direct-only --width "$SIZE" --height "$SIZE"
test -s docs/img/cycles_results.json || { echo "compare.sh: no results written" >&2; exit 1; }
"$PYTHON" tools/cycles/flip.py
echo "wrote docs/img/cycles_results.json, docs/img/cycles_*.png and the table in docs/IBL.md"
