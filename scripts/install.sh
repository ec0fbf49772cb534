#!/usr/bin/env bash
# Sets up .venv with lap-warp and its pinned packages (idempotent).
# On a machine with an NVIDIA driver, torch comes as a CUDA build; otherwise
# the CPU build. Warp compiles its kernels on first use (cached in ~/.cache/warp).
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip >/dev/null
if ! .venv/bin/python -c "import torch" 2>/dev/null; then
  if command -v nvidia-smi >/dev/null 2>&1; then
    .venv/bin/python -m pip install -q "torch>=2.11,<2.14"
  else
    .venv/bin/python -m pip install -q "torch==2.13.0"
  fi
fi
.venv/bin/python -m pip install -q -e ".[test,export]"
