#!/usr/bin/env bash
# Set up ./.venv with assemblylearn, its test tools, the Ray executor and the real-arm
# extras, and (if missing) OSMesa for offscreen rendering. Safe to run again.
#
#   bash scripts/setup.sh            the locked environment: exact versions with hashes from
#                                    requirements/lock.txt (every figure in docs/results is
#                                    made under it)
#   bash scripts/setup.sh --latest   the newest versions pyproject.toml allows, to take a new
#                                    release in on purpose (run the suite under it, then
#                                    re-lock with scripts/lock.sh)
set -euo pipefail
cd "$(dirname "$0")/.."

mode=locked
case "${1:-}" in
  "") ;;
  --latest) mode=latest ;;
  *) echo "usage: bash scripts/setup.sh [--latest]" >&2; exit 2 ;;
esac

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
pip=(.venv/bin/python -m pip install -q)
"${pip[@]}" --upgrade pip

# BoTorch needs torch: install the one release of requirements/torch.txt first, so that
# nothing else picks a build for us. Without a GPU, the CPU build from PyTorch's CPU wheel
# index (PyPI's Linux wheel is the multi-GB CUDA build); where that index cannot be reached
# within seconds, the configured indexes.
torch=$(grep -E '^torch==' requirements/torch.txt)
want=${torch#torch==}
have=$(.venv/bin/python -c 'import torch; print(torch.__version__.split("+")[0])' 2>/dev/null || true)
if [ "$have" != "$want" ]; then
  if command -v nvidia-smi >/dev/null 2>&1 && nvidia-smi -L >/dev/null 2>&1; then
    "${pip[@]}" "$torch"
  elif ! "${pip[@]}" --timeout 10 --retries 1 --index-url https://download.pytorch.org/whl/cpu "$torch"; then
    echo "PyTorch's CPU index is out of reach: installing torch from the configured indexes" >&2
    "${pip[@]}" "$torch"
  fi
fi

if [ "$mode" = locked ]; then
  if [ "$(uname -s)-$(uname -m)" != Linux-x86_64 ]; then
    echo "requirements/lock.txt is for Linux x86-64; on $(uname -s)-$(uname -m) use: bash scripts/setup.sh --latest" >&2
    exit 2
  fi
  # exactly the lock: every version pinned, every file's hash checked, nothing resolved
  "${pip[@]}" --no-deps --require-hashes -r requirements/lock.txt
  "${pip[@]}" --no-deps --no-build-isolation -e .
else
  # everything at its newest but torch, which stays the build installed above (a newer torch
  # comes in on purpose, through requirements/torch.txt: an eager upgrade would swap the CPU
  # build for PyPI's multi-GB CUDA one)
  keep=$(mktemp)
  .venv/bin/python -c 'import torch; print(f"torch=={torch.__version__}")' > "$keep"
  "${pip[@]}" --upgrade --upgrade-strategy eager --constraint "$keep" -e '.[test,ray,franka]'
  rm -f "$keep"
fi
.venv/bin/python -m pip check >&2 || { echo "the environment's requirements do not fit together" >&2; exit 1; }
.venv/bin/python -m assemblylearn.provenance --versions >&2 || true
