#!/usr/bin/env bash
# Sets up the environment if needed, then runs the gates and the whole test suite (extra args go
# to pytest). Gates (config in pyproject.toml): ruff on the whole tree, mypy on core/ and app/;
# a finding fails the run (after the tests, so one run reports both).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$ROOT/tools/setup_env.sh"
VENV=${RSR_VENV:-$ROOT/.venv}
cd "$ROOT"
gates=0
echo "[gates] ruff check ." >&2
"$VENV/bin/ruff" check . || gates=1
echo "[gates] mypy (core/, app/)" >&2
"$VENV/bin/mypy" || gates=1
status=0
"$VENV/bin/python" -m pytest -q -rfEs "$@" test || status=$?
if [ "$gates" -ne 0 ]; then
  echo "[gates] FAILED: ruff or mypy reported findings (above)" >&2
  [ "$status" -ne 0 ] || status=1
fi
exit "$status"
