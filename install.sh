#!/usr/bin/env bash
# Set up rollsim on a fresh Debian/Ubuntu machine that has only Python, pip and a compiler:
#   1. the system libraries that off-screen rendering needs (Mesa's OpenGL/EGL/OSMesa, X client libs),
#   2. a virtual environment in .venv with rollsim installed (editable) and its test extra.
# Safe to rerun: installed packages are skipped.
set -euo pipefail
cd "$(dirname "$0")"

APT_PACKAGES="libgl1 libegl1 libegl-mesa0 libgl1-mesa-dri libglx-mesa0 libosmesa6 libglu1-mesa libx11-6 libxext6 libxrender1 libxt6"
missing=""
if command -v dpkg-query >/dev/null 2>&1; then
  for p in $APT_PACKAGES; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
  done
fi
if [ -n "$missing" ]; then
  SUDO=""
  [ "$(id -u)" = 0 ] || SUDO="sudo"
  echo "install.sh: installing system packages for off-screen rendering:$missing"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $missing >/dev/null
fi

PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
log=$(mktemp)
if ! .venv/bin/python -m pip install -q --disable-pip-version-check -e ".[test]" >"$log" 2>&1; then
  cat "$log" >&2; rm -f "$log"; echo "install.sh: pip install failed" >&2; exit 1
fi
rm -f "$log"
.venv/bin/python -c "import rollsim" || { echo "install.sh: rollsim failed to import" >&2; exit 1; }
echo "install.sh: ready (.venv/bin/rollsim)"
