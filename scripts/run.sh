#!/usr/bin/env bash
# The main job on the bundled default scene (assets/bamboo.obj). Extra arguments go to hitex.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/vulkan.sh
cargo build --release
./target/release/hitex stats assets/bamboo.obj "$@"
