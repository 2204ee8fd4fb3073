# Two commands on a fresh machine:
#
#   make run     # set up .venv on first use, compile the kernels, run the paper's GA
#   make test    # set up .venv on first use, run the test suite
#
# Set-up (setup.sh) runs again whenever pyproject.toml or setup.sh is newer than the last
# finished set-up (a stamp file, written by setup.sh at its end): `make run` needs only the
# core and the `ga` extra (bash setup.sh ga, stamp .venv/.ua-env-setup-ga), every other
# target everything (bash setup.sh, stamp .venv/.ua-env-setup; it writes both stamps).
# PYTHON, TORCH_SPEC and TORCH_INDEX_URL are passed on to setup.sh (see README.md).
# Extra arguments: make run ARGS="--seed 3", make test ARGS="-m 'not slow'".

VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.ua-env-setup
GA_STAMP := $(VENV)/.ua-env-setup-ga
ARGS   ?=
# Headless unless the environment says otherwise: pygame and matplotlib draw off-screen
# (the tests render, the GA writes its figures to files).
export SDL_VIDEODRIVER ?= dummy
export MPLBACKEND ?= Agg

.PHONY: help setup run kernels test lint docs bench clean
.DEFAULT_GOAL := help

help:
	@echo "make run      set up .venv if needed, compile the kernels, run the paper's GA (ua-train-ga --force)"
	@echo "make test     set up .venv if needed, run the tests (pytest -n 2)"
	@echo "make kernels  compile every numba kernel family now (python -m ua_env.warmup)"
	@echo "make docs     build the Sphinx site into docs/_build/html"
	@echo "make lint     ruff check ."
	@echo "make bench    the env and batch benchmarks"
	@echo "make clean    remove built docs and tool caches (keeps .venv and runs/)"

$(STAMP): pyproject.toml setup.sh
	bash setup.sh

$(GA_STAMP): pyproject.toml setup.sh
	bash setup.sh ga

setup: $(STAMP)

# --force: `make run` is the request to run the experiment again, so it replaces the last
# run's folder (runs/ga-paper-seed0); ua-train-ga alone refuses to (docs/training.md).
run: $(GA_STAMP)
	$(VENV)/bin/ua-train-ga --force $(ARGS)

kernels: $(STAMP)
	$(PY) -m ua_env.warmup

test: $(STAMP)
	$(PY) -m pytest -n 2 $(ARGS)

lint: $(STAMP)
	$(VENV)/bin/ruff check .

docs: $(STAMP)
	$(PY) -m sphinx -W --keep-going -q -b html docs docs/_build/html
	@echo "docs built: docs/_build/html/index.html"

bench: $(STAMP)
	$(PY) benchmarks/bench_env.py
	$(PY) benchmarks/bench_batch.py

clean:
	rm -rf docs/_build .pytest_cache .ruff_cache build dist *.egg-info
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +
