#!/usr/bin/env bash
# The test command: installs lavapipe when no Vulkan driver is present, then runs every test.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/vulkan.sh
cargo test --release
