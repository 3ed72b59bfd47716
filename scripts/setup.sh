#!/usr/bin/env bash
# Set up stereonav on a fresh Debian/Ubuntu machine: Mesa for headless MuJoCo rendering, then the package.
set -euo pipefail
cd "$(dirname "$0")/.."

APT_PACKAGES=(libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6)
missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "[setup] installing apt packages: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi

PY=${PYTHON:-python3}
echo "[setup] pip install -e .[dev] (torch 2.14.1 / torchvision 0.29.1 are pinned)"
$PY -m pip install -q --disable-pip-version-check -e ".[dev]" 2>&1 | grep -v "Running pip as the 'root' user" || true
$PY -c "import stereonav, mujoco, torch; print('[setup] ok: stereonav', stereonav.__version__, '| mujoco', mujoco.__version__, '| torch', torch.__version__)"
