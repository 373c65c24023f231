#!/usr/bin/env bash
# The main job on the bundled default scene: render assets/bamboo.obj with the cone march.
# Extra arguments go to `hitex render` (e.g. --shadows, --size 1024x1024, -o other.png).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/vulkan.sh
cargo build --release
./target/release/hitex render assets/bamboo.obj -o bamboo.png "$@"
