#!/usr/bin/env bash
# The `#[ignore = "needs …"]` tests (hardware CI lacks: an OpenCL GPU, GL/Vulkan memory sharing)
# on the GPU machine, which has no Rust. Two steps:
#
#   HERE:   scripts/device/ignored-tests.sh build
#           builds the test binaries (`cargo test --release --no-run`) of every tests/*.rs that has
#           an ignored test, finds them from cargo's JSON messages and copies them, stripped, into
#           .carry/tests/ (git-excluded), with their list of ignored tests beside them.
#   THERE:  run with carry [".gl", ".carry"] and the command
#           source .gl/prepare.sh; bash scripts/device/ignored-tests.sh run
#           runs each binary with `--ignored --test-threads=1` from the repository root
#           (PBRCL_ROOT points the tests' asset paths there) and writes everything to
#           docs/results/<card>-<date>/ignored-tests.txt (RESULTS_DIR overrides docs/results); exit 1 if any failed.
set -uo pipefail
cd "$(dirname "$0")/../.."
CARRY=${CARRY:-.carry/tests}

build() {
  set -e
  grep -qx '/.carry/' "$(git rev-parse --git-common-dir)/info/exclude" 2>/dev/null \
    || echo '/.carry/' >> "$(git rev-parse --git-common-dir)/info/exclude"
  mapfile -t targets < <(grep -l '#\[ignore' tests/*.rs | xargs -n1 basename | sed 's/\.rs$//')
  ((${#targets[@]})) || { echo "ignored-tests.sh: no tests/*.rs has an #[ignore] test" >&2; exit 1; }
  args=(); for t in "${targets[@]}"; do args+=(--test "$t"); done
  rm -rf "$CARRY"; mkdir -p "$CARRY"
  cargo test --release --no-run --message-format=json "${args[@]}" \
    | python3 -c '
import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["kind"] == ["test"]:
        print(m["target"]["name"], m["executable"])' \
    | while read -r name exe; do
        strip -o "$CARRY/$name" "$exe"
        "$exe" --list --ignored 2>/dev/null | grep ': test$' > "$CARRY/$name.ignored" || true
        echo "$name: $(wc -l < "$CARRY/$name.ignored") ignored test(s), $(du -h "$CARRY/$name" | cut -f1)"
      done
  du -sh "$CARRY"
}

run() {
  card=$(nvidia-smi --query-gpu=name --format=csv,noheader 2>/dev/null | head -1 | tr ' ' '-' | tr -cd 'A-Za-z0-9-')
  dir="${RESULTS_DIR:-docs/results}/${card:-nogpu}-$(date -u +%Y-%m-%d)"
  mkdir -p "$dir"
  log="$dir/ignored-tests.txt"
  export PBRCL_ROOT=$PWD
  fail=0
  {
    echo "# scripts/device/ignored-tests.sh run, $(date -u +%FT%TZ), commit $(git rev-parse --short HEAD 2>/dev/null || echo '?')"
    nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader 2>&1
    for bin in "$CARRY"/*; do
      [[ $bin == *.ignored ]] && continue
      echo "== $(basename "$bin") --ignored"
      "$bin" --ignored --test-threads=1 2>&1 || fail=1
    done
    echo "== overall: $([ $fail = 0 ] && echo ok || echo FAILED)"
  } > "$log" 2>&1
  cat "$log"
  echo "wrote $log"
  grep -q '^== overall: ok' "$log"
}

case "${1:-}" in
  build) build ;;
  run) run ;;
  *) echo "usage: $0 build (here) | run (on the GPU machine, after source .gl/prepare.sh)" >&2; exit 2 ;;
esac
