#!/usr/bin/env bash
# Set up stereonav on a fresh Debian/Ubuntu machine: Mesa for headless MuJoCo rendering, then the
# package in a project virtual environment (.venv/ by default).
#
# A venv, because a distribution's own python3 refuses `pip install` into it (PEP 668,
# "externally-managed-environment"); a venv works the same on that python, on pyenv's and as root.
#
#   PYTHON=...         the interpreter the venv is made from (default: python3)
#   STEREONAV_VENV=... where the venv goes (default: .venv in the repository, git-ignored)
set -euo pipefail
cd "$(dirname "$0")/.."

PY=${PYTHON:-python3}
VENV=${STEREONAV_VENV:-.venv}

SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
apt_install() {
  echo "[setup] installing apt packages: $*"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "$@" >/dev/null
}

APT_PACKAGES=(libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6)
missing=()
if command -v dpkg-query >/dev/null; then
  for p in "${APT_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
fi
if [ ${#missing[@]} -gt 0 ]; then
  apt_install "${missing[@]}"
fi
# jemalloc, which the command line runs under where installed: CPU training without glibc's page
# faults on large tensors (docs/training.md, "The memory allocator"). Speed only, so not fatal.
if command -v dpkg-query >/dev/null && ! dpkg-query -W -f='${Status}' libjemalloc2 2>/dev/null | grep -q "install ok installed"; then
  apt_install libjemalloc2 || echo "[setup] note: libjemalloc2 not installed; stereonav runs with the system allocator"
fi

if [ ! -x "$VENV/bin/python" ]; then
  # Debian and Ubuntu ship venv's pip bootstrap (ensurepip) in a separate package
  if ! "$PY" -c "import ensurepip, venv" 2>/dev/null; then
    ver=$("$PY" -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')
    apt_install "python$ver-venv"
  fi
  echo "[setup] creating the virtual environment $VENV (from $("$PY" -c 'import sys; print(sys.executable)'))"
  rm -rf "$VENV"  # a half-made venv from an interrupted run
  "$PY" -m venv "$VENV"
fi
VPY="$VENV/bin/python"

echo "[setup] pip install -e .[dev] into $VENV (torch 2.14.1 / torchvision 0.29.1 are pinned)"
# No filter and no `|| true`: a failing install stops the setup here, with pip's own message.
"$VPY" -m pip install -q --disable-pip-version-check -e ".[dev]"
"$VPY" -c "import stereonav, mujoco, torch; print('[setup] ok: stereonav', stereonav.__version__, '| mujoco', mujoco.__version__, '| torch', torch.__version__)"
echo "[setup] done: run the package through $VENV/bin (e.g. $VENV/bin/stereonav demo), or 'source $VENV/bin/activate' first"
