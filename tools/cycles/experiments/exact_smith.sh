#!/usr/bin/env bash
# Experiment (issue 15 item 7): is what remains between ours and Cycles, once the diffuse is
# Burley's, the Schlick-GGX G of the thesis (eq. 4.8, k = α/2)? Applies exact_smith.patch
# (Walter et al. 2007's exact separable Smith-GGX G, as Cycles' GGX; the DFG table follows,
# since it integrates the same G_Smith), builds, compares against the cached Cycles renders of
# the grid without GI (single-scatter GGX and Multiscatter GGX), writes
# docs/img/cycles_experiment_exact_smith.json, and restores glsl/brdf.glsl on exit.
# Needs the cache: SCENES=grid SAMPLES=128 tools/cycles/compare.sh first. About 2 min.
set -euo pipefail
cd "$(dirname "$0")/../../.."
P=tools/cycles/experiments/exact_smith.patch
git diff --quiet -- glsl/brdf.glsl || { echo "exact_smith.sh: glsl/brdf.glsl has local changes; commit or stash them" >&2; exit 2; }
git apply "$P"
trap 'git apply -R "$P"; cargo build --quiet' EXIT
cargo build --quiet
W=$(mktemp -d)
run() { blender -b --factory-startup -P tools/cycles/compare.py -- assets/scenes/material_grid.toml --single-light --direct-only --width 512 --height 512 --samples 128 --pbrcl target/debug/pbrcl --cached-only --no-image --out "$W" --work "$W" "$@" 2>&1 | grep -E "error|fix" || true; }
run --name grid_sun_direct_ggx_burley_exact_smith --cycles-distribution GGX --ours 'diffuse="burley"'
run --name grid_sun_direct_burley_comp_exact_smith --ours 'diffuse="burley"' --ours energy_compensation=true
python3 tools/cycles/flip.py --work "$W" --results "$W/cycles_results.json" --doc ""
cp "$W/cycles_results.json" docs/img/cycles_experiment_exact_smith.json
echo "wrote docs/img/cycles_experiment_exact_smith.json"
