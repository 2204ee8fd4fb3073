#!/usr/bin/env bash
# Sets up everything on a fresh machine: a virtual environment in .venv holding ua-env
# (editable) with all its extras (GA, RL, rendering, docs, tests).
#
#   bash setup.sh                 # python3 by default; PYTHON=python3.12 bash setup.sh
#
# PyTorch is installed first, pinned, because stable-baselines3 would otherwise pull the
# newest torch, which on Linux is a multi-GB CUDA build. TORCH_SPEC overrides the pin.
set -euo pipefail
cd "$(dirname "$0")"
PYTHON=${PYTHON:-python3}
TORCH_SPEC=${TORCH_SPEC:-torch==2.13.0}

"$PYTHON" -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet "$TORCH_SPEC"
.venv/bin/python -m pip install --quiet -e ".[all]"
echo "ua-env is installed in .venv: activate it with 'source .venv/bin/activate'"
