#!/usr/bin/env bash
# Set up ./.venv with assemblylearn, its test tools and, if missing, OSMesa for
# offscreen rendering. Safe to run again: it only installs what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! ldconfig -p 2>/dev/null | grep -q 'libOSMesa\.so'; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "installing libosmesa6 (offscreen rendering without a GPU)" >&2
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libosmesa6 >/dev/null
  else
    echo "note: OSMesa (Debian: libosmesa6) is missing; --video and its test need it" >&2
  fi
fi

[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
# BoTorch needs torch: install it first (2.13.0 is what this project is tested with), so
# resolving the project's dependencies does not pick a build for us. Without a GPU, the CPU
# build from PyTorch's CPU wheel index (PyPI's Linux wheel is the multi-GB CUDA build);
# where that index cannot be reached within seconds, the configured indexes.
if ! .venv/bin/python -c 'import torch' 2>/dev/null; then
  if command -v nvidia-smi >/dev/null 2>&1 && nvidia-smi -L >/dev/null 2>&1; then
    .venv/bin/python -m pip install -q 'torch==2.13.0'
  elif ! .venv/bin/python -m pip install -q --timeout 10 --retries 1 \
      --index-url https://download.pytorch.org/whl/cpu 'torch==2.13.0'; then
    echo "PyTorch's CPU index is out of reach: installing torch from the configured indexes" >&2
    .venv/bin/python -m pip install -q 'torch==2.13.0'
  fi
fi
.venv/bin/python -m pip install -q -e '.[test,ray,franka]'
