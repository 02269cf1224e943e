# The README's two commands: `make run` (the main job) and `make test` (all tests).
# Each installs the system packages it needs first (scripts/install-deps.sh).
SHELL := /bin/bash
export PATH := $(HOME)/.cargo/bin:$(PATH)
CARGO ?= cargo

.PHONY: deps run test bench lint cycles figures figures-check goldens results

deps:
	@scripts/install-deps.sh

## The main job on the embedded default scene.
run: deps
	$(CARGO) run --release -- render --smooth 50 -o pbrcl.png

## Every test (unit, integration, CLI) on PoCL + Mesa llvmpipe.
test: deps
	$(CARGO) test --all-targets 2>&1

## Kernel benchmarks (not tests).
bench: deps
	$(CARGO) run --release -- bench kernels

## Our renders against Blender Cycles (issue 6; minutes on the CPU, not in CI).
cycles:
	tools/cycles/compare.sh

## Formatting and clippy with warnings as errors (.ci/run runs it before the tests).
lint: deps
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --all-targets -- -D warnings

## Fill every `<!-- fig:ID -->VALUE<!-- /fig -->` in README.md and docs/*.md from its record
## (docs/figures.toml says which record and how; tools/figures/figures.py).
figures:
	python3 tools/figures/figures.py fill

## Fail when a figure differs from its record, has none, is stale without saying so, or a
## number with a unit is typed outside a marker; the checker's own tests first.
figures-check:
	python3 -m unittest discover -s tools/figures -p 'test_*.py' 2>&1
	python3 tools/figures/figures.py check

## The only way golden images change: the golden tests run as always (a changed image still
## fails them) and, under PBRCL_GOLDEN_OUT, also write what they rendered; those renders then
## replace tests/golden/*.png. Review `git diff --stat tests/golden` before committing.
GOLDEN_TESTS := --test render_golden --test render_shadows --test render_gltf --test render_ibl --test user_kernels_render --test user_kernels_smoothing --test render_vertex_ao --test render_ssao
goldens: deps
	rm -rf target/goldens
	$(CARGO) test --no-run $(GOLDEN_TESTS)
	-PBRCL_GOLDEN_OUT=$(CURDIR)/target/goldens $(CARGO) test $(GOLDEN_TESTS) -- --test-threads=1
	@ls target/goldens/*.png >/dev/null 2>&1 || { echo "goldens: no test wrote an image"; exit 1; }
	@for f in target/goldens/*.png; do g=tests/golden/$$(basename $$f); \
	  if cmp -s $$f $$g; then echo "unchanged $$g"; else cp $$f $$g; echo "wrote $$g"; fi; done

## Every PoCL record the docs quote, regenerated at this commit, then `make figures`
## (tools/results/results.sh; ≈ 30 min on 2 cores without Cycles). `make results QUICK=1`:
## the CI subset (≤ 5 min) into a temp folder, compared with the committed records.
results: deps
	QUICK=$(or $(QUICK),0) tools/results/results.sh
