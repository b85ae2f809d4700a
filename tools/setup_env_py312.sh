#!/usr/bin/env bash
# A second environment for the tests without ROS under Python 3.12 (the Jazzy platform's Python).
#
#   tools/setup_env_py312.sh            create/update .venv312 (seconds when nothing changed)
#   tools/setup_env_py312.sh --relock   re-resolve tools/requirements-py312.in into the lock
#
# Installs tools/requirements-py312.lock (numpy, scipy, Pinocchio, the LP backends, pytest, ...;
# no ROS: the ROS wheels are cp311 only) and this package editable (builds the native modules).
# Python 3.12: PYTHON312, else python3.12 on PATH, else pyenv's newest 3.12.
# Environment: RSR_VENV312 (default <repo>/.venv312).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
VENV=${RSR_VENV312:-$ROOT/.venv312}
STAMP=$VENV/.stamp
LOCK=$ROOT/tools/requirements-py312.lock
log() { printf '[setup-py312] %s\n' "$*" >&2; }

pick_python() {
  local cand root
  root=$(pyenv root 2>/dev/null || echo "$HOME/.pyenv")
  for cand in "${PYTHON312:-}" python3.12 $(ls -d "$root"/versions/3.12*/bin/python3.12 2>/dev/null | sort -V -r); do
    [ -n "$cand" ] || continue
    if command -v "$cand" >/dev/null 2>&1 &&
       "$cand" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 12))' 2>/dev/null; then
      echo "$cand"; return 0
    fi
  done
  log "error: Python 3.12 not found (install it, e.g. pyenv install 3.12, or set PYTHON312)"
  return 1
}

if [ ! -x "$VENV/bin/python" ]; then
  py=$(pick_python)
  log "creating $VENV with $py"
  "$py" -m venv "$VENV"
fi
if [ "${1:-}" = "--relock" ]; then
  log "re-resolving tools/requirements-py312.in (versions of tools/requirements.lock where shared)"
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r "$ROOT/tools/requirements-py312.in" \
    -c <(grep -v '^#' "$ROOT/tools/requirements.lock" | grep -v '^setuptools==')
  { echo "# Pinned closure of tools/requirements-py312.in, written by tools/setup_env_py312.sh --relock. Python 3.12."
    "$VENV/bin/python" -m pip freeze --exclude-editable | grep -iv '^reachable.space' ; } > "$LOCK"
fi
h=$({ cat "$LOCK" "$ROOT/setup.py" "$ROOT"/reachable_space_ros/core/*.c "$ROOT"/reachable_space_ros/core/*.cpp "$ROOT"/reachable_space_ros/core/*.h; } | sha256sum | cut -c1-16)
if [ ! -f "$STAMP" ] || [ "$(cat "$STAMP")" != "$h" ]; then
  log "installing tools/requirements-py312.lock and the package (editable)"
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r "$LOCK"
  (cd "$ROOT" && "$VENV/bin/python" -m pip install -q --disable-pip-version-check \
    --no-deps --no-build-isolation --config-settings editable_mode=compat -e .)
  echo "$h" > "$STAMP"
fi
log "ready: $VENV"
