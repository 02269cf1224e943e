#!/usr/bin/env bash
# Regenerates every PoCL record the docs quote, in one go (issue 23, `make results`), then
# fills the docs from them (`make figures`). Each record folder gets a README.md with the
# commit, the code it measures, the machine, the date and the exact command, which is what
# tools/figures/figures.py reads to decide whether a figure is stale.
#
#   tools/results/results.sh            all records (release build), into docs/results/pocl/
#   QUICK=1 tools/results/results.sh    the CI subset (≤ 5 min), into $OUT (default a temp
#                                       folder), then compared with the committed records
#                                       within each figure's `noise` (figures.py compare)
#
# Needs: a release build (made here), PoCL, Mesa llvmpipe (scripts/install-deps.sh); the full
# run also the big meshes (scripts/fetch-assets.sh --obj) and the peers' virtualenv
# (bench/peers.sh installs it). Cycles runs only where `blender` is installed.
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
QUICK=${QUICK:-0}
[ "$QUICK" = 0 ] || [ "$QUICK" = 1 ] || { echo "results: QUICK must be 0 or 1, not '$QUICK'" >&2; exit 2; }
if [ "$QUICK" = 1 ]; then
    OUT=${OUT:-$(mktemp -d /tmp/pbrcl-results-quick.XXXXXX)}
else
    OUT=${OUT:-$ROOT}
fi
R=$OUT/docs/results/pocl
mkdir -p "$R"
export PATH="$HOME/.cargo/bin:$PATH"
CARGO=${CARGO:-cargo}
start=$(date +%s)

COMMIT=$(git rev-parse --short=7 HEAD)
DIRTY=$(git status --porcelain --untracked-files=no -- src kernels glsl | head -c1)
[ -z "$DIRTY" ] || echo "results: warning: src/, kernels/ or glsl/ differ from $COMMIT; the records name $COMMIT" >&2
CPU=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ //')
CORES=$(nproc)
POCL=$({ clinfo 2>/dev/null || true; } | grep -o -m1 'PoCL [^ ]*' || true)
POCL=${POCL:-PoCL}
MACHINE="$POCL on $CORES cores of $CPU, Mesa llvmpipe, $(. /etc/os-release && echo "$PRETTY_NAME")"

# provenance DIR MEASURES COMMAND…: the README.md figures.py reads.
provenance() {
    local dir=$1 measures=$2
    shift 2
    mkdir -p "$dir"
    {
        echo "# $(basename "$dir"): written by tools/results/results.sh$([ "$QUICK" = 1 ] && echo ' (QUICK=1)')"
        echo
        echo "- commit: $COMMIT"
        echo "- measures: $measures"
        echo "- machine: $MACHINE"
        echo "- date: $(date -u +%Y-%m-%dT%H:%M:%SZ)"
        for c in "$@"; do echo "- command: \`$c\`"; done
    } >"$dir/README.md"
}

# step NAME: a heading and the time since the start, so a slow step shows.
step() { echo "== [$(($(date +%s) - start)) s] $*"; }

# QUICK reuses `make test`'s dev build (the kernels are PoCL's own compilation either way, and
# the float64 reference has no fast-math, so the accuracy records are the same bits).
# `cargo test --no-run --all-targets` is the very build `make test` made (a plain `cargo build`
# unifies dependency features without the dev-dependencies, so it would build and link again).
if [ "$QUICK" = 1 ]; then
  PROFILE=()
  B=$ROOT/target/debug/pbrcl
  step "build (dev, make test's)"
  $CARGO test --no-run --all-targets --quiet
else
  PROFILE=(--release)
  B=$ROOT/target/release/pbrcl
  step "build (release)"
  $CARGO build --release --quiet
fi

# Tests whose printed values are records: accuracy against the float64 reference, the
# noise/volume predictions, the user kernels. --test-threads=1 keeps their output in order.
test_record() {
    local name=$1 file=$2
    step "cargo test ${PROFILE[*]} --test $name"
    $CARGO test "${PROFILE[@]}" --quiet --test "$name" -- --nocapture --test-threads=1 >"$file" 2>&1 \
        || { tail -30 "$file" >&2; echo "results: $name failed (full output in $file)" >&2; exit 1; }
}
mkdir -p "$R/tests" "$R/user-kernels"
test_record kernels_vs_reference "$R/tests/kernels_vs_reference.txt"
provenance "$R/tests" "kernels/ src/compute/ src/mesh/ src/stability/" \
    "cargo test ${PROFILE[*]} --test kernels_vs_reference -- --nocapture --test-threads=1"
