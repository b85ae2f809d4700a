#!/usr/bin/env bash
# Re-records every bundled bag in bags/ from a live ROS 2 graph: simulate -> DDS -> record.
#
#   tools/record_bags.sh            all bags (about 2 minutes: the simulator runs in real time)
#   tools/record_bags.sh NAME...    only these (panda_free panda_planes panda_payload panda_malformed
#                                   panda_scene)
#
# Each bag: `reachable-space record` is started first; `reachable-space simulate` waits for its
# /joint_states subscription, runs the scenario in real time and waits until every message is
# acknowledged; the recorder is then stopped with SIGINT. A private DDS domain limited to this
# host keeps other graphs out. Python: $PYTHON, else <repo>/.venv/bin/python, else python3.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
if [ -n "${PYTHON:-}" ]; then PY=$PYTHON
elif [ -x "${RSR_VENV:-$ROOT/.venv}/bin/python" ]; then PY=${RSR_VENV:-$ROOT/.venv}/bin/python
else PY=python3; fi
export PYTHONPATH=$ROOT${PYTHONPATH:+:$PYTHONPATH}
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$((RANDOM % 100 + 1))}
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
CLI=("$PY" -m reachable_space_ros.cli.main)
TOPICS=(/joint_states /environment_planes /environment_obstacles /simulation/info)

# name | simulate arguments
declare -A BAGS=(
  [panda_free]="--scenario free --seed 1 --duration 30"
  [panda_planes]="--scenario planes --seed 2 --duration 30"
  [panda_payload]="--scenario payload --seed 3 --duration 30 --payload-mass 2.0"
  [panda_malformed]="--scenario malformed --seed 4 --duration 6"
  [panda_scene]="--scenario scene --seed 5 --duration 16"
)
ORDER=(panda_free panda_planes panda_payload panda_malformed panda_scene)
[ $# -gt 0 ] && ORDER=("$@")

rec_pid=""
cleanup() { [ -n "$rec_pid" ] && kill -INT "$rec_pid" 2>/dev/null || true; }
trap cleanup EXIT

for name in "${ORDER[@]}"; do
  args=${BAGS[$name]:?unknown bag $name (known: ${!BAGS[*]})}
  out=bags/$name
  rm -rf "$out"
  echo "== $name: simulate $args" >&2
  "${CLI[@]}" record -o "$out" --topics "${TOPICS[@]}" &
  rec_pid=$!
  # shellcheck disable=SC2086
  "${CLI[@]}" simulate $args --wait-for-subscribers 30 --quiet
  sleep 1
  kill -INT "$rec_pid"
  wait "$rec_pid"
  rec_pid=""
  du -sh "$out" >&2
done
