#!/usr/bin/env bash
# The tests without ROS (core, app, the polytope CLI, the layer rules) under Python 3.12, the
# Jazzy platform's Python (Ubuntu 24.04); sets up .venv312 first (tools/setup_env_py312.sh).
# Extra arguments go to pytest. CI runs it after tools/run_tests.sh (.ci/run).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$ROOT/tools/setup_env_py312.sh"
VENV=${RSR_VENV312:-$ROOT/.venv312}
cd "$ROOT"
exec "$VENV/bin/python" -m pytest -q -rfEs -p no:cacheprovider "$@" \
  test/test_core_*.py test/test_lp_backends.py test/test_app_*.py test/test_layers.py