test_record user_kernels "$R/user-kernels/accuracy.txt"
provenance "$R/user-kernels" "kernels/examples/ kernels/pbrcl_user.h src/compute/user/" \
    "cargo test ${PROFILE[*]} --test user_kernels -- --nocapture --test-threads=1"
# Issue 22's examples: Gauss–Bonnet sums, feature-preserving smoothing on the noisy cube.
mkdir -p "$R/user-examples"
test_record user_examples "$R/user-examples/examples.txt"
provenance "$R/user-examples" "kernels/examples/ kernels/laplacian.cl src/compute/ src/mesh/generate.rs src/mesh/reference.rs" \
    "cargo test ${PROFILE[*]} --test user_examples -- --nocapture --test-threads=1"

# The §6.1 frame table on the 23k dragon (committed asset): quick enough for CI.
step "bench frame, dragon 23k"
mkdir -p "$R/frame-23k"
F23="frame assets/dragon_23k.obj --device pocl --interop mapped --frames 30 --warmup 5 --width 640 --height 360"
$B bench $F23 --out "$R/frame-23k" >"$R/frame-23k/frame.txt.tmp" && mv "$R/frame-23k/frame.txt.tmp" "$R/frame-23k/frame.txt"
provenance "$R/frame-23k" "kernels/ glsl/ src/compute/ src/interop/ src/render/ src/engine/ src/bench/" "pbrcl bench $F23 --out docs/results/pocl/frame-23k"

if [ "$QUICK" = 1 ]; then
    step "compare with the committed records"
    python3 tools/figures/figures.py compare --fresh "$OUT"
    step "QUICK done in $(($(date +%s) - start)) s (records in $OUT)"
    exit 0
fi

mkdir -p "$R/smoothing-quality" "$R/edge-cases"
test_record smoothing_quality "$R/smoothing-quality/smoothing_quality.txt"
provenance "$R/smoothing-quality" "kernels/ src/compute/ src/stability/" "cargo test ${PROFILE[*]} --test smoothing_quality -- --nocapture --test-threads=1"
test_record edge_cases "$R/edge-cases/edge_cases.txt"
provenance "$R/edge-cases" "kernels/ src/compute/ src/mesh/" "cargo test ${PROFILE[*]} --test edge_cases -- --nocapture --test-threads=1"
mkdir -p "$R/render-tests"
test_record render_ibl "$R/render-tests/render_ibl.txt"
test_record render_direct_options "$R/render-tests/render_direct_options.txt"
provenance "$R/render-tests" "glsl/ src/render/ src/platform/" "cargo test ${PROFILE[*]} --test render_ibl -- --nocapture --test-threads=1" "cargo test ${PROFILE[*]} --test render_direct_options -- --nocapture --test-threads=1"

# Screen-space AO's cost (issue 25): the default scene with the 23k dragon at 1080p, `--ao ssao`:
# the AO passes' ms beside the shadow pass and the frame.
step "bench frame, dragon 23k, 1080p, ssao"
mkdir -p "$R/ssao-frame"
FAO="frame assets/dragon_23k.obj --device pocl --interop mapped --frames 10 --warmup 2 --width 1920 --height 1080 --ao ssao"
$B bench $FAO --out "$R/ssao-frame" >"$R/ssao-frame/frame.txt.tmp" && mv "$R/ssao-frame/frame.txt.tmp" "$R/ssao-frame/frame.txt"
provenance "$R/ssao-frame" "glsl/ src/render/ src/bench/" "pbrcl bench $FAO --out docs/results/pocl/ssao-frame"

BIG=assets/big/dragon_vrip.ply.gz
[ -f "$BIG" ] || { echo "results: $BIG missing: run scripts/fetch-assets.sh --obj first" >&2; exit 1; }

step "§6.1 frame table, 437k dragon, mapped and host-copy"
for be in mapped host-copy; do
    cmd="frame $BIG --device pocl --interop $be --frames 30 --warmup 5 --width 1920 --height 1080"
    $B bench $cmd --out "$R/frame/$be" >"$R/frame/$be.txt"
