#!/usr/bin/env bash
# Install everything ballwalk-sim needs on a fresh Debian machine (run as root or with sudo):
# the GL libraries for offscreen rendering (EGL/OSMesa), ffmpeg for video, Chromium for the
# report test, then the package with its test extras.
set -euo pipefail
cd "$(dirname "$0")/.."
SUDO=""
if [ "$(id -u)" != "0" ]; then SUDO="sudo"; fi
if command -v apt-get >/dev/null 2>&1; then
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends \
    libegl1 libgl1 libgl1-mesa-dri libglx-mesa0 libosmesa6 libglu1-mesa \
    ffmpeg chromium >/dev/null
fi
python3 -m pip install -q --upgrade pip
python3 -m pip install -q -e ".[test]"
