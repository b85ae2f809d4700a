#!/usr/bin/env bash
# One setup step: a project virtual environment that is also a ROS 2 Jazzy prefix.
#
#   tools/setup_env.sh            create/update .venv (idempotent; seconds when nothing changed)
#   tools/setup_env.sh --relock   re-resolve tools/requirements.in and rewrite tools/requirements.lock
#
# Steps, each skipped when its inputs did not change (hash stamps in .venv/.stamps/):
#   1. python3.11 -m venv .venv, pip install -r tools/requirements.lock (pinned closure)
#   2. build reachable_space_msgs with CMake into the venv prefix (messages importable, no sourcing)
#   3. pip install -e . (builds the native modules) and lay out the ROS prefix files `ros2 run` expects:
#      lib/reachable_space_ros/<executables>, share/reachable_space_ros/, the ament index marker.
# Environment: RSR_VENV (default <repo>/.venv), PYTHON (default python3.11, else python3).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
VENV=${RSR_VENV:-$ROOT/.venv}
STAMPS=$VENV/.stamps
log() { printf '[setup] %s\n' "$*" >&2; }

pick_python() {
  local cand
  for cand in "${PYTHON:-}" python3.11 python3; do
    [ -n "$cand" ] || continue
    if command -v "$cand" >/dev/null 2>&1 &&
       "$cand" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
      echo "$cand"; return 0
    fi
  done
  log "error: Python 3.11 is required (the ROS 2 Jazzy wheels are cp311); set PYTHON=/path/to/python3.11"
  return 1
}

hash_of() { { for f in "$@"; do [ -f "$f" ] && { echo "$f"; cat "$f"; }; done; true; } | sha256sum | cut -c1-16; }
stamp_ok() { [ -f "$STAMPS/$1" ] && [ "$(cat "$STAMPS/$1")" = "$2" ]; }
stamp_set() { mkdir -p "$STAMPS"; echo "$2" > "$STAMPS/$1"; }

write_lock() {
  # Only real pip distributions: the ROS wheels also ship egg-info metadata of their Python
  # packages (e.g. "actionlib_msgs"), which are not installable names on the index.
  "$VENV/bin/python" - <<'EOF' > "$ROOT/tools/requirements.lock"
import importlib.metadata as md
pins = {}
for d in md.distributions():
    if d.read_text("INSTALLER") is None:
        continue
    name = d.metadata["Name"]
    if name.lower().replace("_", "-").startswith("reachable-space"):
        continue
    pins[name.lower()] = f"{name}=={d.version}"
print("# Pinned closure of tools/requirements.in, written by tools/setup_env.sh --relock. Python 3.11.")
print("\n".join(pins[k] for k in sorted(pins)))
EOF
}

step_venv() {
  local py h
  py=$(pick_python)
  if [ ! -x "$VENV/bin/python" ]; then
    log "creating $VENV"
    "$py" -m venv "$VENV"
  fi
  if [ "${1:-}" = "--relock" ]; then
    log "re-resolving tools/requirements.in"
    "$VENV/bin/python" -m pip install -q --upgrade -r "$ROOT/tools/requirements.in"
    write_lock
  fi
  h=$(hash_of "$ROOT/tools/requirements.lock")
  if ! stamp_ok deps "$h"; then
    log "installing pinned dependencies (tools/requirements.lock)"
    "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r "$ROOT/tools/requirements.lock"
    stamp_set deps "$h"
    rm -f "$STAMPS/msgs" "$STAMPS/pkg"
  fi
}

step_msgs() {
  local h build
  h=$(hash_of "$ROOT"/reachable_space_msgs/CMakeLists.txt "$ROOT"/reachable_space_msgs/package.xml \
      "$ROOT"/reachable_space_msgs/msg/*.msg)
  stamp_ok msgs "$h" && return 0
  log "building reachable_space_msgs into $VENV"
  build=$VENV/.build/reachable_space_msgs
  rm -rf "$build" && mkdir -p "$build"
  (
    cd "$build"
    export CMAKE_PREFIX_PATH=$VENV AMENT_PREFIX_PATH=$VENV
    cmake "$ROOT/reachable_space_msgs" -DCMAKE_INSTALL_PREFIX="$VENV" -DBUILD_TESTING=OFF \
      -DPython3_EXECUTABLE="$VENV/bin/python" > cmake.log 2>&1 || { tail -40 cmake.log >&2; exit 1; }
    make -j"$(nproc)" > make.log 2>&1 || { tail -40 make.log >&2; exit 1; }
    make install > install.log 2>&1 || { tail -40 install.log >&2; exit 1; }
  )
  stamp_set msgs "$h"
}

step_pkg() {
  local h exe prefix_share
  # Every native module's sources (core/ and ros/_cdr.c): a change to any of them rebuilds.
  h=$(hash_of "$ROOT/setup.py" "$ROOT/setup.cfg" "$ROOT/package.xml" "$ROOT"/reachable_space_ros/*/*.c "$ROOT"/reachable_space_ros/*/*.cpp "$ROOT"/reachable_space_ros/*/*.h)
  if ! stamp_ok pkg "$h" || [ ! -d "$VENV/lib/reachable_space_ros" ]; then
    log "installing reachable_space_ros (editable) and its ROS prefix files"
    (cd "$ROOT" && "$VENV/bin/python" -m pip install -q --disable-pip-version-check \
      --no-deps --no-build-isolation --config-settings editable_mode=compat -e .)
    # `ros2 run reachable_space_ros <exe>` runs <prefix>/lib/reachable_space_ros/<exe>.
    mkdir -p "$VENV/lib/reachable_space_ros"
    for exe in reachable_space_node reachable-space; do
      cp "$VENV/bin/$exe" "$VENV/lib/reachable_space_ros/$exe"
    done
    # Package share and ament index, linked to the work tree so edits need no reinstall.
    prefix_share=$VENV/share/reachable_space_ros
    mkdir -p "$prefix_share" "$VENV/share/ament_index/resource_index/packages"
    ln -sfn "$ROOT/package.xml" "$prefix_share/package.xml"
    ln -sfn "$ROOT/config" "$prefix_share/config"
    ln -sfn "$ROOT/launch" "$prefix_share/launch"
    touch "$VENV/share/ament_index/resource_index/packages/reachable_space_ros"
    stamp_set pkg "$h"
  fi
}

step_venv "${1:-}"
step_msgs
step_pkg
log "ready: $VENV (ROS prefix; activate with: . $VENV/bin/activate)"