done
provenance "$R/frame" "kernels/ glsl/ src/compute/ src/interop/ src/render/ src/engine/ src/bench/" \
    "pbrcl bench frame $BIG --device pocl --interop mapped|host-copy --frames 30 --warmup 5 --width 1920 --height 1080 --out docs/results/pocl/frame/{mapped,host-copy}"

step "variants, ladder, memory"
$B bench variants sphere:8 --device pocl --out "$R/variants" >"$R/variants.txt"
provenance "$R/variants" "kernels/ src/compute/ src/bench/ src/mesh/" "pbrcl bench variants sphere:8 --device pocl --out docs/results/pocl/variants"
$B bench ladder --device pocl --repeat 10 --out "$R/ladder" >"$R/ladder.txt"
provenance "$R/ladder" "kernels/ src/compute/ src/bench/ src/mesh/" "pbrcl bench ladder --device pocl --repeat 10 --out docs/results/pocl/ladder"
$B bench memory --device pocl --out "$R/memory" >"$R/memory.txt"
provenance "$R/memory" "src/mesh/ src/compute/ src/bench/" "pbrcl bench memory --device pocl --out docs/results/pocl/memory"

step "stability grid"
mkdir -p "$R/stability"
$B stability --grid --chart "$R/stability/stability_grid" --json "$R/stability/grid.json" >"$R/stability/grid.txt"
provenance "$R/stability" "src/stability/ src/compute/ kernels/" "pbrcl stability --grid --chart docs/results/pocl/stability/stability_grid --json docs/results/pocl/stability/grid.json"

step "issue 22 targets: compute against smooth (437k, 100 frames), masked smoothing"
mkdir -p "$R/user-targets"
python3 tools/results/user_targets.py --pbrcl "$B" --mesh "$BIG" --runs 3 --out "$R/user-targets" >/dev/null
provenance "$R/user-targets" "src/ kernels/" \
    "python3 tools/results/user_targets.py --pbrcl target/release/pbrcl --mesh $BIG --runs 3 --out docs/results/pocl/user-targets"

step "peers, kernel against kernel"
bench/peers.sh --out "$R/peers" >"$R/peers/peers.txt"
provenance "$R/peers" "kernels/ src/compute/" "bench/peers.sh --out docs/results/pocl/peers"

step "peers, whole process (trimesh), 437k dragon and 655k sphere, 100 and 10 iterations"
mkdir -p "$R/e2e" /tmp/pbrcl-e2e
[ -f /tmp/pbrcl-e2e/dragon437k.obj ] || $B mesh convert "$BIG" -o /tmp/pbrcl-e2e/dragon437k.obj
[ -f /tmp/pbrcl-e2e/sphere655k.obj ] || $B mesh generate noisy-sphere --level 8 -o /tmp/pbrcl-e2e/sphere655k.obj
for m in dragon437k sphere655k; do
    for n in 100 10; do
        PEERS=trimesh bench/peers.sh /tmp/pbrcl-e2e/$m.obj --e2e --only trimesh --runs 3 --iterations $n \
            --out "$R/e2e/${m}_n$n" >"$R/e2e/${m}_n$n.txt"
    done
    $B smooth /tmp/pbrcl-e2e/$m.obj -n 100 --json -o /tmp/pbrcl-e2e/o_$m.obj >"$R/e2e/${m}_n100_stages.json"
done
provenance "$R/e2e" "src/ kernels/" \
    "PEERS=trimesh bench/peers.sh MESH.obj --e2e --only trimesh --runs 3 --iterations N --out docs/results/pocl/e2e/MESH_nN (MESH dragon437k, sphere655k; N 100, 10)" \
    "pbrcl smooth MESH.obj -n 100 --json -o OUT.obj > docs/results/pocl/e2e/MESH_n100_stages.json"

if command -v blender >/dev/null; then
    step "Blender Cycles (minutes; its renders are cached)"
    SAMPLES=128 tools/cycles/compare.sh
else
    step "Cycles skipped: no blender here (Debian package blender)"
fi

step "make figures"
python3 tools/figures/figures.py fill
step "done in $(($(date +%s) - start)) s"
