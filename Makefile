# quadgym: one entry point for newcomers and CI. `make help` lists the targets.
#
# Under CI=true the cargo target directory and the Python virtualenv live in a cache outside the clone
# ($(HOME)/.cache/quadgym), so that later runs on the same machine are incremental. A fresh machine works too,
# only slower.

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := help

ifeq ($(CI),true)
QUADGYM_CACHE ?= $(HOME)/.cache/quadgym
export CARGO_TARGET_DIR ?= $(QUADGYM_CACHE)/target
VENV ?= $(QUADGYM_CACHE)/venv
else
VENV ?= $(CURDIR)/.venv
endif

CARGO ?= cargo
PAPER_OUT ?= runs/paper

.PHONY: help paper test check rust-check bench clean

help: ## List the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-12s %s\n", $$1, $$2}'

paper: ## Main job: the paper benchmark (A and B, all experts, ±2 %/±20 % gains, plant 1.5/1.0/2.0 kg) into runs/paper
	$(CARGO) run --release --locked -p quadgym-baselines --bin quadgym-bench -- \
		--scenario paper-a --scenario paper-b \
		--gain-spread 0.02 --gain-spread 0.2 \
		--mass 1.5 --mass 1.0 --mass 2.0 \
		--out $(PAPER_OUT)

test: check ## Every test and gate (what CI runs)

check: rust-check

rust-check: ## Rust gates: fmt, clippy (pedantic, -D warnings), docs, tests
	$(CARGO) fmt --all --check
	$(CARGO) clippy --locked --workspace --all-targets -- -D warnings
	RUSTDOCFLAGS="-D warnings" $(CARGO) doc --locked --no-deps -p quadgym-env-core -p quadgym-baselines -p quadgym-logs
	$(CARGO) test --locked

bench: ## Criterion benchmarks (figures in the README)
	$(CARGO) bench --locked -p quadgym-env-core --bench step
	$(CARGO) bench --locked -p quadgym-baselines --bench controllers

clean: ## Remove build outputs and runs in the clone
	$(CARGO) clean
	rm -rf runs .venv
