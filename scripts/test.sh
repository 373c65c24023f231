#!/usr/bin/env bash
# The test command: installs lavapipe when no Vulkan driver is present (and Xvfb for the viewer
# test), then runs every test.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/vulkan.sh
# The viewer test opens a real window on a virtual X server: Xvfb, and xkbcommon-x11 for winit.
# Without them (no package source reachable) the viewer tests skip with a message.
xkb="$( (ldconfig -p 2>/dev/null || true) | grep -c 'libxkbcommon-x11.so.0' || true)"
if ! command -v xvfb-run >/dev/null 2>&1 || [ "${xkb:-0}" = "0" ]; then
  echo "installing xvfb and libxkbcommon-x11-0 for the viewer test" >&2
  if [ "$(id -u)" -eq 0 ]; then SUDO=""; else SUDO="sudo"; fi
  { $SUDO apt-get update && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y xvfb libxkbcommon-x11-0; } \
    || echo "warning: could not install xvfb; the viewer tests will skip" >&2
fi
cargo test --release
