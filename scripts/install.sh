#!/usr/bin/env bash
# Sets up .venv with lap-warp and its pinned packages (idempotent).
# Python 3.11 or 3.12: python3, or the interpreter named by PYTHON
# (PYTHON=python3.12 ./scripts/install.sh).
# On a machine with an NVIDIA driver, torch comes as a CUDA build; otherwise
# the CPU build. Warp compiles its kernels on first use (cached in ~/.cache/warp).
set -euo pipefail
cd "$(dirname "$0")/.."
python="${PYTHON:-python3}"
if ! version=$("$python" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null); then
  echo "error: cannot run '$python'; lap-warp needs Python 3.11 or 3.12 (set PYTHON to one)" >&2
  exit 1
fi
case "$version" in
  3.11|3.12) ;;
  *) echo "error: '$python' is Python $version; lap-warp needs Python 3.11 or 3.12 (set PYTHON to one, e.g. PYTHON=python3.12)" >&2
     exit 1 ;;
esac
if [ -x .venv/bin/python ] && ! .venv/bin/python -c 'import sys; assert sys.version_info[:2] in ((3, 11), (3, 12))' 2>/dev/null; then
  echo "error: .venv holds another Python than 3.11 or 3.12; remove it (rm -r .venv) and run this again" >&2
  exit 1
fi
"$python" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip >/dev/null
if ! .venv/bin/python -c "import torch" 2>/dev/null; then
  if command -v nvidia-smi >/dev/null 2>&1; then
    .venv/bin/python -m pip install -q "torch>=2.11,<2.14"
  else
    .venv/bin/python -m pip install -q "torch==2.13.0"
  fi
fi
.venv/bin/python -m pip install -q -e ".[test,export]"
