#!/usr/bin/env bash
# The short GPU-machine run behind the issue 11 / 15 / 16 figures, for a session with little device
# time: the #[ignore]d tests (scripts/device/ignored-tests.sh run), issue 11's two whole-process
# targets and a stage table (bench e2e), issue 16's render-speed table (bench frame, 1.75M and 7M,
# sorted and shuffled), and the interop probe's bit-exact GL-buffer check. Writes under $RES
# (default results/targets); the full versions are e2e.sh, frame_render.sh and interop.sh.
# Here: cargo build --release; strip -o .carry/pbrcl target/release/pbrcl;
#       scripts/device/ignored-tests.sh build; ../shared/device/fetch-debs.sh
# There: carry [".gl", ".carry", "assets/big/dragon_vrip.ply.gz"], `bash scripts/device/targets.sh`.
set -uo pipefail
source .gl/prepare.sh >/dev/null 2>&1
B=${PBRCL:-.carry/pbrcl}
RES=${RES:-results/targets}
mkdir -p "$RES" /tmp/pbrcl_t
T=/tmp/pbrcl_t
D0=assets/big/dragon_vrip.ply.gz
{
date -u; nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader; nproc
echo "== ignored tests"
RESULTS_DIR=$RES timeout 100 bash scripts/device/ignored-tests.sh run | tail -n 40
echo "== subdivided dragons (PLY)"
time $B mesh subdivide $D0 --levels 1 -o $T/d1.ply; time $B mesh subdivide $D0 --levels 2 -o $T/d2.ply
echo "== stage tables (smooth -n 100 --json, one run each after a warm-up)"
for d in $D0 $T/d1.ply $T/d2.ply; do
  $B smooth $d -n 100 --device gpu --json -o $T/o.ply > /dev/null 2>&1
  $B smooth $d -n 100 --device gpu --json -o $T/o.ply > $RES/stages_$(basename $d).json 2>&1
  python3 -c "import json,sys; j=json.load(open(sys.argv[1])); print(sys.argv[1], {k: round(v,1) for k,v in j['stages'].items()})" $RES/stages_$(basename $d).json
done
echo "== target: smooth -n 100, 1.75M dragon, whole process (≤ 1.0 s)"
timeout 120 $B bench e2e --runs 3 --out $RES/e2e_smooth_1750k --cmd "smooth $T/d1.ply -n 100 --device gpu --json -o $T/o1.ply" | tail -n 8
echo "== target: render --smooth 1, 7M dragon, start to PNG (≤ 2.5 s)"
timeout 150 $B bench e2e --runs 3 --out $RES/e2e_render_7m --cmd "render $T/d2.ply --smooth 1 --device gpu --gl egl -o $T/r.png" | tail -n 8
RUST_LOG=info timeout 60 $B render $T/d2.ply --smooth 1 --device gpu --gl egl -o $T/r2.png 2>&1 | grep -E "stages|smoothed|rendered|actor" | cut -c1-400
echo "== render speed (bench frame, 1080p, smoothing on, ring, auto interop)"
for lv in 1 2; do for sh in "" --shuffle; do
  n=l${lv}${sh:+_shuffled}
  timeout 60 $B bench frame $D0 --subdivide $lv $sh --device gpu --gl egl --width 1920 --height 1080 --frames 150 --warmup 20 --out $RES/frame_$n > $RES/frame_$n.txt 2>&1
  echo "-- $n"; grep -E "backend|GL render|whole frame|fps|draw order|total compute" $RES/frame_$n.txt
done; done
echo "== interop probe, ring, external-memory (bit-exact GL buffers vs kernels alone)"
timeout 60 $B interop-probe $D0 --interop external-memory --layout ring --frames 20 --cycles 500 > $RES/probe_ring.json 2> $RES/probe_ring_err.txt
echo "probe rc=$?"; head -c 1500 $RES/probe_ring.json; echo; tail -n 3 $RES/probe_ring_err.txt
} 2>&1 | tee "$RES/targets_log.txt"
