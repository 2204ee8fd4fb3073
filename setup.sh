#!/usr/bin/env bash
# Sets up a fresh machine: a virtual environment in .venv holding ua-env (editable) with
# all its extras (GA, RL, rendering, docs, tests), then compiles the numba kernels once
# (cached on disk for every later process). `make test` calls it when .venv is missing or
# older than pyproject.toml.
#
#   bash setup.sh                 # python3 by default; PYTHON=python3.12 bash setup.sh
#   bash setup.sh ga              # only what the GA needs: the core and the `ga` extra
#
# `make run` calls `bash setup.sh ga`: the paper's GA needs neither PyTorch nor the test
# and documentation tools, and compiles its own kernels (ua-train-ga warms the families it
# runs), so its set-up installs those alone and compiles nothing. A later full set-up
# (`make test`) adds the rest to the same .venv.
#
# PyTorch is installed first, pinned, as its CPU build: stable-baselines3 would otherwise
# pull the newest torch, which on Linux is a multi-GB CUDA build. setup.sh asks pip what
# the configured index would install for TORCH_SPEC (a dry run); if that is a CUDA build
# (a "+cu" version or nvidia-* dependencies), it installs from PyTorch's CPU wheel index
# instead. Overrides:
#   TORCH_SPEC=torch==2.13.0                        the requirement (default)
#   TORCH_INDEX_URL=URL                             install torch from this index, no dry
#                   run (e.g. a mirror, or one of PyTorch's CUDA indexes for a GPU build)
#   TORCH_INDEX_URL=configured                      trust pip's configuration as it is
set -euo pipefail
cd "$(dirname "$0")"
PYTHON=${PYTHON:-python3}
TORCH_SPEC=${TORCH_SPEC:-torch==2.13.0}
TORCH_INDEX_URL=${TORCH_INDEX_URL:-}
CPU_INDEX=https://download.pytorch.org/whl/cpu
EXTRAS=${1:-all}
case $EXTRAS in
    all) STAMPS=(.venv/.ua-env-setup .venv/.ua-env-setup-ga) ;;  # all includes the GA's
    ga) STAMPS=(.venv/.ua-env-setup-ga) ;;
    *) echo "setup.sh: unknown set-up '$EXTRAS': give 'ga' or nothing (everything)" >&2
       exit 2 ;;
esac

rm -f "${STAMPS[@]}"  # a set-up that stops half-way is redone by the next `make`
"$PYTHON" -m venv .venv
PIP=(.venv/bin/python -m pip)
"${PIP[@]}" install --quiet --upgrade pip

if [[ "$EXTRAS" == ga ]]; then
    "${PIP[@]}" install --quiet -e ".[ga]"
    touch "${STAMPS[@]}"
    echo "ua-env (core and the ga extra) is installed in .venv: activate it with" \
        "'source .venv/bin/activate'; \`make test\` (or bash setup.sh) installs the rest"
    exit 0
fi

# Prints "cuda" if installing $TORCH_SPEC from the configured index would bring a CUDA
# build, "cpu" if not, "unknown" if the dry run itself failed (no network, no such
# version). The dry run resolves torch alone (--no-deps, so it fetches one wheel's
# metadata): a CUDA build is one whose version says "+cu..." or whose dependencies on this
# platform include nvidia-* or cuda-* packages.
torch_build_on_configured_index() {
    local report
    report=$(mktemp)
    if ! "${PIP[@]}" install --quiet --dry-run --no-deps --ignore-installed \
        --report "$report" "$TORCH_SPEC" >/dev/null 2>&1; then
        rm -f "$report"
        echo unknown
        return
    fi
    .venv/bin/python - "$report" <<'EOF'
import json, sys
from pip._vendor.packaging.requirements import Requirement

(torch,) = json.load(open(sys.argv[1]))["install"]
needs = [Requirement(line) for line in torch["metadata"].get("requires_dist", [])]
cuda_needs = [
    r for r in needs
    if r.name.lower().startswith(("nvidia-", "cuda-"))
    and (r.marker is None or r.marker.evaluate({"extra": ""}))
]
print("cuda" if cuda_needs or "+cu" in torch["metadata"]["version"] else "cpu")
EOF
    rm -f "$report"
}

if [[ -z "$TORCH_INDEX_URL" ]]; then
    case $(torch_build_on_configured_index) in
        cpu) TORCH_INDEX_URL=configured ;;
        cuda)
            echo "setup.sh: the configured index offers a CUDA build of $TORCH_SPEC;" \
                "installing the CPU build from $CPU_INDEX (TORCH_INDEX_URL overrides)"
            TORCH_INDEX_URL=$CPU_INDEX ;;
        *)
            echo "setup.sh: could not ask pip which build of $TORCH_SPEC it would install;" \
                "trying the CPU build from $CPU_INDEX (TORCH_INDEX_URL overrides)"
            TORCH_INDEX_URL=$CPU_INDEX ;;
    esac
fi
if [[ "$TORCH_INDEX_URL" == configured ]]; then
    "${PIP[@]}" install --quiet "$TORCH_SPEC"
else
    "${PIP[@]}" install --quiet --index-url "$TORCH_INDEX_URL" "$TORCH_SPEC"
fi
"${PIP[@]}" install --quiet -e ".[all]"
.venv/bin/python -c "import torch; print(f'torch {torch.__version__}, CUDA: {torch.version.cuda}')"

# Compile the kernels now rather than in the first command (one line per kernel family).
.venv/bin/python -m ua_env.warmup
touch "${STAMPS[@]}"
echo "ua-env is installed in .venv: activate it with 'source .venv/bin/activate'"
