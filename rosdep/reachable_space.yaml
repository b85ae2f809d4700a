# rosdep keys for the pip-only dependencies of reachable_space_ros that have no key in the
# public rosdistro. Register once per machine:
#   echo "yaml file://$PWD/rosdep/reachable_space.yaml" | \
#     sudo tee /etc/ros/rosdep/sources.list.d/50-reachable-space.list && rosdep update
python3-osqp-pip:
  debian: {pip: {packages: [osqp]}}
  ubuntu: {pip: {packages: [osqp]}}
python3-highspy-pip:
  debian: {pip: {packages: [highspy]}}
  ubuntu: {pip: {packages: [highspy]}}
python3-mcap-pip:
  debian: {pip: {packages: [mcap]}}
  ubuntu: {pip: {packages: [mcap]}}
python3-rosbags-pip:
  debian: {pip: {packages: [rosbags]}}
  ubuntu: {pip: {packages: [rosbags]}}
python3-foxglove-sdk-pip:
  debian: {pip: {packages: [foxglove-sdk]}}
  ubuntu: {pip: {packages: [foxglove-sdk]}}
python3-pycapacity-pip:
  debian: {pip: {packages: [pycapacity]}}
  ubuntu: {pip: {packages: [pycapacity]}}
python3-pyarrow-pip:
  debian: {pip: {packages: [pyarrow]}}
  ubuntu: {pip: {packages: [pyarrow]}}
python3-dask-distributed-pip:
  debian: {pip: {packages: [dask, distributed]}}
  ubuntu: {pip: {packages: [dask, distributed]}}
