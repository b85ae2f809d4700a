#!/usr/bin/env bash
# Sets up the environment if needed, then runs the main job: the node on the Panda, fed over DDS
# with a bundled recorded bag, printing a live line and writing everything it published to MCAP.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$ROOT/tools/setup_env.sh"
VENV=${RSR_VENV:-$ROOT/.venv}
cd "$ROOT"
exec "$VENV/bin/reachable-space" demo "$@"
