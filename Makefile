# The README's two commands: `make run` (the main job) and `make test` (all tests).
# Each installs the system packages it needs first (scripts/install-deps.sh).
SHELL := /bin/bash
export PATH := $(HOME)/.cargo/bin:$(PATH)
CARGO ?= cargo

.PHONY: deps run test bench lint cycles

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
